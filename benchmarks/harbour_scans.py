"""Scan generator for the harbour conditions of ``perception_accuracy.py --conditions``.

Independent of the detector under test: it needs only the ray caster
(``mppidock.sensors.lidar.cast_rays``) and ``DockConfig`` for the nominal dimensions, and it
applies its own sensor model (range noise ``sigma + per_m * r``, dropout to ``inf`` or NaN,
spray at a random range below 5 m), so the same seeds give the same scans whichever version
of the perception code is on the path (before / after tables).

Every case: dock center uniform in +-100 m, yaw uniform; the sensor 3-40 m from the dock
center, any bearing, any heading, >= 0.3 m clear of every wall, and (where there is a dock)
>= 2 of its walls in view: hit first by >= 20 noise-free beams.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from mppidock.config import DockConfig
from mppidock.sensors.lidar import cast_rays

N_BEAMS = 3600
MAX_RANGE = 50.0  # m
IN_VIEW_BEAMS = 20
SPRAY_RANGE = 5.0  # m, spray returns uniform in [0, this)
ANGLES = -math.pi + np.arange(N_BEAMS) * (2.0 * math.pi / N_BEAMS)


@dataclass(frozen=True)
class Sensor:
    sigma: float = 0.1  # m
    per_m: float = 0.0  # m/m
    dropout: float = 0.0  # fraction of beams lost
    spray: float = 0.0  # fraction of beams returning from spray
    lost_as_nan: bool = False  # lost beams read NaN instead of inf


@dataclass
class Case:
    condition: str
    dock: DockConfig | None  # the berth to find (None: no dock in range)
    pose: np.ndarray  # (3,) sensor pose, world
    segments: np.ndarray  # (S, 4) scene edges; the dock's 12 first when there is one
    circles: np.ndarray  # (C, 3)
    walls: int = 0  # dock walls in view
    inner: bool = False  # an inner face of the berth is in view
    others: list = field(default_factory=list)  # other berths (two_berths): (x, y, yaw)
    shape: str = ""  # no_dock: the dock-like shape shown


def box_edges(x: float, y: float, yaw: float, length: float, width: float) -> np.ndarray:
    """``(4, 4)`` edges of a rectangle (center, yaw, length along yaw, width across)."""
    hl, hw = length / 2, width / 2
    c, s = math.cos(yaw), math.sin(yaw)
    loc = np.array([[hl, hw], [-hl, hw], [-hl, -hw], [hl, -hw]])
    pts = loc @ np.array([[c, s], [-s, c]]) + (x, y)
    return np.hstack([pts, np.roll(pts, -1, axis=0)])


def to_world(pose, local) -> np.ndarray:
    x, y, yaw = pose
    lx, ly, lyaw = local
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([x + c * lx - s * ly, y + s * lx + c * ly,
                     (yaw + lyaw + math.pi) % (2 * math.pi) - math.pi])


def u_boxes(pose, width: float, depth: float, t: float = 0.1) -> np.ndarray:
    """Edges of a U (side walls ``depth`` long, back wall at +x), like the berth's."""
    hd, hw = depth / 2, width / 2
    out = []
    for lx, ly, lyaw, length in ((0.0, -hw, 0.0, depth), (0.0, hw, 0.0, depth),
                                 (hd, 0.0, math.pi / 2, width + t)):
        p = to_world(pose, (lx, ly, lyaw))
        out.append(box_edges(p[0], p[1], p[2], length, t))
    return np.vstack(out)


def inner_faces(dock: DockConfig) -> np.ndarray:
    """``(3, 4)`` the inner faces of the berth's walls (world)."""
    hd, hw, ht = dock.depth / 2, dock.width / 2, dock.wall_thickness / 2
    loc = np.array([[-hd, -hw + ht, hd, -hw + ht], [-hd, hw - ht, hd, hw - ht],
                    [hd - ht, -hw + ht, hd - ht, hw - ht]])
    p0 = np.array([to_world(dock.pose, (a, b, 0.0))[:2] for a, b in loc[:, :2]])
    p1 = np.array([to_world(dock.pose, (a, b, 0.0))[:2] for a, b in loc[:, 2:]])
    return np.hstack([p0, p1])


def cast(pose, segments, circles) -> np.ndarray:
    return cast_rays(float(pose[0]), float(pose[1]), float(pose[2]), ANGLES,
                     np.ascontiguousarray(segments, dtype=float),
                     np.ascontiguousarray(circles, dtype=float).reshape(-1, 3), MAX_RANGE)


