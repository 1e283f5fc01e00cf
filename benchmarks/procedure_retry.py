"""Retry experiment of the docking procedure (docs/procedure.md, "Retry experiment").

Each episode is one docking request to berth A of examples/docks.toml from the front start
(10 m out on the berth axis); a fault spoils the first approach: ``jump`` shifts the dock
estimate 1 m sideways for 3 s, ``dropout`` cuts the four thrusters for 3 s, both the first
time the vessel comes within 3 m of the berth center (``--magnitude`` and ``--duration``
change the jump's size and the fault's length). Prints one line per episode (its task's last
state and the final position error against the true berth too) and the share that docked
and that retried.

Usage: python benchmarks/procedure_retry.py [--kind jump|dropout|none] [--episodes 20]
       [--magnitude M] [--duration S] [--current SPEED DIR] [--no-retry]

The rescue of docs/procedure.md ("Retry experiment"): ``--kind jump --magnitude 0.8
--duration 30``, with and without ``--no-retry``.
"""

from __future__ import annotations

import argparse

from mppidock.config import Disturbance, load_config
from mppidock.procedure.database import load_docks
from mppidock.procedure.driver import Perturbation
from mppidock.procedure.request import run_dock_request
from mppidock.procedure.tasks import DockingParams
from mppidock.sim.scenarios import scenario_start


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kind", default="jump", choices=("jump", "dropout", "none"))
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--magnitude", type=float, default=1.0)
    ap.add_argument("--duration", type=float, default=3.0)
    ap.add_argument("--current", nargs=2, type=float, default=(0.0, 0.0))
    ap.add_argument("--no-retry", action="store_true",
                    help="baseline: max_retries 0 and no jump trigger (the task does not "
                         "react to the fault unless another trigger fires, then fails)")
    args = ap.parse_args()
    cfg = load_config("default")
    db = load_docks("examples/docks.toml", cfg.dock)
    berth = db.get("A")
    start = tuple(scenario_start("front", berth.pose))
    pert = None if args.kind == "none" else Perturbation(args.kind, args.magnitude,
                                                         args.duration, 3.0)
    dist = Disturbance(args.current[0], args.current[1])
    params = (DockingParams(max_retries=0, jump_tolerance_m=1e3, jump_tolerance_deg=180.0)
              if args.no_retry else DockingParams())
    docked = retried = 0
    print(f"{'seed':>4} {'success':>7} {'code':>4} {'retries':>7} {'fault_s':>7} "
          f"{'docked_s':>8} {'wall_s':>6} {'state':>7} {'pos_err':>7}  first retry reason")
    for seed in range(args.episodes):
        r = run_dock_request(cfg, db, "A", start, seed=seed, perturbation=pert,
                             disturbance=dist, duration=400.0, params=params)
        m = r.metrics
        docked += bool(m["success"])
        retried += m["num_retries"] >= 1
        first = next((e.reason for e in r.events if e.state == "retry"), "-")
        fault = (m.get("perturbation") or {}).get("started_s")
        print(f"{seed:>4} {str(m['success']):>7} {m['error_code']:>4} {m['num_retries']:>7} "
              f"{fault if fault is not None else float('nan'):>7.1f} "
              f"{m['docked_at_s'] if m['docked_at_s'] is not None else float('nan'):>8.1f} "
              f"{m['wall_time_s']:>6.1f} {m.get('task_state')!s:>7} "
              f"{m.get('position_error_m') or float('nan'):>7.3f}"
              f"  {first}", flush=True)
    n = args.episodes
    print(f"kind {args.kind}: docked {docked}/{n} ({100 * docked / n:.0f} %), "
          f"num_retries >= 1 in {retried}/{n}")


if __name__ == "__main__":
    main()
