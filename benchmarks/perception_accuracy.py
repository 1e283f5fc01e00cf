"""Dock detection accuracy and speed from single LiDAR scans, robust chain vs the paper's.

Run: ``.venv/bin/python benchmarks/perception_accuracy.py [--quick] [--seeds N]``;
``--conditions [LIST]`` instead gives one row per harbour condition (range noise 0.1 / 0.2 /
0.3 m and 0.1 m + 0.02 m/m, dropout 30 % / 50 % (and 30 % as NaN), 5 % spray, the harsh
sensor, a quay 0 / 0.2 / 0.5 / 2 m behind the back wall, moored boxes beside the berth, no
dock with generic clutter and with dock-like shapes, two berths 12 m apart) and
``--tracked [LIST]`` drives of 25-40 scans at 5 Hz, tracker vs the detector alone on the last
scan; their scans come from ``benchmarks/harbour_scans.py`` (its own sensor model, so the
same seeds give the same scans against any version of the perception code).

Sweep (dock frame; every case is converted to the world with the dock at a random center near
the paper's (10, -5) and yaw in {0, 30, 90, 135} deg; vessel heading random; sigma 0.1 m range
noise, 3600 beams, 50 m):

* ``axis``: on the dock axis in front, 5-30 m from the center;
* ``oblique``: +-30 and +-60 deg off the axis, 5-30 m;
* ``lateral``: beside the berth, 5-20 m;
* ``behind``: behind the back wall, 5-30 m;
* ``inside``: inside the berth;
* ``cluttered``: axis / oblique views with random boxes and pilings around the dock.

"In view" is decided from noise-free ground truth: a wall is in view when >= 20 beams hit it
first (each wall's box cast alone and compared with the whole scene). "Detected" = status not
``none`` and center error < 0.5 m; errors are over the estimates that are not ``none``.
False detections: clutter-only scans (no dock within range) that give any estimate.
Columns: ``o_*`` heading error, ``ax_p50`` the same modulo 180 deg (the paper's chain never
resolves which way the berth opens); ``ms_p50`` wall-clock and ``cpu_p50`` thread CPU time
per scan, medians.

The detector is handed a ``DockConfig`` whose pose is deliberately wrong: only its nominal
dimensions may be used. Prints tables; asserts nothing (speed lives here, not in the tests).
"""

from __future__ import annotations

import os

# "One core" (README, Benchmarks): set before numpy / numba / sklearn are imported.
os.environ["NUMBA_NUM_THREADS"] = "1"
os.environ["OMP_NUM_THREADS"] = "1"

import argparse  # noqa: E402
import math  # noqa: E402
import time  # noqa: E402
from dataclasses import dataclass, replace  # noqa: E402

import harbour_scans as hs  # noqa: E402  (benchmarks/, beside this script)
import numpy as np  # noqa: E402

from mppidock.config import DockConfig, LidarConfig  # noqa: E402
from mppidock.perception import DockPerception, PerceptionConfig, detect_dock  # noqa: E402
from mppidock.perception.config import METHODS  # noqa: E402
from mppidock.sensors.lidar import Lidar, cast_rays  # noqa: E402
from mppidock.world.geometry import Box, Circle, World, compose  # noqa: E402

YAWS_DEG = (0.0, 30.0, 90.0, 135.0)
IN_VIEW_BEAMS = 20
DETECT_M = 0.5
# Acceptance for the default method wherever >= 2 walls are in view (issue "Dock detection")
TARGETS = {"center_p50": 0.10, "center_p95": 0.25, "ori_p50": 1.0, "ori_p95": 3.0,
           "detect": 0.99, "ms_p50": 5.0}
FAMILIES = ("axis", "oblique", "lateral", "behind", "inside", "cluttered")


@dataclass
class Case:
    family: str
    dock: DockConfig
    pose: np.ndarray  # (3,) world vessel pose
    obstacles: tuple


@dataclass
class Row:
    family: str
    walls: int
    status: str
    center_err: float
    ori_err_deg: float
    ms: float
    cpu_ms: float


