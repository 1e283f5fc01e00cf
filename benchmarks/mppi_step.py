"""MPPI controller call timings on one core: full ``MPPIController.command`` and a breakdown.

Run: ``.venv/bin/python benchmarks/mppi_step.py [--repeats N] [--integrator euler|rk4]
[--obstacles-only] [--cpu]``.
Prints medians and p90s (and ns per sample-step for the K / T scaling, and the
MPPIConfig.precision float32 row beside float64's, and the paper preset's controller at its
own K = 500, T = 30); asserts nothing
(speed lives here, not in the tests). Target (issue "MPPI"): one full call (noise, perturb,
rollouts + costs, weights, average) <= 2 ms at K = 1024, T = 50 on one core (issue 17:
<= 0.65 ms in the approach state, <= 0.95 ms at a wall end); with a non-empty obstacle map
(issue "harbour") <= 2.5 ms, measured beside the same call with an empty map (the obstacle
state, last).

The state is fixed, 3 m from the dock center in front and offset toward the port wall's open
end, moving in at 0.3 m/s, so rollouts pass within reach of a wall (hull clearance evaluated),
enter the arrival and hold radii and the entrance test runs. The observer stays on (it is part
of the call), but its estimate is zeroed before each timed call: with the state held fixed it
would read the missing motion as an ever larger disturbance (up to its 24 N bound), which
no closed loop produces and under which forward-Euler rollouts diverge.
"""

from __future__ import annotations

import os

# "One core" (README, Benchmarks): must be set before numpy / numba are imported.
os.environ["NUMBA_NUM_THREADS"] = "1"
os.environ["OMP_NUM_THREADS"] = "1"

import argparse  # noqa: E402
import math  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402

import numpy as np  # noqa: E402
from _timing import report, timeit  # noqa: E402

from mppidock.config import (  # noqa: E402
    COST_TERM_NAMES,
    CostConfig,
    DockConfig,
    MPPIConfig,
    VesselParams,
)
from mppidock.control import kernel as K  # noqa: E402
from mppidock.control import mppi as mppi_module  # noqa: E402
from mppidock.control.mppi import MPPIController  # noqa: E402
from mppidock.control.noise import standard_normal_f32  # noqa: E402

TARGET_MS = 2.0
SIZES = [(256, 30), (256, 50), (1024, 30), (1024, 50), (4096, 30), (4096, 50)]


def verdict(med: float, target: float) -> str:
    """``meets`` or ``MISSES`` a target [ms] for a median [ms]."""
    return "meets" if med <= target else "MISSES"


def dock_state(dock: DockConfig, x: float, y: float, speed: float) -> np.ndarray:
    """World state at dock-frame ``(x, y)``, heading at the center, surging at ``speed``."""
    psi = math.atan2(-y, -x)
    c, s = math.cos(dock.yaw), math.sin(dock.yaw)
    return np.array([dock.x + c * x - s * y, dock.y + s * x + c * y, dock.yaw + psi,
                     speed, 0.02, 0.01])


# Dock-frame starts 3.0 m from the center: a typical approach through the open face, and the
# worst case for the hull clearance (every rollout starts within reach of a wall end).
# (x, y, speed, issue 17's K = 1024, T = 50 call target [ms]: half the call's time when the
# issue was filed)
STATES = {
    "approach (-2.97, 0.4)": (-2.97, 0.4, 0.3, 0.65),
    "at a wall end (-2.6, 1.5)": (-2.6, 1.5, 0.3, 0.95),
}


def command_fn(ctl: MPPIController, x: np.ndarray, pose: np.ndarray) -> Callable[[], object]:
    """One full controller call from ``x``, the observer's estimate zeroed first."""

    def call():
        ctl.disturbance = np.zeros(5)
        return ctl.command(x, pose)

    return call


