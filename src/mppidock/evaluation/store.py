"""A campaign's record on disk: ``campaign.json`` and the append-only ``episodes.jsonl``.

``episodes.jsonl`` holds one complete JSON line per finished episode; ``--resume`` reads it,
skips the episodes it holds and regenerates every other file from it. A record is::

    {"config": str, "scenario": str, "index": int, "seed": int,
     "start": [x, y, psi], "dock": [x, y, yaw], "start_dock": [x, y, psi],
     "disturbance": [current_speed, current_dir, wind_force, wind_dir],
     "metrics": {...METRIC_KEYS...}, "worker_s": float, "traceback": str (errors only)}
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mppidock.errors import ParameterError
from mppidock.evaluation.params import FORMAT, CampaignParams, Task, canonical, plain
from mppidock.io import read_format_json


def _bad(message: str) -> ParameterError:
    """A campaign folder that cannot be continued (bad input: field ``out_dir``)."""
    return ParameterError("out_dir", "{why}", why=message)


CAMPAIGN_FILE = "campaign.json"
EPISODES_FILE = "episodes.jsonl"


class EpisodeStore:
    """Append-only ``episodes.jsonl``: one complete line per record, flushed and fsync'd."""

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = Path(path)
        self._fd: int | None = None

    def load(self, *, repair: bool = True) -> list[dict]:
        """Records in file order. A trailing partial line (a write cut short) is dropped and,
        with ``repair``, truncated away (a reader that must not write, such as
        ``mppidock report``, passes ``repair=False``); a corrupt complete line raises
        ``ParameterError`` (``out_dir``)."""
        if not self.path.exists():
            return []
        data = self.path.read_bytes()
        end = data.rfind(b"\n") + 1
        if repair and end < len(data):
            with open(self.path, "r+b") as fh:
                fh.truncate(end)
        records = []
        for lineno, line in enumerate(data[:end].splitlines(), 1):
            if not line.strip():
                continue
            try:
                rec = json.loads(line)
            except (json.JSONDecodeError, UnicodeDecodeError) as exc:
                raise _bad(f"{self.path}:{lineno}: corrupt episode record ({exc})") from None
            if not isinstance(rec, dict) or not {"config", "scenario", "index",
                                                 "metrics"} <= set(rec):
                raise _bad(f"{self.path}:{lineno}: not an episode record")
            records.append(rec)
        return records

    def append(self, record: Mapping[str, Any]) -> None:
        """Write ``record`` as one line with a single ``write``, then fsync."""
        if self._fd is None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        line = (json.dumps(plain(record), allow_nan=False, separators=(",", ":"))
                + "\n").encode()
        view = memoryview(line)
        while view:
            n = os.write(self._fd, view)
            view = view[n:]
        os.fsync(self._fd)

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None


def make_record(task: Task, result: Mapping[str, Any]) -> dict[str, Any]:
    """The ``episodes.jsonl`` record of ``task`` from its executed ``result``."""
    d = task.disturbance
    rec = {"config": task.config, "scenario": task.scenario, "index": task.index,
           "seed": task.seed, "start": list(task.start), "dock": list(task.dock),
           "start_dock": list(task.start_dock),
           "disturbance": [d.current_speed, d.current_dir, d.wind_force, d.wind_dir],
           "metrics": result["metrics"], "worker_s": result.get("worker_s")}
    if "traceback" in result:
        rec["traceback"] = result["traceback"]
    return rec


def read_campaign(out_dir: str | os.PathLike) -> dict[str, Any]:
    """The ``campaign.json`` of ``out_dir`` (``ParameterError`` on ``out_dir`` when there is
    no campaign or when it cannot be read)."""
    return read_format_json(out_dir, CAMPAIGN_FILE, FORMAT, "evaluation campaign")


def _dict_diff(a: Any, b: Any, prefix: str = "") -> list[str]:
    """Dotted keys where nested dicts ``a`` and ``b`` differ, with both values."""
    if isinstance(a, dict) and isinstance(b, dict):
        out: list[str] = []
        for k in sorted(set(a) | set(b)):
            out += _dict_diff(a.get(k), b.get(k), f"{prefix}.{k}" if prefix else k)
        return out
    return [] if a == b else [f"{prefix} ({a!r} -> {b!r})"]


def check_resume(stored: Mapping[str, Any], header: Mapping[str, Any], out_dir) -> None:
    """``ParameterError`` on ``resume`` naming every parameter or configuration in which
    ``header`` (this session's) differs from ``stored`` (``campaign.json``'s). A parameter a
    stored campaign lacks (recorded before it existed) counts as its default."""
    have = canonical(CampaignParams.from_dict(stored.get("params", {})).to_dict())
    want = canonical(header["params"])
    diffs = [f"{k}: campaign {have.get(k)!r}, now {want.get(k)!r}"
             for k in sorted(set(have) | set(want)) if have.get(k) != want.get(k)]
    s_names = [c.get("name") for c in stored.get("configs", [])]
    w_names = [c["name"] for c in header["configs"]]
    if s_names != w_names:
        diffs.append(f"configs: campaign {s_names}, now {w_names}")
    else:
        for s, w in zip(stored["configs"], header["configs"], strict=True):
            changed = _dict_diff(canonical(s.get("config")), canonical(w["config"]))
            if changed:
                more = f" and {len(changed) - 3} more" if len(changed) > 3 else ""
                diffs.append(f"config {w['name']!r} differs from the one the campaign ran "
                             f"with in {', '.join(changed[:3])}{more}")
    if diffs:
        raise ParameterError("resume", "{resume}: parameters do not match the campaign in "
                             "{where} ({diffs})", where=str(out_dir), diffs="; ".join(diffs))


def check_records(records: list[dict], tasks: Sequence[Task], path: Path) -> dict[tuple, dict]:
    """Stored records by ``(config, scenario, index)``, each checked to be a planned episode
    with the planned seed and start (first record of a key wins)."""
    by_key = {t.key: t for t in tasks}
    done: dict[tuple, dict] = {}
    for rec in records:
        key = (rec["config"], rec["scenario"], rec["index"])
        task = by_key.get(key)
        if task is None:
            raise _bad(f"{path} holds episode {key} that is not part of this campaign")
        if rec.get("seed") != task.seed or not np.allclose(rec.get("start"), task.start,
                                                           rtol=0, atol=1e-9):
            raise _bad(
                f"{path}: episode {key} was recorded with another seed or start than this "
                f"mppidock plans (different version?); start a new campaign")
        done.setdefault(key, rec)
    return done


__all__ = ["CAMPAIGN_FILE", "EPISODES_FILE", "EpisodeStore", "check_records", "check_resume",
           "make_record", "read_campaign"]