def _clutter(rng: np.random.Generator, around: np.ndarray, keep_out: list[tuple], n: int,
             spread: float) -> tuple:
    """``n`` random boxes / pilings within ``spread`` of ``around``, clear of ``keep_out``
    discs ``(x, y, radius)``."""
    out = []
    while len(out) < n:
        p = around + rng.uniform(-spread, spread, 2)
        if rng.random() < 0.6:
            length, width = rng.uniform(0.3, 3.0, 2)
            size = 0.5 * math.hypot(length, width)
            ob = Box(float(p[0]), float(p[1]), float(rng.uniform(-math.pi, math.pi)),
                     float(length), float(width))
        else:
            size = float(rng.uniform(0.1, 1.5))
            ob = Circle(float(p[0]), float(p[1]), size)
        if all(math.hypot(p[0] - x, p[1] - y) > r + size for x, y, r in keep_out):
            out.append(ob)
    return tuple(out)


def make_cases(seeds: int, quick: bool) -> list[Case]:
    """The sweep; each case's randomness depends only on (seed, family, index, yaw)."""
    dists = (5.0, 10.0, 20.0, 30.0) if quick else (5.0, 10.0, 15.0, 20.0, 25.0, 30.0)
    cases: list[Case] = []
    for seed in range(seeds):
        for yi, yaw_deg in enumerate(YAWS_DEG):
            specs = []
            specs += [("axis", (-r, 0.0), 0) for r in dists]
            specs += [("oblique", (-r * math.cos(math.radians(a)),
                                   r * math.sin(math.radians(a))), 0)
                      for a in (30.0, -30.0, 60.0, -60.0) for r in (5.0, 10.0, 20.0, 30.0)]
            specs += [("lateral", (None, s * r), 0) for s in (1.0, -1.0)
                      for r in (5.0, 10.0, 20.0)]
            specs += [("behind", (r, None), 0) for r in (5.0, 10.0, 20.0, 30.0)]
            specs += [("inside", (None, None), 0) for _ in range(4)]
            specs += [("cluttered", (-r * math.cos(math.radians(a)),
                                     r * math.sin(math.radians(a))), 6)
                      for a in (0.0, 30.0, -30.0, 60.0, -60.0) for r in (10.0, 20.0)]
            for ci, (fam, (x, y), n_clutter) in enumerate(specs):
                rng = np.random.default_rng(
                    np.random.SeedSequence([seed, FAMILIES.index(fam), ci, yi]))
                center = np.array([10.0, -5.0]) + rng.uniform(-5.0, 5.0, 2)
                dock = DockConfig(x=float(center[0]), y=float(center[1]),
                                  yaw=math.radians(yaw_deg))
                if fam == "lateral":
                    x = float(rng.uniform(-1.5, 1.5))
                if fam == "behind":
                    y = float(rng.uniform(-1.0, 1.0))
                if fam == "inside":
                    x, y = float(rng.uniform(-2.5, 1.0)), float(rng.uniform(-1.2, 1.2))
                local = (x, y, float(rng.uniform(-math.pi, math.pi)))
                pose = compose(dock.pose, local)
                obstacles = ()
                if n_clutter:
                    obstacles = _clutter(rng, 0.5 * (center + pose[:2]),
                                         [(center[0], center[1], 5.0),
                                          (pose[0], pose[1], 2.0)], n_clutter, 15.0)
                cases.append(Case(fam, dock, pose, obstacles))
    return cases


