"""Station keeping as a task (docs/procedure.md, "Station keeping"): hold the start pose
for 60 s in open water under a current and a wind, scored with the VRX formula.

Each seed draws the current's and the wind's directions (uniform, the episode's
disturbance stream, as ``mppidock run --current S --wind F`` draws them). Prints per seed
the VRX score (mean of ``d + 0.75^d |dpsi|``), mean / p95 position and heading error over
the whole 60 s, and the means over the seeds.

Usage: python benchmarks/procedure_station_keeping.py [--seeds 10] [--current 0.1]
       [--wind 2.0] [--duration 60]
"""

from __future__ import annotations

import argparse

import numpy as np

from mppidock.config import load_config
from mppidock.evaluation.params import draw_disturbance
from mppidock.procedure.database import parse_docks
from mppidock.procedure.driver import ProcedureRun, procedure_spec
from mppidock.procedure.tasks import StationKeepingTask
from mppidock.sim.seeding import episode_streams


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--current", type=float, default=0.1)  # m/s
    ap.add_argument("--wind", type=float, default=2.0)  # N
    ap.add_argument("--duration", type=float, default=60.0)  # s
    args = ap.parse_args()
    cfg = load_config("default")
    # one berth far off: the water around the start is open
    db = parse_docks({"docks": [{"id": "A", "pose": [40.0, 0.0, 0.0]}]})
    rows = []
    print(f"{'seed':>4} {'cur_dir':>7} {'wind_dir':>8} {'vrx':>6} {'mean_m':>7} {'p95_m':>6} "
          f"{'mean_deg':>8} {'p95_deg':>7} {'collided':>8}")
    for seed in range(args.seeds):
        dist = draw_disturbance(episode_streams(seed).disturbance, args.current, args.wind)
        spec = procedure_spec(cfg, db, "A", (0.0, 0.0, 0.0), seed=seed, disturbance=dist,
                              duration=args.duration + 30)
        with ProcedureRun(spec, db, "A") as pr:
            pr.reset()
            task = StationKeepingTask((0.0, 0.0, 0.0), args.duration)
            rec = pr.run_task(task, "station_keep", args.duration + 30)
        s = task.scores()
        rows.append([s["vrx_score"], s["mean_position_error_m"], s["p95_position_error_m"],
                     s["mean_heading_error_deg"], s["p95_heading_error_deg"]])
        print(f"{seed:>4} {dist.current_dir:>7.2f} {dist.wind_dir:>8.2f} {rows[-1][0]:>6.3f} "
              f"{rows[-1][1]:>7.3f} {rows[-1][2]:>6.3f} {rows[-1][3]:>8.2f} {rows[-1][4]:>7.2f} "
              f"{str(rec.collided):>8}", flush=True)
    r = np.array(rows)
    print(f"mean over {args.seeds} seeds: vrx {r[:, 0].mean():.3f}, position mean "
          f"{r[:, 1].mean():.3f} m (worst {r[:, 1].max():.3f}), p95 {r[:, 2].mean():.3f} m, "
          f"heading mean {r[:, 3].mean():.2f} deg (worst {r[:, 3].max():.2f}), p95 "
          f"{r[:, 4].mean():.2f} deg")


if __name__ == "__main__":
    main()
