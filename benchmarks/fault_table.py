"""The fault table of one or more ``mppidock eval`` campaigns (docs/faults.md).

Reads each DIR/episodes.jsonl and prints one markdown row per configuration (``CONFIG+FAULT``
for ``eval --faults``) and family: episodes, docked, strict, collisions, aborted, median
docking time, median detection delay of a thruster fault and the share detected within 2 s
of its onset, and the mean / p95 navigation position error when navigation was on.

    PYTHONPATH=src python benchmarks/fault_table.py [--reasons] DIR [DIR ...]

``--reasons`` also lists every episode that did not dock: condition, family, seed, outcome,
the injected thruster fault (thrusters, value), the diagnosed one, the true hold margin (for
one stuck thruster: how far its true value lies inside what the other three can cancel,
mppidock.vessel.authority, the default vessel; negative: it cannot be held) and the abort
reason; and per condition and family, of the episodes with one stuck thruster, how many
could be held (true margin >= 0) and docked, and how many could not and aborted.
"""

from __future__ import annotations

import json
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np


def records(dirs):
    """``(record, metrics)`` of every episode with metrics in each ``DIR/episodes.jsonl``
    (a missing file is skipped)."""
    for d in dirs:
        path = Path(d) / "episodes.jsonl"
        if not path.is_file():
            continue
        for line in path.read_text().splitlines():
            rec = json.loads(line)
            if rec.get("metrics"):
                yield rec, rec["metrics"]


def rows(dirs):
    groups = defaultdict(list)
    for rec, m in records(dirs):
        groups[(rec["config"], rec["scenario"])].append(m)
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


def true_margin(f: dict) -> float | None:
    """The hold margin [N] of the one injected stuck thruster's true value (None: no such
    fault)."""
    from mppidock.config import VesselParams
    from mppidock.vessel.authority import hold_margin
    from mppidock.vessel.model import thrust_matrix

    inj = [e for e in f.get("injected", []) if e["name"] in ("thruster-stuck",
                                                             "thruster-loss")]
    if len(inj) != 1 or len(inj[0].get("thrusters", [])) != 1:
        return None
    v = VesselParams()
    lo, hi = np.full(4, v.thrust_min), np.full(4, v.thrust_max)
    i = inj[0]["thrusters"][0]
    return hold_margin(thrust_matrix(v), lo, hi, i, inj[0]["value"], v.thrust_min,
                       v.thrust_max).margin


def holdable(dirs):
    """``(condition, family, held and docked / held, not held and aborted / not held)``."""
    groups = defaultdict(lambda: [0, 0, 0, 0])
    for rec, m in records(dirs):
        mg = true_margin(m.get("faults") or {})
        if mg is None:
            continue
        g = groups[(rec["config"], rec["scenario"])]
        if mg >= 0:
            g[0] += 1
            g[1] += m["outcome"] == "docked"
        else:
            g[2] += 1
            g[3] += m["outcome"] == "aborted"
    for (cfg, fam), g in sorted(groups.items()):
        yield cfg, fam, f"{g[1]}/{g[0]}", f"{g[3]}/{g[2]}"


def not_docked(dirs):
    """``(condition, family, seed, outcome, injected, diagnosed, reason)`` of every episode
    that did not dock."""
    for rec, m in records(dirs):
        if m["outcome"] == "docked":
            continue
        f = m.get("faults") or {}
        inj = "; ".join(f"{e['name']} {e.get('thrusters')} {e.get('value', 0.0):.2f}"
                        f" @ {e['start_s']:.1f} s" for e in f.get("injected", []))
        diag = ", ".join(f"{i}: {v:.2f}" for i, v in
                         (f.get("thrusters_failed") or {}).items()) or "-"
        mg = true_margin(f)
        yield (rec["config"], rec["scenario"], rec["seed"], m["outcome"], inj or "-",
               diag, "-" if mg is None else f"{mg:+.2f}", f.get("abort_reason") or "-")


def main() -> None:
    args = sys.argv[1:]
    reasons = "--reasons" in args
    dirs = [a for a in args if a != "--reasons"]
    head = ("condition", "family", "n", "docked", "strict", "collisions", "aborted",
            "median t [s]", "median detect [s]", "detected <= 2 s", "nav err mean/p95 [m]")
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for r in rows(dirs):
        print("| " + " | ".join(str(v) for v in r) + " |")
    if reasons:
        print()
        head = ("condition", "family", "seed", "outcome", "injected", "diagnosed [N]",
                "true hold margin [N]", "abort reason")
        print("| " + " | ".join(head) + " |")
        print("|" + "---|" * len(head))
        for r in not_docked(dirs):
            print("| " + " | ".join(str(v) for v in r) + " |")
        print()
        head = ("condition", "family", "holdable: docked", "not holdable: aborted")
        print("| " + " | ".join(head) + " |")
        print("|" + "---|" * len(head))
        for r in holdable(dirs):
            print("| " + " | ".join(str(v) for v in r) + " |")


if __name__ == "__main__":
    main()