def walls_in_view(case: Case, full: np.ndarray | None = None) -> int:
    """How many of the three walls whose edges come first in ``case.segments`` (the dock's,
    or a U shape's) are hit first by >= 20 noise-free beams (``full``: the noise-free scan
    of the whole scene, when already cast)."""
    if full is None:
        full = cast(case.pose, case.segments, case.circles)
    empty = np.zeros((0, 3))
    n = 0
    for w in range(3):
        alone = cast(case.pose, case.segments[4 * w:4 * w + 4], empty)
        with np.errstate(invalid="ignore"):
            hits = np.isfinite(full) & (np.abs(alone - full) < 1e-9)
        n += int(hits.sum() >= IN_VIEW_BEAMS)
    return n


def view_stats(case: Case) -> None:
    """Fill ``walls`` (dock walls hit first by >= 20 beams) and ``inner``."""
    full = cast(case.pose, case.segments, case.circles)
    empty = np.zeros((0, 3))
    case.walls = walls_in_view(case, full)
    faces = inner_faces(case.dock)
    alone = cast(case.pose, faces, empty)
    with np.errstate(invalid="ignore"):
        case.inner = bool((np.isfinite(full) & (np.abs(alone - full) < 1e-6)).sum()
                          >= IN_VIEW_BEAMS)


def noisy(true: np.ndarray, sensor: Sensor, rng: np.random.Generator) -> np.ndarray:
    """The benchmark's own sensor model applied to noise-free ranges."""
    n = true.shape[0]
    z = rng.normal(0.0, 1.0, n)
    lost = rng.random(n) < sensor.dropout
    spray_on = rng.random(n) < sensor.spray
    spray = rng.uniform(0.0, SPRAY_RANGE, n)
    fin = np.isfinite(true)
    r = np.where(fin, true, 0.0)
    out = np.maximum(r + z * (sensor.sigma + sensor.per_m * r), 0.0)
    out[~fin | (out > MAX_RANGE)] = np.inf
    out[lost] = np.nan if sensor.lost_as_nan else np.inf
    out[spray_on] = np.fmin(np.where(np.isnan(out[spray_on]), np.inf, out[spray_on]),
                            spray[spray_on])
    return out


def _seg_dist(p: np.ndarray, segs: np.ndarray) -> float:
    a, b = segs[:, :2], segs[:, 2:]
    ab = b - a
    t = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab),
                                                                1e-12), 0.0, 1.0)
    q = a + t[:, None] * ab
    return float(np.min(np.hypot(*(q - p).T))) if segs.shape[0] else math.inf


def _inside_box(p, segs4: np.ndarray) -> bool:
    """Whether ``p`` lies inside the rectangle whose 4 edges are ``segs4``."""
    c = segs4[:, :2]
    sgn = []
    for k in range(4):
        e = c[(k + 1) % 4] - c[k]
        sgn.append(e[0] * (p[1] - c[k][1]) - e[1] * (p[0] - c[k][0]))
    return all(s > 0 for s in sgn) or all(s < 0 for s in sgn)


def _clear(p, segs, circles, margin: float = 0.3) -> bool:
    if _seg_dist(np.asarray(p[:2]), segs) < margin:
        return False
    for k in range(0, segs.shape[0], 4):
        if _inside_box(p[:2], segs[k:k + 4]):
            return False
    for cx, cy, r in circles:
        if math.hypot(p[0] - cx, p[1] - cy) < r + margin:
            return False
    return True


def _random_dock(rng) -> DockConfig:
    c = rng.uniform(-100.0, 100.0, 2)
    return DockConfig(x=float(c[0]), y=float(c[1]), yaw=float(rng.uniform(-math.pi, math.pi)))


def _view(rng, dock_pose, lo=3.0, hi=40.0, bearing=None) -> np.ndarray:
    r = rng.uniform(lo, hi)
    b = rng.uniform(-math.pi, math.pi) if bearing is None else bearing
    return to_world(dock_pose, (r * math.cos(b), r * math.sin(b),
                                float(rng.uniform(-math.pi, math.pi))))


def _boxes_clutter(rng, around, n, spread, keep_out) -> tuple[list, list]:
    """Random boxes (0.3-3 m) and pilings around ``around``, clear of ``keep_out`` discs."""
    segs, circ = [], []
    while len(segs) + len(circ) < n:
        p = np.asarray(around) + rng.uniform(-spread, spread, 2)
        if rng.random() < 0.6:
            length, width = rng.uniform(0.3, 3.0, 2)
            size = 0.5 * math.hypot(length, width)
            item = box_edges(p[0], p[1], rng.uniform(-math.pi, math.pi), length, width)
        else:
            size = float(rng.uniform(0.1, 1.5))
            item = np.array([p[0], p[1], size])
        if all(math.hypot(p[0] - x, p[1] - y) > r + size for x, y, r in keep_out):
            (segs if item.ndim == 2 else circ).append(item)
    return segs, circ


