"""The same campaign on the local process pool and on Ray: equal summaries, and throughput.

    python benchmarks/executor_equality.py [--episodes 10] [--seed 0] [--workers 2]
        [--config default] [--out runs/executors]

Runs ``mppidock eval`` twice with the same arguments, ``--executor local`` then ``--executor
ray`` (a local Ray with ``--workers`` CPUs; its start-up is part of the time), compares
``summary.json`` without its timing and provenance fields and the records without
``worker_s``, and prints each run's wall time and episodes per minute (docs/scaling.md).
Needs the 'ray' extra. Nothing asserts on time.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TIMING_METRICS = ("wall_time_s", "startup_s", "real_time_factor", "timing_ms")


def timeless(path: Path) -> dict:
    s = json.loads(path.read_text())
    for k in ("wall_time_s", "sessions"):
        s["campaign"].pop(k)
    s.pop("provenance")
    return s


def records(path: Path) -> dict:
    out = {}
    for line in path.read_text().splitlines():
        r = json.loads(line)
        r.pop("worker_s")
        for key in TIMING_METRICS:  # the episode's own timing fields
            r["metrics"].pop(key, None)
        out[(r["config"], r["scenario"], r["index"])] = r
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--config", default="default")
    ap.add_argument("--out", default="runs/executors")
    ap.add_argument("--compare-only", action="store_true",
                    help="compare the two campaigns already in --out (no timing)")
    a = ap.parse_args()
    out = Path(a.out)
    times = {}
    for executor in () if a.compare_only else ("local", "ray"):
        cmd = [sys.executable, "-c", "import sys; from mppidock.cli import main; "
               "sys.exit(main())", "eval", "--episodes", str(a.episodes), "--seed",
               str(a.seed), "--workers", str(a.workers), "--config", a.config, "--executor",
               executor, "--quiet", "--out", str(out / executor)]
        t0 = time.monotonic()
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        times[executor] = time.monotonic() - t0
    n = len(records(out / "local" / "episodes.jsonl"))
    same_summary = timeless(out / "local" / "summary.json") == timeless(out / "ray" /
                                                                        "summary.json")
    same_records = records(out / "local" / "episodes.jsonl") == records(out / "ray" /
                                                                        "episodes.jsonl")
    for executor, t in times.items():
        print(f"{executor:6s} {n} episodes in {t:7.1f} s ({60 * n / t:5.1f} episodes/min)")
    if times:
        print(f"ray / local wall time: {times['ray'] / times['local']:.3f}")
    print(f"summary.json equal (timing, provenance aside): {same_summary}")
    print(f"episode records equal (worker_s and {', '.join(TIMING_METRICS)} aside): "
          f"{same_records}")
    return 0 if same_summary and same_records else 1


if __name__ == "__main__":
    sys.exit(main())
