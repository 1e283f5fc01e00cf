"""Where a closed-loop episode's wall time goes, stage by stage (perception's steps, the
obstacle map, the obstacle cost-to-go, the controller, the plant).

Usage: python benchmarks/harbour_stages.py [--scenario harbour] [--seeds 0 1 2]

Runs ``mppidock run --scenario S --seed N`` (into a temporary folder) with timers wrapped
around the named functions (wall clock, or with ``--cpu`` this process's CPU time, steadier
on a shared machine; the runs' CPU time and sim time / CPU time are printed then too). The
times are inclusive (a stage's time holds those of the stages called inside it, indented
below it) and include the timers' own overhead (a few microseconds a call). "One core" as
``closed_loop.py``. Prints; nothing asserts on time.
"""

import os

for _var in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import functools  # noqa: E402
import inspect  # noqa: E402
import json  # noqa: E402
import pathlib  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from collections import defaultdict  # noqa: E402

# (label, module, attribute, depth): the stages, in display order
STAGES = (
    ("perception update (tracker)", "mppidock.perception.tracker", "DockPerception.update", 0),
    ("prepare_scan", "mppidock.perception.tracker", "prepare_scan", 1),
    ("detect_dock", "mppidock.perception.tracker", "detect_dock", 1),
    ("cluster_points", "mppidock.perception.detector", "cluster_points", 2),
    ("candidate_groups", "mppidock.perception.detector", "candidate_groups", 2),
    ("split_oversized", "mppidock.perception.detector", "split_oversized", 2),
    ("extract_lines (groups)", "mppidock.perception.detector", "extract_lines", 2),
    ("wall_candidates (groups)", "mppidock.perception.detector", "wall_candidates", 2),
    ("enumerate_hypotheses (groups)", "mppidock.perception.detector", "enumerate_hypotheses",
     2),
    ("score (groups + across)", "mppidock.perception.detector", "score_hypothesis", 2),
    ("crosses_structure", "mppidock.perception.detector", "crosses_structure", 2),
    ("across_groups", "mppidock.perception.detector", "across_groups", 2),
    ("enumerate_hypotheses (across)", "mppidock.perception.across", "enumerate_hypotheses",
     3),
    ("join_collinear (across)", "mppidock.perception.across", "join_collinear", 3),
    ("rescore modes", "mppidock.perception.tracker", "DockPerception._rescore", 1),
    ("obstacle map update", "mppidock.control.obstacles", "ObstacleMap.update", 0),
    ("evidence rays", "mppidock.control.obstacles", "_update_evidence", 1),
    ("cells and distance field", "mppidock.control.obstacles", "ObstacleMap._publish", 1),
    ("controller command", "mppidock.control.mppi", "MPPIController.command", 0),
    ("obstacle cost-to-go", "mppidock.control.obstacle_costs", "obstacle_cost_field", 1),
    ("fast marches (every field)", "mppidock.control.fastmarch", "fast_march", 1),
    ("noise draw", "mppidock.control.mppi", "standard_normal_f32", 1),
    ("perturb", "mppidock.control.kernel", "perturb", 1),
    ("rollout_costs (kernel)", "mppidock.control.kernel", "rollout_costs", 1),
    ("plant + LiDAR step", "mppidock.sim.simulator", "Simulator.step", 0),
)


CLOCK = [time.perf_counter]


def _wrap(acc, label, fn):
    if inspect.isgeneratorfunction(fn):
        @functools.wraps(fn)
        def gen(*a, **k):
            it = fn(*a, **k)
            while True:
                t0 = CLOCK[0]()
                try:
                    v = next(it)
                except StopIteration:
                    acc[label][0] += CLOCK[0]() - t0
                    acc[label][1] += 1
                    return
                acc[label][0] += CLOCK[0]() - t0
                yield v
        return gen

    class Timed:  # a compiled function's attributes (signatures, ...) stay readable
        def __init__(self):
            functools.update_wrapper(self, fn)

        def __getattr__(self, name):
            return getattr(fn, name)

        def __get__(self, obj, cls=None):  # a method: bind as the function would
            return self if obj is None else functools.partial(self, obj)

        def __call__(self, *a, **k):
            t0 = CLOCK[0]()
            try:
                return fn(*a, **k)
            finally:
                acc[label][0] += CLOCK[0]() - t0
                acc[label][1] += 1
    return Timed()


def install(acc) -> None:
    import importlib

    for label, mod, attr, _ in STAGES:
        m = importlib.import_module(mod)
        if "." in attr:
            owner_name, name = attr.split(".")
            owner = getattr(m, owner_name)
        else:
            owner, name = m, attr
        setattr(owner, name, _wrap(acc, label, getattr(owner, name)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="harbour")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--cpu", action="store_true", help="time by this process's CPU time")
    args = ap.parse_args()
    if args.cpu:
        CLOCK[0] = time.process_time
    from mppidock.cli import main as cli

    acc = defaultdict(lambda: [0.0, 0])
    install(acc)
    tot = defaultdict(lambda: [0.0, 0])
    scans = 0
    walls, sims, cpus = 0.0, 0.0, 0.0
    with tempfile.TemporaryDirectory() as tmp:
        for seed in args.seeds:
            acc.clear()
            out = pathlib.Path(tmp) / f"{args.scenario}_{seed}"
            c0 = time.process_time()
            cli(["run", "--scenario", args.scenario, "--seed", str(seed), "--out", str(out),
                 "--quiet"])
            cpu = time.process_time() - c0  # the whole run: start-up and outputs too
            cpus += cpu
            m = json.loads((out / "metrics.json").read_text())
            n = acc["perception update (tracker)"][1]
            scans += n
            walls += m["wall_time_s"]
            sims += m["sim_time_s"]
            print(f"seed {seed}: {m['outcome']}, sim {m['sim_time_s']:.1f} s, wall "
                  f"{m['wall_time_s']:.2f} s, RTF {m['sim_time_s'] / m['wall_time_s']:.1f}, "
                  f"{n} scans" + (f", run CPU {cpu:.2f} s" if args.cpu else ""))
            for k, v in acc.items():
                tot[k][0] += v[0]
                tot[k][1] += v[1]
    print(f"\nall seeds: sim {sims:.1f} s, wall {walls:.2f} s (RTF {sims / walls:.1f}), "
          f"{scans} scans")
    base = walls
    if args.cpu:
        loop = tot["perception update (tracker)"][0] + tot["obstacle map update"][0] + \
            tot["controller command"][0] + tot["plant + LiDAR step"][0]
        print(f"CPU: whole runs {cpus:.2f} s; the four top-level stages {loop:.2f} s "
              f"(sim / that: {sims / loop:.1f}x); % below of that")
        base = loop
    print(f"{'stage':<40s} {'total s':>8s} {'calls':>7s} {'ms/call':>8s} {'ms/scan':>8s} "
          f"{'% cpu' if args.cpu else '% wall':>7s}")
    for label, _, _, depth in STAGES:
        t, c = tot.get(label, (0.0, 0))
        print(f"{'  ' * depth + label:<40s} {t:8.3f} {c:7d} {1e3 * t / max(c, 1):8.3f} "
              f"{1e3 * t / max(scans, 1):8.3f} {100 * t / base:7.1f}")
    print(f"load average: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
