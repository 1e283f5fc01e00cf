"""The fault table of one or more ``mppidock eval`` campaigns (docs/faults.md).

Reads each DIR/episodes.jsonl and prints one markdown row per configuration (``CONFIG+FAULT``
for ``eval --faults``) and family: episodes, docked, strict, collisions, aborted, median
docking time, median detection delay of a thruster fault and the share detected within 2 s
of its onset, and the mean / p95 navigation position error when navigation was on.

    PYTHONPATH=src python benchmarks/fault_table.py DIR [DIR ...]
"""

from __future__ import annotations

import json
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np


def rows(dirs):
    groups = defaultdict(list)
    for d in dirs:
        path = Path(d) / "episodes.jsonl"
        if not path.is_file():
            continue
        for line in path.read_text().splitlines():
            rec = json.loads(line)
            if "metrics" in rec:
                groups[(rec["config"], rec["scenario"])].append(rec["metrics"])
    for (cfg, fam), ms in sorted(groups.items()):
        n = len(ms)
        docked = sum(m["outcome"] == "docked" for m in ms)
        strict = sum(bool(m.get("strict_success")) for m in ms)
        coll = sum(bool(m.get("collided")) for m in ms)
        abort = sum(m["outcome"] == "aborted" for m in ms)
        times = [m["docked_at_s"] for m in ms if m["outcome"] == "docked"]
        f = [m.get("faults") or {} for m in ms]
        delays = [x["detection_delay_s"] for x in f if x.get("detection_delay_s") is not None]
        thr = [x for x in f if any(e.get("thrusters") for e in x.get("injected", []))]
        within = sum(1 for x in thr if x.get("detection_delay_s") is not None
                     and x["detection_delay_s"] <= 2.0)
        navs = [m["navigation"] for m in ms if m.get("navigation")]
        nav = (f"{np.mean([v['position_error_mean_m'] for v in navs]):.2f} / "
               f"{np.mean([v['position_error_p95_m'] for v in navs]):.2f}" if navs else "-")
        yield (cfg, fam, n, docked, strict, coll, abort,
               f"{np.median(times):.1f}" if times else "-",
               f"{np.median(delays):.1f}" if delays else "-",
               f"{within}/{len(thr)}" if thr else "-", nav)


def main() -> None:
    head = ("condition", "family", "n", "docked", "strict", "collisions", "aborted",
            "median t [s]", "median detect [s]", "detected <= 2 s", "nav err mean/p95 [m]")
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for r in rows(sys.argv[1:]):
        print("| " + " | ".join(str(v) for v in r) + " |")


if __name__ == "__main__":
    main()