def walls_in_view(world: World, pose: np.ndarray, lidar: Lidar) -> int:
    """Walls hit first by >= IN_VIEW_BEAMS noise-free beams."""
    segs = np.ascontiguousarray(world.segment_array())
    circles = np.ascontiguousarray(world.circle_array())
    full = cast_rays(pose[0], pose[1], pose[2], lidar.angles, segs, circles,
                     lidar.config.max_range)
    empty = np.zeros((0, 3))
    n = 0
    for w in range(3):  # world.segment_array(): the three walls' 4 edges come first
        alone = cast_rays(pose[0], pose[1], pose[2], lidar.angles,
                          np.ascontiguousarray(segs[4 * w:4 * w + 4]), empty,
                          lidar.config.max_range)
        with np.errstate(invalid="ignore"):  # inf - inf where neither hits
            hits = np.isfinite(full) & (np.abs(alone - full) < 1e-9)
        n += int(hits.sum() >= IN_VIEW_BEAMS)
    return n


# PerceptionConfig settings every run of this process uses (--report-min-walls)
OPTIONS: dict = {}


def nominal_only(dock: DockConfig) -> DockConfig:
    """The dimensions of ``dock`` with a deliberately wrong pose (perception must not read
    it)."""
    return replace(dock, x=-777.0, y=555.0, yaw=2.5)


def run_method(method: str, scans, cases, walls) -> list[Row]:
    cfg = PerceptionConfig(method=method, **OPTIONS)
    rows = []
    detect_dock(scans[0], nominal_only(cases[0].dock), cfg)  # warm-up (JIT, imports)
    for scan, case, nw in zip(scans, cases, walls, strict=True):
        nominal = nominal_only(case.dock)
        c0, t0 = time.thread_time(), time.perf_counter()
        est = detect_dock(scan, nominal, cfg)
        ms = (time.perf_counter() - t0) * 1e3
        cpu_ms = (time.thread_time() - c0) * 1e3
        if est.status == "none":
            ce = oe = float("nan")
        else:
            ce = float(np.hypot(*(est.center - case.dock.pose[:2])))
            oe = abs(math.degrees((est.theta - case.dock.yaw + math.pi) % (2 * math.pi)
                                  - math.pi))
        rows.append(Row(case.family, nw, est.status, ce, oe, ms, cpu_ms))
    return rows


def pct(a: np.ndarray, q: float) -> float:
    return float(np.percentile(a, q)) if a.size else float("nan")


def summarize(rows: list[Row]) -> dict:
    n = len(rows)
    found = [r for r in rows if r.status != "none"]
    ce = np.array([r.center_err for r in found])
    oe = np.array([r.ori_err_deg for r in found])
    det = sum(1 for r in found if r.center_err < DETECT_M)
    return {"n": n, "detect": det / n if n else float("nan"),
            "full": sum(r.status == "full" for r in rows) / n if n else float("nan"),
            "center_p50": pct(ce, 50), "center_p95": pct(ce, 95),
            "ori_p50": pct(oe, 50), "ori_p95": pct(oe, 95),
            "axis_p50": pct(np.minimum(oe, 180.0 - oe), 50),
            "ms_p50": float(np.median([r.ms for r in rows])) if n else float("nan"),
            "cpu_p50": float(np.median([r.cpu_ms for r in rows])) if n else float("nan")}


HEADER = (f"{'method':<7s} {'group':<12s} {'n':>5s} {'detect%':>8s} {'full%':>6s} "
          f"{'c_p50 m':>8s} {'c_p95 m':>8s} {'o_p50 deg':>9s} {'o_p95 deg':>9s} "
          f"{'ax_p50':>6s} "
          f"{'ms_p50':>7s} {'cpu_p50':>7s}")


def fmt(method: str, group: str, s: dict) -> str:
    return (f"{method:<7s} {group:<12s} {s['n']:>5d} {100 * s['detect']:>8.1f} "
            f"{100 * s['full']:>6.1f} {s['center_p50']:>8.3f} {s['center_p95']:>8.3f} "
            f"{s['ori_p50']:>9.2f} {s['ori_p95']:>9.2f} {s['axis_p50']:>6.2f} "
            f"{s['ms_p50']:>7.2f} "
            f"{s['cpu_p50']:>7.2f}")