def _moored(rng, dock: DockConfig) -> list:
    """2-4 moored boxes (1-3 m long, 0.5-1.2 m wide) along the side walls' outer faces and
    off the open face (dock frame), 0.2-2 m clear of the walls."""
    out = []
    hw, hd = dock.width / 2, dock.depth / 2
    for _ in range(int(rng.integers(2, 5))):
        length, width = rng.uniform(1.0, 3.0), rng.uniform(0.5, 1.2)
        gap = rng.uniform(0.2, 2.0)
        where = rng.random()
        if where < 0.8:  # beside a side wall, parallel to it
            side = 1.0 if rng.random() < 0.5 else -1.0
            loc = (rng.uniform(-hd - 1.0, hd), side * (hw + 0.05 + gap + width / 2), 0.0)
        else:  # off the open face, across the axis but clear of the entrance lane
            side = 1.0 if rng.random() < 0.5 else -1.0
            loc = (-hd - gap - width / 2, side * (hw + 0.5 + length / 2), math.pi / 2)
        p = to_world(dock.pose, loc)
        out.append(box_edges(p[0], p[1], p[2], length, width))
    return out


SHAPES = ("U_2.5x4", "U_7x4", "U_4x8", "U_2.5x8", "pair_4", "L_4", "box_4")


def _shape_edges(shape: str, pose) -> np.ndarray:
    if shape.startswith("U_"):
        w, d = (float(v) for v in shape[2:].split("x"))
        return u_boxes(pose, w, d)
    if shape == "pair_4":  # two parallel walls 4 m long, 4 m apart (no back wall)
        return np.vstack([box_edges(*to_world(pose, (0.0, s * 2.0, 0.0)), 4.0, 0.1)
                          for s in (-1.0, 1.0)])
    if shape == "L_4":  # a corner: two 4 m walls
        a = to_world(pose, (0.0, -2.0, 0.0))
        b = to_world(pose, (2.0, 0.0, math.pi / 2))
        return np.vstack([box_edges(*a, 4.0, 0.1), box_edges(*b, 4.1, 0.1)])
    if shape == "box_4":  # a solid box the size of the berth
        return box_edges(*pose, 4.1, 4.1)
    raise ValueError(shape)


def make_case(condition: str, rng: np.random.Generator, dock_nominal: DockConfig) -> Case:
    """One case of ``condition`` (see ``CONDITIONS``), drawn from ``rng``."""
    kind = CONDITIONS[condition]["kind"]
    for _ in range(500):
        if kind == "no_dock_clutter":
            pose = np.array([*rng.uniform(-100, 100, 2), rng.uniform(-math.pi, math.pi)])
            segs, circ = _boxes_clutter(rng, pose[:2], int(rng.integers(6, 13)), 25.0,
                                        [(pose[0], pose[1], 2.0)])
            segs = np.vstack(segs) if segs else np.zeros((0, 4))
            circ = np.array(circ).reshape(-1, 3)
            return Case(condition, None, pose, segs, circ)
        if kind == "no_dock_shape":
            shape = SHAPES[int(rng.integers(len(SHAPES)))]
            spose = np.array([*rng.uniform(-100, 100, 2), rng.uniform(-math.pi, math.pi)])
            segs = _shape_edges(shape, spose)
            pose = _view(rng, spose)
            if not _clear(pose, segs, np.zeros((0, 3))):
                continue
            full = cast(pose, segs, np.zeros((0, 3)))
            if np.isfinite(full).sum() < 2 * IN_VIEW_BEAMS:
                continue
            return Case(condition, None, pose, segs, np.zeros((0, 3)), shape=shape)
        dock = _random_dock(rng)
        dock = DockConfig(x=dock.x, y=dock.y, yaw=dock.yaw, width=dock_nominal.width,
                          depth=dock_nominal.depth, wall_thickness=dock_nominal.wall_thickness)
        segs = [u_boxes(dock.pose, dock.width, dock.depth, dock.wall_thickness)]
        circ = np.zeros((0, 3))
        others = []
        spec = CONDITIONS[condition]
        if kind == "quay":
            gap = spec["gap"]
            # a 30 m quay, 2 m thick, its face `gap` behind the back wall's outer face
            x = dock.depth / 2 + dock.wall_thickness / 2 + gap + 1.0
            p = to_world(dock.pose, (x, 0.0, math.pi / 2))
            segs.append(box_edges(*p, 30.0, 2.0))
        elif kind == "clutter":
            segs += _moored(rng, dock)
        elif kind == "two_berths":
            side = 1.0 if rng.random() < 0.5 else -1.0
            other = to_world(dock.pose, (0.0, side * 12.0, 0.0))
            segs.append(u_boxes(other, dock.width, dock.depth, dock.wall_thickness))
            others.append(other)
        segs = np.vstack(segs)
        if kind == "two_berths":  # in front of the pair, both in view
            # 6-25 m out from the pair's midpoint, within +-60 deg of the open faces' normal
            b = rng.uniform(math.radians(120), math.radians(240))
            mid = to_world(dock.pose, (0.0, 6.0 * (1.0 if _side(dock, others[0]) > 0 else -1.0),
                                       0.0))
            pose = _view(rng, mid, 6.0, 25.0, bearing=b)
        else:
            pose = _view(rng, dock.pose)
        if not _clear(pose, segs, circ):
            continue
        case = Case(condition, dock, pose, segs, circ, others=others)
        view_stats(case)
        if case.walls < 2:
            continue
        return case
    raise RuntimeError(f"no valid view for {condition} after 500 draws")


