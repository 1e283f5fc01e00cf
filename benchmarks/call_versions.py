"""Controller calls of several versions of mppidock, interleaved block by block on one core.

Run: ``.venv/bin/python benchmarks/call_versions.py --version NAME=SRC[:PRECISION] ...
[--blocks N] [--calls N] [--cpu C]``, e.g. with a worktree of an older commit::

    git worktree add /tmp/before 45aba26
    .venv/bin/python benchmarks/call_versions.py --version before=/tmp/before/src \\
        --version float64=src:float64 --version float32=src:float32

Each version runs in a worker process of its own (``PYTHONPATH=SRC``, this interpreter,
pinned to core ``--cpu`` when ``taskset`` exists), holding one controller per state (K 1024,
T 50; the states of ``mppi_step.py``; the observer's estimate zeroed before each call, as
there). The workers take turns, one block of ``--calls`` calls each, the order reversed
every block, so that every version sees the same host: the host changes speed by up to 2x
from hour to hour, so versions timed apart compare badly. ``PRECISION`` sets
``MPPIConfig.precision`` (leave it out for a version without the option). Prints, per state
and version, the median of the block medians [ms] and, against the first version, the ratio
of those medians and the median and p10-p90 of the per-block ratios (docs/costs.md, "Float32
rollouts"). Asserts nothing.
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path


def worker(precision: str, states: str) -> None:
    """One controller per state (``states``: ``x,y,speed;...``, dock frame); for each ``INDEX
    N`` line on stdin, time N calls of that state's controller and print the median [ms].

    It runs on the version under test (``PYTHONPATH``), so it imports only what every
    version has (``mppi_step.py`` imports this version's modules): its world state from the
    dock-frame one is ``mppi_step.dock_state``'s formula, written out."""
    os.environ["NUMBA_NUM_THREADS"] = "1"
    os.environ["OMP_NUM_THREADS"] = "1"
    import numpy as np

    from mppidock.config import CostConfig, DockConfig, MPPIConfig, VesselParams
    from mppidock.control.mppi import MPPIController

    vessel, dock, cost = VesselParams(), DockConfig(), CostConfig()
    kw = {"precision": precision} if precision else {}
    calls = []
    for x, y, speed in (map(float, s.split(",")) for s in states.split(";")):
        ctl = MPPIController(vessel, MPPIConfig(samples=1024, horizon=50, **kw), cost, dock,
                             np.random.default_rng(1))
        psi = math.atan2(-y, -x)
        c, s = math.cos(dock.yaw), math.sin(dock.yaw)
        state = np.array([dock.x + c * x - s * y, dock.y + s * x + c * y, dock.yaw + psi,
                          speed, 0.02, 0.01])

        def call(ctl=ctl, state=state):
            ctl.disturbance = np.zeros(5)
            return ctl.command(state, dock.pose)

        for _ in range(30):
            call()
        calls.append(call)
    print("ready", flush=True)
    for line in sys.stdin:
        index, n = (int(v) for v in line.split())
        times = []
        for _ in range(n):
            t0 = time.perf_counter()
            calls[index]()
            times.append(time.perf_counter() - t0)
        print(f"{float(np.median(times)) * 1e3:.6f}", flush=True)


def _version(text: str) -> tuple[str, Path, str]:
    name, sep, rest = text.partition("=")
    src, _, precision = rest.partition(":")
    if not sep or not name or not src:
        raise argparse.ArgumentTypeError(f"expected NAME=SRC[:PRECISION], got {text!r}")
    if not (Path(src) / "mppidock").is_dir():
        raise argparse.ArgumentTypeError(f"{src!r} holds no mppidock package (expected a "
                                         "src folder)")
    if precision not in ("", "float64", "float32"):
        raise argparse.ArgumentTypeError(f"precision must be float64 or float32, got "
                                         f"{precision!r}")
    return name, Path(src).resolve(), precision


def _positive(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}")
    return value


def main() -> None:
    import numpy as np
    from mppi_step import STATES  # (benchmarks/, this script's folder)

    states = ";".join(f"{x},{y},{speed}" for x, y, speed, _target in STATES.values())
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--version", type=_version, action="append", required=True,
                    help="NAME=SRC[:PRECISION], two or more; ratios are against the first")
    ap.add_argument("--blocks", type=_positive, default=150, help="blocks (default 150)")
    ap.add_argument("--calls", type=_positive, default=20,
                    help="calls per block (default 20)")
    ap.add_argument("--cpu", type=int, default=1, help="the core to pin to (default 1)")
    args = ap.parse_args()
    if len(args.version) < 2:
        ap.error("give two or more --version")
    names = [v[0] for v in args.version]
    if len(set(names)) != len(names):
        ap.error(f"version names must differ, got {names}")
    pin = ["taskset", "-c", str(args.cpu)] if shutil.which("taskset") else []
    procs = {}
    for name, src, precision in args.version:
        env = dict(os.environ, PYTHONPATH=str(src))
        procs[name] = subprocess.Popen(
            [*pin, sys.executable, __file__, "--worker", precision, states],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE, text=True, env=env)
    listed = ", ".join(f"{n}={s}" + (f":{p}" if p else "") for n, s, p in args.version)
    print(f"versions: {listed}; {args.blocks} blocks of {args.calls} calls each, "
          f"pinned: {bool(pin)}")
    for name, proc in procs.items():
        if proc.stdout.readline().strip() != "ready":
            sys.exit(f"call_versions: the worker of {name!r} did not start")
    ms = {(n, i): [] for n in names for i in range(len(STATES))}
    for b in range(args.blocks):
        for i in range(len(STATES)):
            for name in (names if b % 2 == 0 else names[::-1]):
                procs[name].stdin.write(f"{i} {args.calls}\n")
                procs[name].stdin.flush()
                ms[(name, i)].append(float(procs[name].stdout.readline()))
        if (b + 1) % 50 == 0:
            print(f"  {b + 1}/{args.blocks} blocks", flush=True)
    for proc in procs.values():
        proc.stdin.close()
        proc.wait()
    base = names[0]
    for i, label in enumerate(STATES):
        print(f"\n== {label}, K 1024, T 50")
        ref = np.array(ms[(base, i)])
        for name in names:
            t = np.array(ms[(name, i)])
            line = f"  {name:12s} median {np.median(t):7.4f} ms"
            if name != base:
                r = ref / t
                line += (f"   {base} / {name}: {np.median(ref) / np.median(t):.2f} (per block "
                         f"{np.median(r):.2f}, p10-p90 {np.percentile(r, 10):.2f}-"
                         f"{np.percentile(r, 90):.2f})")
            print(line)


if __name__ == "__main__":
    if len(sys.argv) == 4 and sys.argv[1] == "--worker":
        worker(sys.argv[2], sys.argv[3])
    else:
        main()