def rollout_fn(ctl: MPPIController, x: np.ndarray, pose, dt: float,
               integrator: str) -> Callable[[], object]:
    """``kernel.rollout_costs`` alone on ``ctl``'s buffers (its last call's thrust), from
    ``x`` with the dock at ``pose``, no obstacle map, no poses kept (the observer's
    estimate zeroed, as in :func:`command_fn`)."""
    dock_vec = np.array([pose[0], pose[1], pose[2], math.cos(pose[2]), math.sin(pose[2])])
    integ = K.INTEG_EULER if integrator == "euler" else K.INTEG_RK4
    ctl.disturbance = np.zeros(5)
    return lambda: K.rollout_costs(
        x, ctl._applied, ctl._last_action, ctl._p, ctl.disturbance, dt, integ, dock_vec,
        ctl.field.data, ctl._meta, ctl._W, ctl._q_on, ctl._hull, ctl.field.walls, ctl._costs,
        ctl._terms, ctl._traj, False, np.zeros((2, 2)), np.zeros(5), False)


# The clock of the interleaved rows: wall time, or with --cpu this thread's CPU time (steadier
# on a shared machine, where a wall-clock call may wait for the core).
CLOCK = {"now": time.perf_counter}


def interleaved(calls: dict[str, Callable[[], object]], n: int) -> dict[str, np.ndarray]:
    """``n`` timings [ms] of each call, taken in turn, so that all see the same machine load
    (after 20 untimed calls each)."""
    for _ in range(20):
        for call in calls.values():
            call()
    now = CLOCK["now"]
    times: dict[str, list[float]] = {name: [] for name in calls}
    for _ in range(n):
        for name, call in calls.items():
            t0 = now()
            call()
            times[name].append(now() - t0)
    return {name: np.array(t) * 1e3 for name, t in times.items()}


def precision_rows(x: np.ndarray, args, vessel, dock, cost, avoid=None, scans=(),
                   target17: float | None = None) -> None:
    """K = 1024, T = 50 at MPPIConfig.precision float64 and float32, interleaved (the
    float32 option: docs/mppi.md, "Precision"); with ``scans``, each controller's obstacle
    map is filled from them first; with ``target17``, each row says whether it meets issue
    17's call target [ms] for the state."""
    calls = {}
    for prec in ("float64", "float32"):
        cfg = MPPIConfig(samples=1024, horizon=50, integrator=args.integrator, precision=prec)
        ctl = MPPIController(vessel, cfg, cost, dock, np.random.default_rng(1), avoid=avoid)
        if scans:
            from mppidock.perception import DockPerception

            perception = DockPerception(dock)
            for scan in scans:
                ctl.observe(scan, perception.update(scan))
        calls[prec] = command_fn(ctl, x, dock.pose)
    t = interleaved(calls, args.repeats)
    base = float(np.median(t["float64"]))
    for prec, ms in t.items():
        med = float(np.median(ms))
        note = f"   {med * 1e6 / (1024 * 50):5.1f} ns/sample-step   x{med / base:.2f}"
        if target17 is not None:
            note += f"   [issue 17's {target17} ms: {verdict(med, target17)}]"
        report(f"command K= 1024 T= 50, precision {prec}", med, float(np.percentile(ms, 90)),
               note)


def python_overhead(ctl: MPPIController, x: np.ndarray, pose: np.ndarray, n: int) -> float:
    """Median ms of ``command`` with noise, perturb and rollout_costs stubbed out: what is
    left is mppi.py's own work (checks, observer, path_weights, weighted_sequence, copies)."""
    eps = standard_normal_f32(ctl.rng, (4, ctl.mppi.noise_knots, ctl.mppi.samples))
    costs, terms = ctl._costs.copy(), ctl._terms.copy()

    def rollout_stub(*args):
        ctl._costs[:] = costs  # as the kernel leaves them: a realistic weighting follows
        ctl._terms[:] = terms

    saved = K.perturb, K.rollout_costs, mppi_module.standard_normal_f32
    K.perturb, K.rollout_costs = (lambda *a: None), rollout_stub
    mppi_module.standard_normal_f32 = lambda rng, shape: eps
    try:
        med, _ = timeit(command_fn(ctl, x, pose), n)
    finally:
        K.perturb, K.rollout_costs, mppi_module.standard_normal_f32 = saved
    return med


