"""Closed-loop speed: real-time factor of whole episodes (LiDAR, perception, MPPI, plant).

Usage: python benchmarks/closed_loop.py [--scenario front] [--seeds 3] [--config default] [--cpu]

Each episode is the one ``mppidock run --scenario S --seed N [--config C]`` runs (the spec is
built by the same code, ``mppidock.commands.run.build_spec``), so ``--scenario harbour``
measures the harbour family: a harbour and a start drawn from each seed (docs/evaluation.md).
Targets printed beside the median: 15x for the harbour family (issue 12), 60x otherwise
(issue 17; the earlier 20x of the first speed issue is long met).

``--cpu``: also the real-time factor on the process's CPU time (``time.process_time``) of
each whole ``run_episode`` call, its start-up included, after a 2 s warm-up episode that
loads the compiled kernels; less sensitive to a shared machine's load than the wall time.

"One core": sets NUMBA_NUM_THREADS=1 OMP_NUM_THREADS=1 before numpy/numba are imported.
Real-time factor = sim_time_s / wall_time_s, excluding start-up (README, Benchmarks).
"""

import os

for _var in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"
print("set NUMBA_NUM_THREADS=1 OMP_NUM_THREADS=1 (one core)")

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

from mppidock.cli import build_parser  # noqa: E402
from mppidock.commands.run import build_spec  # noqa: E402
from mppidock.sim.episode import run_episode  # noqa: E402


def episode_spec(scenario: str, seed: int, config: str | None, oracle_dock: bool):
    """The ``EpisodeSpec`` of ``mppidock run --scenario scenario --seed seed``."""
    argv = ["run", "--scenario", scenario, "--seed", str(seed)]
    if config is not None:
        argv += ["--config", config]
    if oracle_dock:
        argv.append("--oracle-dock")
    return build_spec(build_parser().parse_args(argv))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="front")
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--config", default=None)
    ap.add_argument("--oracle-dock", action="store_true")
    ap.add_argument("--cpu", action="store_true",
                    help="also the real-time factor on process CPU time (after a warm-up)")
    args = ap.parse_args()
    try:
        if args.seeds < 1:
            raise ValueError(f"--seeds must be >= 1, got {args.seeds}")
        specs = [episode_spec(args.scenario, seed, args.config, args.oracle_dock)
                 for seed in range(args.seeds)]
    except ValueError as exc:  # bad input: one line, exit 2, as mppidock's commands
        print(f"closed_loop.py: {exc}", file=sys.stderr)
        sys.exit(2)
    target = 15 if args.scenario == "harbour" else 60
    rtfs = []
    cpu_rtfs = []
    if args.cpu:
        run_episode(dataclasses.replace(specs[0], duration=2.0))
    print(f"{'seed':>4} {'outcome':>9} {'sim_s':>7} {'wall_s':>7} {'RTF':>6} {'startup_s':>9} "
          f"{'percep ms/scan':>14} {'ctrl ms/step':>12} {'plant ms/step':>13}"
          + (f" {'cpu_s':>6} {'cpu RTF':>7}" if args.cpu else ""))
    for seed, spec in enumerate(specs):
        c0 = time.process_time()
        m = run_episode(spec).metrics
        cpu = time.process_time() - c0
        cpu_rtfs.append(m["sim_time_s"] / cpu)
        rtf = m["sim_time_s"] / m["wall_time_s"]
        rtfs.append(rtf)
        t = m["timing_ms"]
        print(f"{seed:>4} {m['outcome']:>9} {m['sim_time_s']:7.1f} {m['wall_time_s']:7.2f} "
              f"{rtf:6.1f} {m['startup_s']:9.2f} {t['perception_per_scan']:14.2f} "
              f"{t['control_per_step']:12.2f} {t['plant_lidar_per_step']:13.2f}"
              + (f" {cpu:6.2f} {cpu_rtfs[-1]:7.1f}" if args.cpu else ""))
    print(f"median real-time factor ({args.scenario}, config {specs[0].config.name}): "
          f"{statistics.median(rtfs):.1f}x (target >= {target}x)")
    if args.cpu:
        print(f"median real-time factor on CPU time: {statistics.median(cpu_rtfs):.1f}x")
    print(f"load average: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
