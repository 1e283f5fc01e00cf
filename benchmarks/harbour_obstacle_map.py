"""The controller's obstacle map and its cost-to-go on the scans of real harbour episodes:
CPU time per map update and per cost-to-go recomputation, replayed from recorded inputs.

Usage: python benchmarks/harbour_obstacle_map.py [--seeds 0 1 2] [--repeats 3]

Runs ``mppidock run --scenario harbour --seed N`` (into a temporary folder; its CPU time and
sim time / CPU time printed, a real-time factor steadier than the wall clock's) recording every
``ObstacleMap.update`` (the scan and the dock estimate it was given) and every
``obstacle_cost_field`` / ``search_cost_field`` call, then replays them: a fresh map fed
the episode's scans in order (``--repeats`` times; per scan the least CPU time of the
repeats), and each cost-to-go call ``--repeats`` times. Times are this process's CPU time
(steadier than wall time on a shared machine), one core as ``closed_loop.py``. Prints the
median, p90 and largest per scan / per call, and a digest (SHA-256 of every replayed map's
cells, evidence and distance field after each scan, and of every cost-to-go field): run it
with ``PYTHONPATH`` at two checkouts to see that both compute the same numbers. Nothing
asserts on time.
"""

import os

for _var in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import hashlib  # noqa: E402
import json  # noqa: E402
import pathlib  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402


def record(seed: int, scenario: str) -> dict:
    """One episode's map updates and cost-to-go calls."""
    import mppidock.control.obstacle_costs as oc
    from mppidock.cli import main as cli
    from mppidock.control.obstacles import ObstacleMap

    rec = {"update": [], "ocf": [], "scf": []}
    orig_update = ObstacleMap.update
    orig_ocf, orig_scf = oc.obstacle_cost_field, oc.search_cost_field

    def update(self, scan, estimate):
        rec["update"].append((id(self), self.config, self.dock, scan, estimate))
        return orig_update(self, scan, estimate)

    def ocf(dock, cost, avoid, dock_pose, cells):
        rec["ocf"].append((dock, cost, avoid, np.array(dock_pose, float), cells.copy()))
        return orig_ocf(dock, cost, avoid, dock_pose, cells)

    def scf(avoid, goal, cells):
        rec["scf"].append((avoid, np.array(goal, float), cells.copy()))
        return orig_scf(avoid, goal, cells)

    ObstacleMap.update, oc.obstacle_cost_field, oc.search_cost_field = update, ocf, scf
    try:
        with tempfile.TemporaryDirectory() as tmp:
            c0 = time.process_time()
            cli(["run", "--scenario", scenario, "--seed", str(seed), "--out",
                 str(pathlib.Path(tmp) / "run"), "--quiet"])
            rec["cpu_s"] = time.process_time() - c0
            metrics = json.loads((pathlib.Path(tmp) / "run" / "metrics.json").read_text())
            rec["sim_s"] = float(metrics["sim_time_s"])
    finally:
        ObstacleMap.update, oc.obstacle_cost_field, oc.search_cost_field = (
            orig_update, orig_ocf, orig_scf)
    # the controller's map: the one given the most scans
    ids = [u[0] for u in rec["update"]]
    main_id = max(set(ids), key=ids.count) if ids else None
    rec["update"] = [u[1:] for u in rec["update"] if u[0] == main_id]
    return rec


def _digest_map(h, m) -> None:
    h.update(np.ascontiguousarray(m.cells).tobytes())
    if m.E is not None:
        h.update(m.E.tobytes())
    if m.field is not None:
        h.update(m.field.data.tobytes())


def replay_map(updates, repeats: int, h) -> np.ndarray:
    """CPU ms per update (least of ``repeats`` replays); the digest of the first replay."""
    from mppidock.control.obstacles import ObstacleMap

    best = np.full(len(updates), np.inf)
    for r in range(repeats):
        m = None
        for k, (config, dock, scan, estimate) in enumerate(updates):
            if m is None:
                m = ObstacleMap(config, dock)
            t0 = time.process_time()
            m.update(scan, estimate)
            best[k] = min(best[k], time.process_time() - t0)
            if r == 0:
                _digest_map(h, m)
    return best * 1e3


def replay_fields(calls, fn, repeats: int, h) -> np.ndarray:
    best = np.full(len(calls), np.inf)
    for k, args in enumerate(calls):
        for _r in range(repeats):
            t0 = time.process_time()
            f = fn(*args)
            best[k] = min(best[k], time.process_time() - t0)
        h.update(f.data.tobytes())
    return best * 1e3


def row(label: str, t: np.ndarray) -> None:
    if t.size == 0:
        print(f"  {label:<34s} (no calls)")
        return
    print(f"  {label:<34s} n {t.size:4d}  median {np.median(t):7.3f}  p90 "
          f"{np.percentile(t, 90):7.3f}  max {t.max():7.3f} ms  total {t.sum():8.1f} ms")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="harbour")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    import mppidock.control.obstacle_costs as oc

    digest = hashlib.sha256()
    for seed in args.seeds:
        rec = record(seed, args.scenario)
        hs = hashlib.sha256()
        upd = replay_map(rec["update"], args.repeats, hs)
        ocf = replay_fields(rec["ocf"], oc.obstacle_cost_field, args.repeats, hs)
        scf = replay_fields(rec["scf"], oc.search_cost_field, args.repeats, hs)
        digest.update(hs.digest())
        print(f"{args.scenario} seed {seed}: {len(rec['update'])} scans, digest "
              f"{hs.hexdigest()[:16]}; the recorded run: sim {rec['sim_s']:.1f} s, CPU "
              f"{rec['cpu_s']:.2f} s (start-up and outputs included), sim / CPU "
              f"{rec['sim_s'] / rec['cpu_s']:.1f}x")
        row("map update per scan", upd)
        row("cost-to-go around obstacles", ocf)
        row("cost-to-go to a search waypoint", scf)
    print(f"all seeds digest {digest.hexdigest()[:16]}; load average "
          f"{os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