def clutter_only(seeds: int, n_per_seed: int, lidar_cfg: LidarConfig):
    """Scans with random boxes / pilings and no dock within range."""
    scans = []
    far = DockConfig(x=5.0e3, y=5.0e3)
    for seed in range(seeds):
        for i in range(n_per_seed):
            rng = np.random.default_rng(np.random.SeedSequence([seed, 99, i]))
            pose = np.array([*rng.uniform(-20.0, 20.0, 2), rng.uniform(-math.pi, math.pi)])
            obstacles = _clutter(rng, pose[:2], [(pose[0], pose[1], 2.0)],
                                 int(rng.integers(6, 13)), 25.0)
            lidar = Lidar(World(dock=far, obstacles=obstacles), lidar_cfg)
            scans.append(lidar.scan(pose, 0.0, rng))
    return scans, far


# ----------------------------------------------------------------------------- harbour
def _scan_obj(ranges: np.ndarray, pose: np.ndarray, stamp: float = 0.0):
    from types import SimpleNamespace

    return SimpleNamespace(ranges=ranges, angles=hs.ANGLES, pose=np.asarray(pose, float),
                           stamp=float(stamp), max_range=hs.MAX_RANGE)


def _errors(est, dock_pose) -> tuple[float, float]:
    ce = float(np.hypot(*(np.asarray(est.center) - dock_pose[:2])))
    oe = abs(math.degrees((est.theta - dock_pose[2] + math.pi) % (2 * math.pi) - math.pi))
    return ce, oe


COND_HEADER = (f"{'condition':<18s} {'n':>4s} {'detect%':>8s} {'full%':>6s} {'c_p50':>6s} "
               f"{'c_p95':>6s} {'o_p50':>6s} {'o_p95':>6s} {'o_p95in':>7s} {'false%':>7s} "
               f"{'fullF%':>6s} {'ms_p50':>7s} {'cpu_p50':>7s}")