def run_state(label: str, x: np.ndarray, target17: float, args, vessel, dock,
              cost) -> None:
    print(f"\n== {label}: state {np.round(x, 3).tolist()} "
          f"({math.hypot(x[0] - dock.x, x[1] - dock.y):.2f} m from the dock center)")
    for samples, horizon in SIZES:
        cfg = MPPIConfig(samples=samples, horizon=horizon, integrator=args.integrator)
        ctl = MPPIController(vessel, cfg, cost, dock, np.random.default_rng(1))
        repeats = args.repeats if samples < 4096 else max(10, args.repeats // 3)
        med, p90 = timeit(command_fn(ctl, x, dock.pose), repeats)
        # the K / T scaling: ns per sample and horizon step (the fixed ~0.2 ms per call
        # included, so it falls with K T)
        note = f"   {med * 1e6 / (samples * horizon):5.1f} ns/sample-step"
        if (samples, horizon) == (1024, 50):
            note += (f"   [{verdict(med, TARGET_MS)} target {TARGET_MS} ms; "
                     f"issue 17's {target17} ms: {verdict(med, target17)}]")
        report(f"command K={samples:5d} T={horizon:3d} ({repeats} calls)", med, p90, note)

    precision_rows(x, args, vessel, dock, cost, target17=target17)

    # Breakdown at K = 1024, T = 50, each stage on the controller's own buffers.
    cfg = MPPIConfig(samples=1024, horizon=50, integrator=args.integrator)
    ctl = MPPIController(vessel, cfg, cost, dock, np.random.default_rng(2))
    call = command_fn(ctl, x, dock.pose)
    for _ in range(20):  # a warmed-up nominal and temperature
        call()
    last = ctl.last
    share = ", ".join(f"{n} {100 * np.mean(row > 0):.0f}%"
                      for n, row in zip(COST_TERM_NAMES, ctl._terms, strict=True))
    print(f"samples with each term non-zero (K=1024 T=50): {share}; ESS {last.ess:.1f}, "
          f"lambda {last.temperature:.3g}")
    n = args.repeats
    full, full90 = timeit(call, n)
    rng = np.random.default_rng(3)
    shape = (4, cfg.noise_knots, cfg.samples)
    numpy_noise, numpy_noise90 = timeit(
        lambda: rng.standard_normal(shape, dtype=np.float32), n)
    noise, noise90 = timeit(lambda: standard_normal_f32(rng, shape), n)
    eps = standard_normal_f32(rng, shape)
    sigma = last.sigma
    pert, pert90 = timeit(lambda: K.perturb(ctl.U, eps, sigma, vessel.thrust_min,
                                            vessel.thrust_max, cfg.null_sample,
                                            cfg.zero_sample, ctl._applied, ctl._ctrl,
                                            ctl._last_action, math.inf), n)
    roll, roll90 = timeit(rollout_fn(ctl, x, dock.pose, cfg.dt, cfg.integrator), n)
    call()  # restore the controller's own buffers
    costs = ctl._costs.copy()
    weights = np.empty_like(costs)
    pw, _ = timeit(lambda: K.path_weights(costs, ctl.temperature, weights), n)
    U_star = np.empty_like(ctl.U)
    no_order = np.zeros(0, dtype=np.int64)
    no_pick = np.empty((4, cfg.horizon, 0))
    ws, _ = timeit(lambda: K.weighted_sequence(weights, ctl._applied, U_star, no_order,
                                               no_pick), n)
    obs, _ = timeit(lambda: ctl._update_observer(x), n)
    # One call's number of path_weights evaluations (adaptive temperature), counted.
    calls = []
    orig = K.path_weights

    def counting(*a):
        calls.append(1)
        return orig(*a)

    K.path_weights = counting
    try:
        for _ in range(20):
            call()
    finally:
        K.path_weights = orig
    per_call = len(calls) / 20
    over = python_overhead(ctl, x, dock.pose, n)
    print("breakdown at K=1024 T=50:")
    report("  full command", full, full90)
    report("  noise draw (noise.standard_normal_f32)", noise, noise90)
    report("    same numbers through numpy (not used)", numpy_noise, numpy_noise90)
    report("  perturb", pert, pert90)
    report("  rollout_costs", roll, roll90)
    print(f"  {'weights / average / overhead (kernels, noise stubbed)':<50s} "
          f"median {over:8.4f} ms")
    print(f"    of which path_weights {pw:.4f} ms x {per_call:.2f} per call "
          f"(adaptive temperature), weighted_sequence {ws:.4f} ms, observer {obs:.4f} ms")
    print(f"  {'sum of the parts':<50s} median {noise + pert + roll + over:8.4f} ms")


def obstacle_rows(args, vessel, dock, cost) -> None:
    """The obstacle state: 6 m out in front of the berth, heading in between two pilings
    1.2 m ahead (a harbour: quay, boats, the pilings), with the controller's LiDAR map filled
    from ten scans, against the same state and controller with an empty map, measured one
    after the other. Also the map update per scan and the cost-to-go recomputation around
    the obstacles."""
    from mppidock.config import AvoidConfig, LidarConfig
    from mppidock.control.obstacle_costs import obstacle_cost_field
    from mppidock.perception import DockPerception
    from mppidock.sim.simulator import Simulator
    from mppidock.world.geometry import Box, Circle, World, compose

    local = [Box(4.05 + 0.5 + 1.0, 0.0, math.pi / 2, 60.0, 2.0, "quay"),
             Box(3.3, 5.5, 0.0, 1.5, 4.0, "boat"), Box(3.3, -5.0, 0.0, 1.5, 3.0, "boat"),
             Circle(-4.6, 1.5, 0.3, "piling"), Circle(-4.8, -0.7, 0.3, "piling")]
    world_obs = []
    for o in local:
        if isinstance(o, Box):
            p = compose(dock.pose, (o.x, o.y, o.yaw))
            world_obs.append(Box(float(p[0]), float(p[1]), float(p[2]), o.length, o.width))
        else:
            p = compose(dock.pose, (o.x, o.y, 0.0))
            world_obs.append(Circle(float(p[0]), float(p[1]), o.radius))
    x = dock_state(dock, -6.0, 0.4, 0.3)  # 1.2 m short of the two pilings' gap
    sim = Simulator(World(dock=dock, obstacles=tuple(world_obs)), vessel, LidarConfig(), 4)
    scans = [sim.reset(x[:3]).scan] + [sim._scan() for _ in range(9)]
    perception = DockPerception(dock)
    cfg = MPPIConfig(samples=1024, horizon=50, integrator=args.integrator)
    avoid = AvoidConfig()
    with_map = MPPIController(vessel, cfg, cost, dock, np.random.default_rng(5), avoid=avoid)
    empty = MPPIController(vessel, cfg, cost, dock, np.random.default_rng(5), avoid=avoid)
    t_upd = []
    for scan in scans:
        est = perception.update(scan)
        t0 = time.perf_counter()
        with_map.observe(scan, est)
        t_upd.append(time.perf_counter() - t0)
    cells = len(with_map.map.cells)
    print(f"\n== obstacle state: approach (-6.0, 0.4) in a harbour (quay, 2 boats, 2 pilings); "
          f"the controller's map holds {cells} obstacle cells from 10 scans")
    n = args.repeats
    # interleaved, so both rows see the same machine load
    t = interleaved({"empty": command_fn(empty, x, dock.pose),
                     "map": command_fn(with_map, x, dock.pose)}, n)
    ma, mb = t["map"], t["empty"]
    report("command K= 1024 T= 50, no obstacle map", float(np.median(mb)),
           float(np.percentile(mb, 90)),
           f"   {np.median(mb) * 1e6 / (1024 * 50):5.1f} ns/sample-step")
    note = (f"   {np.median(ma) * 1e6 / (1024 * 50):5.1f} ns/sample-step   "
            f"[{verdict(float(np.median(ma)), 2.5)} target 2.5 ms]")
    report(f"command K= 1024 T= 50, obstacle map ({cells} cells)", float(np.median(ma)),
           float(np.percentile(ma, 90)), note)
    share = 100 * np.mean(with_map._terms[K.T_OBSTACLE] > 0)
    print(f"  samples paying obstacle_clear: {share:.0f}%")
    print("  with the obstacle map, by precision:")
    precision_rows(x, args, vessel, dock, cost, avoid=avoid, scans=scans)
    upd = np.array(t_upd[1:]) * 1e3
    report("  map update per scan (10 scans)", float(np.median(upd)),
           float(np.percentile(upd, 90)))
    pose = dock.pose
    fld, fld90 = timeit(lambda: obstacle_cost_field(dock, cost, avoid, pose,
                                                    with_map.map.cells), max(5, n // 20))
    report("  cost-to-go around the obstacles (at most every 2 s)", fld, fld90)


def paper_rows(args) -> None:
    """The paper preset's controller (``mppidock config --config paper``: K = 500, T = 30,
    white noise, the cost terms as printed) at the two states: the full call, and
    ``rollout_costs`` alone (its heading error takes kernel.atan2_vec, docs/costs.md "Speed
    round 9")."""
    from mppidock.config import paper_config

    cfg = paper_config()
    m = cfg.mppi
    print(f"\n== paper preset (K={m.samples} T={m.horizon}, formulation "
          f"{cfg.cost.formulation}, noise_knots {m.noise_knots})")
    for label, (x, y, speed, _target) in STATES.items():
        paper_state(args, cfg, label, dock_state(cfg.dock, x, y, speed))


def paper_state(args, cfg, label: str, state: np.ndarray) -> None:
    """:func:`paper_rows` at one state."""
    m = cfg.mppi
    ctl = MPPIController(cfg.vessel, m, cfg.cost, cfg.dock, np.random.default_rng(1))
    call = command_fn(ctl, state, cfg.dock.pose)
    for _ in range(20):
        call()
    per = 1e6 / (m.samples * m.horizon)  # ms -> ns per sample-step
    med, p90 = timeit(call, args.repeats)
    report(f"  command, {label}", med, p90, f"   {med * per:5.1f} ns/sample-step")
    med, p90 = timeit(rollout_fn(ctl, state, cfg.dock.pose, m.dt, m.integrator),
                      args.repeats)
    report("    rollout_costs", med, p90, f"   {med * per:5.1f} ns/sample-step")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=100, help="timed calls per size")
    parser.add_argument("--integrator", choices=("euler", "rk4"), default="euler")
    parser.add_argument("--obstacles-only", action="store_true",
                        help="only the obstacle state's rows (with the no-obstacle row beside)")
    parser.add_argument("--cpu", action="store_true",
                        help="time the interleaved rows (the obstacle state's and the precision "
                             "rows) by this thread's CPU time instead of wall time")
    args = parser.parse_args(argv)
    if args.cpu:
        CLOCK["now"] = time.thread_time

    print(f"set NUMBA_NUM_THREADS={os.environ['NUMBA_NUM_THREADS']} "
          f"OMP_NUM_THREADS={os.environ['OMP_NUM_THREADS']} before importing numpy/numba")
    try:
        print(f"load average (1, 5, 15 min): {os.getloadavg()}, cpus: {os.cpu_count()}")
    except OSError:
        pass
    vessel, dock, cost = VesselParams(), DockConfig(), CostConfig()
    print(f"default cost (formulation {cost.formulation}, none of "
          f"{len(COST_TERM_NAMES)} terms disabled; w_dock_entrance = {cost.w_dock_entrance} by "
          f"default, computed all the same); rollout integrator {args.integrator}")
    t0 = time.perf_counter()
    ctl = MPPIController(vessel, MPPIConfig(samples=64, horizon=10,
                                            integrator=args.integrator), cost, dock,
                         np.random.default_rng(0))
    ctl.command(dock_state(dock, -3.0, 0.0, 0.3), dock.pose)
    print(f"start-up (field build + JIT / cache load + first call): "
          f"{(time.perf_counter() - t0) * 1e3:.1f} ms")
    if args.obstacles_only:
        obstacle_rows(args, vessel, dock, cost)
        return 0
    for label, (x, y, speed, target17) in STATES.items():
        run_state(label, dock_state(dock, x, y, speed), target17, args, vessel, dock, cost)
    paper_rows(args)
    obstacle_rows(args, vessel, dock, cost)
    try:
        print(f"\nload average at the end: {os.getloadavg()}")
    except OSError:
        pass
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
