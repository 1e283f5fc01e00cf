"""Atomic output: a result file is written completely or not at all."""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` only on success."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=path.suffix or ".tmp",
                               dir=path.parent)
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp creates 0600; give the usual file mode
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def write_text(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(text)


def json_text(data: Any) -> str:
    """``data`` as indented JSON text with a final newline (non-finite floats become null)."""
    return json.dumps(plain(data), indent=2, allow_nan=False) + "\n"


def write_json(path: str | os.PathLike, data: Any) -> None:
    """Write ``data`` as indented JSON atomically (non-finite floats become null)."""
    write_text(path, json_text(data))


def plain(value: Any) -> Any:
    """JSON-ready copy: mappings to dicts with string keys, tuples and arrays to lists, numpy
    scalars to Python, non-finite floats to ``None`` (as :func:`write_json` writes them)."""
    import math

    import numpy as np

    if isinstance(value, Mapping):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return [plain(v) for v in value.tolist()]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, (float, np.floating)):
        v = float(value)
        return v if math.isfinite(v) else None
    return value


def save_figure(fig, path: str | os.PathLike, **kwargs) -> None:
    """Save a matplotlib figure atomically (format from the suffix of ``path``)."""
    path = Path(path)
    fmt = path.suffix.lstrip(".") or "png"
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format=fmt, **kwargs)


def read_format_json(folder: str | os.PathLike, name: str, fmt: str, what: str) -> dict:
    """The JSON object in ``folder/name`` whose ``format`` field is ``fmt`` (a campaign's
    ``campaign.json``, a study's ``study.json``); ``what`` names it in the messages.

    Raises
    ------
    mppidock.errors.ParameterError
        On field ``out_dir``: no such file, an unreadable one, or another format.
    """
    from mppidock.errors import ParameterError

    path = Path(folder) / name
    if not path.is_file():
        raise ParameterError("out_dir", "{where} holds no {what} (no {name})",
                             where=str(folder), what=what, name=name)
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ParameterError("out_dir", "cannot read {where} ({why})", where=str(path),
                             why=str(exc)) from None
    if not isinstance(data, dict) or data.get("format") != fmt:
        raise ParameterError("out_dir", "{where} is not an mppidock {what} ({fmt})",
                             where=str(path), what=what, fmt=fmt)
    return data

