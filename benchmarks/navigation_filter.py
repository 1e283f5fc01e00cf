"""Cost of the navigation filter per control step (docs/navigation.md, "Filter").

Runs the sensors and the EKF (:class:`mppidock.navigation.navigator.Navigator`) along a
simulated straight run with a turn, all sensors on at the ``realistic`` preset's rates, and
prints the mean and 95th-percentile wall time of one filter step (predict + the updates
due) in ms. Target: <= 0.2 ms per step.

    PYTHONPATH=src python benchmarks/navigation_filter.py [--steps N]
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=3000)
    args = ap.parse_args()
    from mppidock.config import load_config
    from mppidock.navigation.navigator import Navigator
    from mppidock.vessel.model import param_vector, rk4_single

    cfg = load_config("realistic")
    nav = Navigator(cfg.navigation, cfg.vessel, cfg.sim.dt, np.random.default_rng(0))
    p, w = param_vector(cfg.vessel), np.zeros(5)
    x = np.zeros(6)
    nav.reset(x)
    f = np.array([3.0, 2.5, 0.5, -0.5])
    for k in range(1, 50):  # compile
        x = rk4_single(x, f, p, w, cfg.sim.dt, 4)
        nav.step(k, f, x)
    times = []
    cpu = 0.0
    for k in range(50, 50 + args.steps):
        x = rk4_single(x, f, p, w, cfg.sim.dt, 4)
        c0 = time.thread_time()
        t0 = time.perf_counter()
        nav.step(k, f, x)
        times.append(time.perf_counter() - t0)
        cpu += time.thread_time() - c0
    ms = 1000 * np.asarray(times)
    s = nav.summary()
    # CPU time is what the filter costs; wall time adds whatever else the machine runs
    print(f"filter step: CPU {1000 * cpu / args.steps:.4f} ms mean; wall mean "
          f"{ms.mean():.4f} ms, median {np.median(ms):.4f} ms, p95 "
          f"{np.percentile(ms, 95):.4f} ms over "
          f"{args.steps} steps (target <= 0.2 ms); position error mean "
          f"{s['position_error_mean_m']:.3f} m, heading error mean "
          f"{s['heading_error_mean_deg']:.3f} deg")


if __name__ == "__main__":
    main()
