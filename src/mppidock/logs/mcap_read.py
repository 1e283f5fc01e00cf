"""Reading back an MCAP recording of :mod:`mppidock.logs.mcap_log`: its attachments (the
run's ``trajectory.csv``, ``metrics.json``, ``scene.npz``), its metadata records, and an
``mcap info``-style summary (``mppidock replay --info``)."""

from __future__ import annotations

from pathlib import Path


def _reader(f):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    return make_reader(f, decoder_factories=[DecoderFactory()])


def _open(path):
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"no MCAP file at {str(path)!r}")
    return open(path, "rb")


def read_attachments(path) -> dict[str, bytes]:
    """``{name: data}`` of an MCAP file's attachments.

    Raises
    ------
    ValueError
        A missing or unreadable file.
    """
    from mcap.exceptions import McapError

    with _open(path) as f:
        try:
            return {a.name: a.data for a in _reader(f).iter_attachments()}
        except (McapError, ValueError, EOFError) as exc:
            raise ValueError(f"{path}: not a readable MCAP file: {exc}") from None


def read_metadata(path) -> dict[str, dict[str, str]]:
    """``{name: {key: value}}`` of an MCAP file's metadata records."""
    from mcap.exceptions import McapError

    with _open(path) as f:
        try:
            return {m.name: dict(m.metadata) for m in _reader(f).iter_metadata()}
        except (McapError, ValueError, EOFError) as exc:
            raise ValueError(f"{path}: not a readable MCAP file: {exc}") from None


def mcap_info(path) -> str:
    """An ``mcap info``-style summary: library, profile, message count, time span,
    compression, and per channel its topic, message count, rate and schema.

    Raises
    ------
    ValueError
        A missing or unreadable file, or one without a summary section.
    """
    from mcap.exceptions import McapError

    with _open(path) as f:
        try:
            reader = _reader(f)
            header = reader.get_header()
            summary = reader.get_summary()
        except (McapError, ValueError, EOFError) as exc:
            raise ValueError(f"{path}: not a readable MCAP file: {exc}") from None
    if summary is None or summary.statistics is None:
        raise ValueError(f"{path}: the MCAP file has no summary section (not finished?)")
    st = summary.statistics
    t0, t1 = st.message_start_time / 1e9, st.message_end_time / 1e9
    span = t1 - t0
    chunks: dict[str, list[int]] = {}
    for ci in summary.chunk_indexes:
        c = chunks.setdefault(ci.compression or "none", [0, 0, 0])
        c[0] += 1
        c[1] += ci.compressed_size
        c[2] += ci.uncompressed_size
    lines = [f"library:   {header.library}", f"profile:   {header.profile}",
             f"messages:  {st.message_count}", f"duration:  {span:.3f} s",
             f"start:     {t0:.3f} s", f"end:       {t1:.3f} s", "compression:"]
    for name, (n, comp, raw) in sorted(chunks.items()):
        ratio = 100.0 * comp / raw if raw else 0.0
        lines.append(f"    {name}: [{n}/{st.chunk_count} chunks] "
                     f"[{raw / 2**20:.2f} MiB/{comp / 2**20:.2f} MiB ({ratio:.1f}%)]")
    lines.append(f"channels: {st.channel_count}")
    width = max((len(c.topic) for c in summary.channels.values()), default=0)
    for cid in sorted(summary.channels):
        ch = summary.channels[cid]
        n = st.channel_message_counts.get(cid, 0)
        rate = f"{(n - 1) / span:.2f} Hz" if span > 0 and n > 1 else "-"
        schema = summary.schemas.get(ch.schema_id)
        lines.append(f"    {f'({cid})':<5} {ch.topic:<{width}}  {n:6d} msgs ({rate:>9})  : "
                     f"{schema.name if schema else '?'} [{schema.encoding if schema else '?'}]")
    lines.append(f"attachments: {st.attachment_count}")
    lines.append(f"metadata: {st.metadata_count}")
    return "\n".join(lines) + "\n"