def run_conditions(n_cases: int, names: list[str]) -> None:
    """One row per harbour condition (benchmarks/harbour_scans.py); see --conditions."""
    nominal = nominal_only(DockConfig())
    cfg = PerceptionConfig(**OPTIONS)
    warm = hs.make_case("clean", np.random.default_rng(0), DockConfig())
    detect_dock(_scan_obj(hs.scan_of(warm, hs.Sensor(), np.random.default_rng(0)), warm.pose),
                nominal, cfg)
    print("detect% = status not none and center within 0.5 m of the berth (two_berths: of "
          "the nearer one); c_* center error [m], o_* heading error [deg] over detections; "
          "o_p95in: views showing an inner face; false% (no dock: any estimate) and fullF% "
          "(a `full` one); ms_p50 wall-clock and cpu_p50 thread CPU time per scan [ms], "
          "medians")
    print(COND_HEADER)
    # status, alternatives listed, walls of a U shape in view (the dock cases' rule)
    shape_rows: dict[str, list[tuple[str, int, int]]] = {}
    for name in names:
        spec = hs.CONDITIONS[name]
        ce, oe, oe_in, ms, cpu, det, full, false, false_full = [], [], [], [], [], 0, 0, 0, 0
        prior_right = prior_n = 0
        for i in range(n_cases):
            rng = np.random.default_rng(np.random.SeedSequence([hs_seed(name), i]))
            case = hs.make_case(name, rng, DockConfig())
            scan = _scan_obj(hs.scan_of(case, spec["sensor"], rng), case.pose)
            c0, t0 = time.thread_time(), time.perf_counter()
            est = detect_dock(scan, nominal, cfg)
            ms.append((time.perf_counter() - t0) * 1e3)
            cpu.append((time.thread_time() - c0) * 1e3)
            if case.dock is None:
                false += est.status != "none"
                false_full += est.status == "full"
                walls = hs.walls_in_view(case) if case.shape.startswith("U_") else 0
                shape_rows.setdefault(case.shape, []).append((est.status, len(est.hypotheses),
                                                              walls))
                continue
            full += est.status == "full"
            target = case.dock.pose
            if case.others:  # the nearer berth is the one expected without a prior
                cands = [case.dock.pose, np.asarray(case.others[0])]
                target = min(cands, key=lambda q: math.hypot(*(q[:2] - case.pose[:2])))
                prior_n += 1
                asked = cands[int(rng.integers(2))]
                prior = np.array([asked[0] + rng.normal(0, 1.0), asked[1] + rng.normal(0, 1.0),
                                  asked[2] + rng.normal(0, math.radians(5.0))])
                got = _detect_with_prior(scan, nominal, cfg, prior)
                if got is not None and got.status != "none":
                    pc, po = _errors(got, asked)
                    prior_right += pc < DETECT_M and po < 10.0
            if est.status == "none":
                continue
            c, o = _errors(est, target)
            det += c < DETECT_M
            ce.append(c)
            oe.append(o)
            if case.inner:
                oe_in.append(o)
        n = n_cases
        has_dock = spec["kind"] not in ("no_dock_clutter", "no_dock_shape")
        ce_a, oe_a, oi_a = np.array(ce), np.array(oe), np.array(oe_in)
        print(f"{name:<18s} {n:>4d} "
              f"{(100 * det / n if has_dock else float('nan')):>8.1f} "
              f"{(100 * full / n if has_dock else float('nan')):>6.1f} "
              f"{pct(ce_a, 50):>6.3f} {pct(ce_a, 95):>6.3f} {pct(oe_a, 50):>6.2f} "
              f"{pct(oe_a, 95):>6.2f} {pct(oi_a, 95):>7.2f} "
              f"{(100 * false / n if not has_dock else float('nan')):>7.1f} "
              f"{(100 * false_full / n if not has_dock else float('nan')):>6.1f} "
              f"{float(np.median(ms)):>7.2f} {float(np.median(cpu)):>7.2f}")
        if prior_n:
            print(f"{'  with prior':<18s} {prior_n:>4d}  asked berth picked "
                  f"{100 * prior_right / prior_n:.1f}% (prior: +-1 m, +-5 deg)"
                  if _HAS_PRIOR else f"{'  with prior':<18s} (DockPerception takes no prior)")
    if shape_rows:
        print()
        print("no_dock_shapes by shape: estimates (any / with no alternatives listed / full) "
              "out of n")
        groups = [(shape, shape_rows.get(shape, [])) for shape in hs.SHAPES]
        wrong = [x for shape, st in groups if shape.startswith("U_") for x in st]
        groups.append(("U_wrong", wrong))
        # the views the dock cases are drawn from: >= 2 of the shape's walls in view (a
        # single wall of the nominal length is the berth's own single-wall view)
        groups.append(("U_wrong_2w", [x for x in wrong if x[2] >= 2]))
        for shape, st in groups:
            if st:
                anyd = sum(s != "none" for s, _, _ in st)
                alone = sum(s != "none" and k == 0 for s, k, _ in st)
                fl = sum(s == "full" for s, _, _ in st)
                print(f"  {shape:<10s} n={len(st):>4d}  any {100 * anyd / len(st):5.1f}%  "
                      f"alone {100 * alone / len(st):5.1f}%  full {100 * fl / len(st):5.1f}%")


def hs_seed(name: str) -> int:
    """A fixed integer per condition name (stable across runs and Python versions)."""
    return sum((k + 1) * ord(ch) for k, ch in enumerate(name))


try:  # the prior is new with issue 11; the benchmark also runs against older code
    import inspect

    _HAS_PRIOR = "prior" in inspect.signature(DockPerception).parameters
except (TypeError, ValueError):  # pragma: no cover
    _HAS_PRIOR = False


def _detect_with_prior(scan, nominal, cfg, prior):
    if not _HAS_PRIOR:
        return None
    per = DockPerception(nominal, cfg, prior=prior, prior_sigma=(1.5, math.radians(10.0)))
    return per.update(scan)