def _side(dock: DockConfig, other) -> float:
    """+1 when ``other`` lies at +y of the dock frame."""
    c, s = math.cos(dock.yaw), math.sin(dock.yaw)
    return -s * (other[0] - dock.x) + c * (other[1] - dock.y)


CONDITIONS: dict[str, dict] = {
    "clean": {"kind": "dock", "sensor": Sensor()},
    "noise_0.2": {"kind": "dock", "sensor": Sensor(sigma=0.2)},
    "noise_0.3": {"kind": "dock", "sensor": Sensor(sigma=0.3)},
    "noise_0.1+0.02/m": {"kind": "dock", "sensor": Sensor(sigma=0.1, per_m=0.02)},
    "dropout_30": {"kind": "dock", "sensor": Sensor(dropout=0.3)},
    "dropout_30_nan": {"kind": "dock", "sensor": Sensor(dropout=0.3, lost_as_nan=True)},
    "dropout_50": {"kind": "dock", "sensor": Sensor(dropout=0.5)},
    "spray_5": {"kind": "dock", "sensor": Sensor(spray=0.05)},
    "harsh": {"kind": "dock", "sensor": Sensor(sigma=0.3, dropout=0.3, spray=0.02)},
    "quay_0": {"kind": "quay", "gap": 0.0, "sensor": Sensor()},
    "quay_0.2": {"kind": "quay", "gap": 0.2, "sensor": Sensor()},
    "quay_0.5": {"kind": "quay", "gap": 0.5, "sensor": Sensor()},
    "quay_2": {"kind": "quay", "gap": 2.0, "sensor": Sensor()},
    "clutter": {"kind": "clutter", "sensor": Sensor()},
    "no_dock_clutter": {"kind": "no_dock_clutter", "sensor": Sensor()},
    "no_dock_shapes": {"kind": "no_dock_shape", "sensor": Sensor()},
    "two_berths": {"kind": "two_berths", "sensor": Sensor()},
}


def scan_of(case: Case, sensor: Sensor, rng: np.random.Generator) -> np.ndarray:
    return noisy(cast(case.pose, case.segments, case.circles), sensor, rng)


TRACKED = ("clean", "noise_0.3", "dropout_30", "dropout_50", "harsh", "quay_0.2", "clutter")


def make_drive(condition: str, rng: np.random.Generator, dock_nominal: DockConfig
               ) -> tuple[Case, list[np.ndarray]]:
    """A drive of 25-40 scans at 5 Hz: 1 m/s along an arc 5-20 m from the dock center,
    turning toward the open face, heading along the arc +- a 0.1 rad wobble; every pose
    clear of the scene, >= 2 dock walls in view at the last one. Returns the scene (its
    ``pose`` the last pose) and the poses."""
    for _ in range(500):
        case = make_case(condition, rng, dock_nominal)
        dock = case.dock
        n = int(rng.integers(25, 41))
        r0 = rng.uniform(5.0, 20.0)
        b0 = rng.uniform(-math.pi, math.pi)
        turn = -1.0 if b0 > 0 else 1.0  # toward bearing +-pi (the open face)
        w = turn * 1.0 / r0  # rad/s at 1 m/s
        poses = []
        for k in range(n):
            b = b0 + w * 0.2 * k
            head = b + turn * math.pi / 2 + rng.normal(0.0, 0.1)
            poses.append(to_world(dock.pose, (r0 * math.cos(b), r0 * math.sin(b), head)))
        if not all(_clear(p, case.segments, case.circles) for p in poses):
            continue
        case.pose = poses[-1]
        view_stats(case)
        if case.walls < 2:
            continue
        return case, poses
    raise RuntimeError(f"no valid drive for {condition} after 500 draws")