def run_tracked(n_drives: int, names: list[str]) -> None:
    """Drives of 25-40 scans at 5 Hz: the tracker's estimate after the last scan vs the
    detector alone on that scan (right = center within 0.5 m and heading within 10 deg)."""
    nominal = nominal_only(DockConfig())
    cfg = PerceptionConfig(**OPTIONS)
    print("right = center within 0.5 m and heading within 10 deg after the drive's last scan; "
          "worse = drives where the detector alone is right and the tracker is not; "
          "worse_u = the same where the last scan is unambiguous (the detector lists no "
          "alternative reading)")
    print(f"{'condition':<12s} {'drives':>6s} {'scans':>6s} {'tracker%':>9s} {'detector%':>10s} "
          f"{'worse%':>7s} {'worse_u%':>8s} {'trk c_p95':>9s} {'trk o_p95':>9s} "
          f"{'ms/scan':>8s}")
    for name in names:
        spec = hs.CONDITIONS[name]
        t_right = d_right = worse = worse_u = scans = 0
        tce, toe, ms = [], [], []
        for i in range(n_drives):
            rng = np.random.default_rng(np.random.SeedSequence([hs_seed(name), 1000 + i]))
            case, poses = hs.make_drive(name, rng, DockConfig())
            per = DockPerception(nominal, cfg)
            est = None
            last = None
            for k, pose in enumerate(poses):
                ranges = hs.noisy(hs.cast(pose, case.segments, case.circles), spec["sensor"],
                                  rng)
                last = _scan_obj(ranges, pose, 0.2 * k)
                t0 = time.perf_counter()
                est = per.update(last)
                ms.append((time.perf_counter() - t0) * 1e3)
                scans += 1
            single = detect_dock(last, nominal, cfg)
            ok_t = ok_d = False
            if est.status != "none":
                c, o = _errors(est, case.dock.pose)
                tce.append(c)
                toe.append(o)
                ok_t = c < DETECT_M and o < 10.0
            if single.status != "none":
                c, o = _errors(single, case.dock.pose)
                ok_d = c < DETECT_M and o < 10.0
            t_right += ok_t
            d_right += ok_d
            worse += ok_d and not ok_t
            worse_u += ok_d and not ok_t and not single.hypotheses
        n = n_drives
        print(f"{name:<12s} {n:>6d} {scans:>6d} {100 * t_right / n:>9.1f} "
              f"{100 * d_right / n:>10.1f} {100 * worse / n:>7.1f} {100 * worse_u / n:>8.1f} "
              f"{pct(np.array(tce), 95):>9.3f} {pct(np.array(toe), 95):>9.2f} "
              f"{float(np.median(ms)):>8.2f}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer distances and seeds")
    parser.add_argument("--seeds", type=int, default=None,
                        help="noise / placement seeds (default 5, --quick 2)")
    parser.add_argument("--methods", default="robust,paper",
                        help="comma-separated methods (default robust,paper)")
    parser.add_argument("--conditions", nargs="?", const="all", default=None,
                        metavar="LIST",
                        help="instead of the sweep: the harbour conditions (comma-separated "
                             f"from {', '.join(hs.CONDITIONS)}; default all), one row each")
    parser.add_argument("--tracked", nargs="?", const="all", default=None, metavar="LIST",
                        help="instead of the sweep: tracked drives (comma-separated from "
                             f"{', '.join(hs.TRACKED)}; default all)")
    parser.add_argument("--cases", type=int, default=200,
                        help="scans per condition / drives per tracked condition (default "
                             "200 / a quarter of it)")
    parser.add_argument("--report-min-walls", type=int, default=None, metavar="N",
                        help="PerceptionConfig.report_min_walls for every run (default: "
                             "the configuration's, 1; docs/perception.md, \"Single-wall "
                             "readings\")")
    args = parser.parse_args(argv)
    OPTIONS.clear()
    if args.report_min_walls is not None:
        OPTIONS["report_min_walls"] = args.report_min_walls
        try:  # a bad value fails here, before any scan
            PerceptionConfig(**OPTIONS)
        except ValueError as exc:
            parser.error(str(exc))
    if args.conditions is not None or args.tracked is not None:
        if args.cases < 1:
            parser.error("--cases must be >= 1")
        print(f"NUMBA_NUM_THREADS={os.environ['NUMBA_NUM_THREADS']} "
              f"OMP_NUM_THREADS={os.environ['OMP_NUM_THREADS']} (one core)"
              + (f" {OPTIONS}" if OPTIONS else ""))
        for flag, value, known in (("--conditions", args.conditions, hs.CONDITIONS),
                                   ("--tracked", args.tracked, hs.TRACKED)):
            if value is None:
                continue
            names = list(known) if value == "all" else [v.strip() for v in value.split(",")]
            bad = [v for v in names if v not in known]
            if bad:
                parser.error(f"{flag}: unknown condition(s) {bad}; expected {list(known)}")
            print()
            if flag == "--conditions":
                run_conditions(args.cases, names)
            else:
                run_tracked(max(1, args.cases // 4), names)
        return 0
    seeds = args.seeds if args.seeds is not None else (2 if args.quick else 5)
    if seeds < 1:
        parser.error("--seeds must be >= 1")
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    for m in methods:
        if m not in METHODS:
            parser.error(f"unknown method {m!r}; expected one of {METHODS}")
    print(f"NUMBA_NUM_THREADS={os.environ['NUMBA_NUM_THREADS']} "
          f"OMP_NUM_THREADS={os.environ['OMP_NUM_THREADS']} (one core)")
    print(f"seeds={seeds} quick={args.quick} sigma={LidarConfig().noise_sigma} m "
          f"beams={LidarConfig().n_beams} yaws_deg={YAWS_DEG}")

    cases = make_cases(seeds, args.quick)
    scans, walls = [], []
    for i, case in enumerate(cases):
        world = World(dock=case.dock, obstacles=case.obstacles)
        lidar = Lidar(world)
        walls.append(walls_in_view(world, case.pose, lidar))
        rng = np.random.default_rng(np.random.SeedSequence([i, 7]))
        scans.append(lidar.scan(case.pose, 0.0, rng))
    c_scans, far = clutter_only(seeds, 40, LidarConfig())
    print(f"{len(cases)} dock scans, {len(c_scans)} clutter-only scans")

    results = {m: run_method(m, scans, cases, walls) for m in methods}
    print()
    print(HEADER)
    for m in methods:
        rows = results[m]
        print(fmt(m, "all", summarize(rows)))
        for fam in FAMILIES:
            print(fmt(m, fam, summarize([r for r in rows if r.family == fam])))
        for label, sel in (("walls>=2", lambda r: r.walls >= 2),
                           ("walls=1", lambda r: r.walls == 1),
                           ("walls=0", lambda r: r.walls == 0)):
            sub = [r for r in rows if sel(r)]
            if sub:
                print(fmt(m, label, summarize(sub)))
        print()
    print("walls>=2 by family:")
    print(HEADER)
    for m in methods:
        for fam in FAMILIES:
            sub = [r for r in results[m] if r.family == fam and r.walls >= 2]
            if sub:
                print(fmt(m, fam, summarize(sub)))
    print()
    for m in methods:
        cfg = PerceptionConfig(method=m, **OPTIONS)
        nominal = nominal_only(far)
        false = sum(detect_dock(s, nominal, cfg).status != "none" for s in c_scans)
        print(f"false detections {m:<7s}: {false}/{len(c_scans)} clutter-only scans "
              f"({100 * false / len(c_scans):.1f}%)")
    if "robust" in methods:
        s = summarize([r for r in results["robust"] if r.walls >= 2])
        print()
        print("targets (robust, walls>=2):")
        for key, target in TARGETS.items():
            ok = s[key] >= target if key == "detect" else s[key] <= target
            value = 100 * s[key] if key == "detect" else s[key]
            shown = 100 * target if key == "detect" else target
            print(f"  {key:<11s} {value:8.3f}  target {'>=' if key == 'detect' else '<='} "
                  f"{shown:g}  {'PASS' if ok else 'FAIL'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
