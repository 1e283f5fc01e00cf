"""Ray-consistency scoring of the U hypotheses that :mod:`mppidock.perception.ufit` fits, and
the rules that rule a reading out (docs/perception.md).

Score: the model U is cast along the scan's own beams. A beam whose return agrees with the
model's range supports it; a beam that goes *through* a model wall (its return is farther
or absent) contradicts it, and so does a return inside the berth's open water (clear of
every wall); a shorter return is occlusion and neutral. This tells the open face from the
back wall, rejects clutter that is not dock-sized, and ranks ambiguous readings (a wall
seen alone). Returns across the open face (between the side walls' ends) are the
strongest contradiction: they count ``score_block_weight`` times, and ``max_blocked`` of
them rule a reading out.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from mppidock.config import DockConfig
from mppidock.control.field import wall_boxes
from mppidock.perception import npblas
from mppidock.perception import uscore_kernels as _k
from mppidock.perception.config import PerceptionConfig
from mppidock.perception.uscore_kernels import (
    _chord_returns,
    _intruders,
    _score_counts,
    _score_kernel,
)
from mppidock.world.frames import transform_segments
from mppidock.world.geometry import dock_walls

# ----------------------------------------------------------------------------- model U
_MODEL_CACHE: dict[tuple[float, float, float], tuple[np.ndarray, np.ndarray]] = {}


def model_segments_local(dock: DockConfig) -> tuple[np.ndarray, np.ndarray]:
    """The nominal U's wall-box edges in the dock frame.

    Returns
    -------
    segments : ndarray, shape (12, 4)
        ``[x0, y0, x1, y1]``, 4 edges per wall box (starboard, port, back).
    wall : ndarray, shape (12,)
        Wall index of each edge (0 starboard, 1 port, 2 back).
    """
    key = (dock.width, dock.depth, dock.wall_thickness)
    if key not in _MODEL_CACHE:
        local = dataclasses.replace(dock, x=0.0, y=0.0, yaw=0.0)  # dimensions only
        segs = np.vstack([b.edges() for b in dock_walls(local)])
        _MODEL_CACHE[key] = (np.ascontiguousarray(segs), np.repeat(np.arange(3), 4))
    return _MODEL_CACHE[key]


def place_segments(segs: np.ndarray, center: np.ndarray, theta: float) -> np.ndarray:
    """``(S, 4)`` segments from the dock frame at ``(center, theta)`` into the world."""
    return transform_segments(segs, center, theta)


_NO_TRIG = np.zeros((2, 0))


def _trig(trig, angles) -> tuple[np.ndarray, int]:
    """The kernel's ``(trig, ordered)`` for :func:`score_hypothesis`' ``trig``: the
    caller's array and its ascending-angles flag (row 2's first entry: 1 / 0, NaN not yet
    known), or none kept and "check"."""
    if trig is None:
        return _NO_TRIG, -1
    flag = trig[2, 0] if trig.shape[0] > 2 and trig.shape[1] else 0.0
    if flag != flag:  # NaN: first use on this scan
        a = np.asarray(angles)
        flag = trig[2, 0] = float(a.shape[0] > 0 and bool(np.all(a[1:] > a[:-1])))
    return trig, int(flag)

_BOX_CACHE: dict[tuple[float, float, float], tuple] = {}
# m, the radius of the disc around the U's center its walls lie in, per berth size (the
# beams outside its bearing sector are not cast)
_RADIUS: dict[tuple[float, float, float], float] = {}


def _wall_box_tuple(dock: DockConfig) -> tuple:
    """The berth's wall boxes as the 12 numbers the compiled clearance takes (cached per
    berth size)."""
    key = (dock.width, dock.depth, dock.wall_thickness)
    boxes = _BOX_CACHE.get(key)
    if boxes is None:
        boxes = _BOX_CACHE[key] = tuple(float(v) for v in wall_boxes(dock).ravel())
    return boxes


_PARAMS: dict[tuple[int, int], tuple] = {}


def _score_params(dock: DockConfig, config: PerceptionConfig) -> np.ndarray:
    """``_score_counts``' parameter array of ``dock`` and ``config`` (kept for the pair of
    objects: both are frozen, and a scan's readings are scored with the same two)."""
    got = _PARAMS.get((id(dock), id(config)))
    if got is not None and got[0] is dock and got[1] is config:
        return got[2]
    prm = np.empty(_k.N_PARAMS)
    t = dock.wall_thickness
    prm[_k.P_RADIUS] = 0.5 * math.hypot(dock.depth + t, dock.width + t) + 0.05
    prm[_k.P_RANGE_TOL], prm[_k.P_POSE_TOL] = config.score_range_tol, config.score_pose_tol
    prm[_k.P_COS_FLOOR], prm[_k.P_END_MARGIN] = config.score_cos_floor, config.score_end_margin
    prm[_k.P_HD], prm[_k.P_HW], prm[_k.P_HT] = dock.depth / 2, dock.width / 2, t / 2
    prm[_k.P_BOXES:_k.P_BOXES + 12] = _wall_box_tuple(dock)
    prm[_k.P_MARGIN], prm[_k.P_TOL] = config.intrude_margin, config.intrude_tol
    prm[_k.P_FACE_BAND], prm[_k.P_BLOCK_W] = config.open_face_band, config.score_block_weight
    prm[_k.P_EXCUSE], prm[_k.P_RATIO] = config.dropout_excuse, config.wall_through_ratio
    prm[_k.P_LEAST], prm[_k.P_CONTRA_W] = config.wall_through_min, config.score_contra_weight
    if len(_PARAMS) >= 16:  # a noisy scan's scaled configuration is new on every scan
        _PARAMS.clear()
    _PARAMS[(id(dock), id(config))] = (dock, config, prm)
    return prm


@dataclass
class Hypothesis:
    """One reading of the lines as a U (internal)."""

    center: np.ndarray  # (2,)
    theta: float
    roles: tuple[tuple[int, str], ...]  # (line index, label)
    kind: str  # "full", "pair", "L", "back", "side"
    covariance: np.ndarray  # (3, 3)
    n_pred: int = 0
    support: int = 0
    # beams through a model wall + returns inside the open water (+ the open-face returns
    # again, weighted: score_block_weight in all)
    contra: int = 0
    intruders: int = 0  # returns inside the footprint, clear of the walls
    blocked: int = 0  # of which: returns across the open face (between the side walls' ends)
    wall_support: np.ndarray = field(default_factory=lambda: np.zeros(3, dtype=np.int64))
    score: float = -math.inf  # support - score_contra_weight * contra
    # a straight structure longer than any wall of the U runs through its open water
    # (crosses_structure): the berth cannot be there
    crossed: bool = False
    # one of its model walls lies along an unbroken straight surface that runs on past the
    # wall's end (runs_on): a U of another size, not the berth
    runs_on: bool = False
    # one of its walls is seen through on wall_through_min beams or more, more than
    # wall_through_ratio of that wall's evidence
    seen_through: bool = False
    # the scan shows the nominal U the wrong size there: a wall's free end short of the
    # model's, or a wall running on past its end (shape.misfit)
    misfit: bool = False
    wall_through: np.ndarray = field(default_factory=lambda: np.zeros(3, dtype=np.int64))

    @property
    def contra_ratio(self) -> float:
        return self.contra / max(self.support + self.contra, 1)

    @property
    def n_walls(self) -> int:
        return len(self.roles)


def score_hypothesis(h: Hypothesis, origin: np.ndarray, psi: float, angles: np.ndarray,
                     ranges: np.ndarray, points: np.ndarray, dock: DockConfig,
                     config: PerceptionConfig, max_range: float, stride: int = 1,
                     dropout: float = 0.0, trig: np.ndarray | None = None) -> None:
    """Fill ``h``'s support / contradiction counts from the scan (in place).

    ``angles`` / ``ranges`` ``(N,)`` are the beams, ``points`` ``(M, 2)`` the returns (world),
    each possibly every ``stride``-th one; counts are scaled by ``stride``. Contradictions are
    returns beyond a model wall (the beam went through it) and returns inside the berth's
    open water. A beam with no return (``inf``) through a model wall is a contradiction only
    in excess of what the scan's measured ``dropout`` rate explains: ``p / (1 - p)`` missing
    beams per supporting one are expected of a real wall, ``dropout_excuse`` times that are
    excused (with no dropout measured, every such beam counts, as open water behind a
    hypothesised wall should). NaN (unknown) is never evidence.

    ``trig``: optional ``(3, N)`` float array, NaN at first, that keeps the beams' ``cos`` /
    ``sin`` of ``psi + angle`` (rows 0, 1) and whether the angles ascend (row 2's first
    entry) across the readings of one scan (same ``psi`` and ``angles``;
    :class:`~mppidock.perception.detector.ScanContext` holds one).
    """
    segs_local, wall = model_segments_local(dock)
    ws = np.zeros(3, dtype=np.int64)
    if npblas.AVAILABLE:  # the whole of it in one compiled call (the same numbers)
        wth = np.zeros(3, dtype=np.int64)
        (h.n_pred, h.support, h.contra, h.intruders, h.blocked, h.seen_through,
         h.score) = _score_counts(npblas.FNS, segs_local, wall, _score_params(dock, config),
                                  float(origin[0]), float(origin[1]), float(psi), angles,
                                  ranges, points, float(h.center[0]), float(h.center[1]),
                                  float(h.theta), float(max_range), int(stride),
                                  float(dropout), ws, wth, *_trig(trig, angles))
        h.wall_support, h.wall_through = ws, wth
        return
    # numpy's products (the reference of the compiled call above)
    radius = _RADIUS.get((dock.depth, dock.width, dock.wall_thickness))
    if radius is None:
        radius = _RADIUS[(dock.depth, dock.width, dock.wall_thickness)] = 0.5 * math.hypot(
            dock.depth + dock.wall_thickness, dock.width + dock.wall_thickness) + 0.05
    wt = np.zeros((2, 3), dtype=np.int64)
    t = dock.wall_thickness
    segs = np.ascontiguousarray(place_segments(segs_local, h.center, h.theta))
    n_pred, sup, con, miss = _score_kernel(
        float(origin[0]), float(origin[1]), float(psi), angles, ranges, segs, wall,
        float(h.center[0]), float(h.center[1]), radius, float(max_range),
        config.score_range_tol, config.score_pose_tol, config.score_cos_floor,
        config.score_end_margin, ws, wt, *_trig(trig, angles))
    intr, blk = _intruders(points, float(h.center[0]), float(h.center[1]), float(h.theta),
                           dock.depth / 2, dock.width / 2, t / 2, _wall_box_tuple(dock),
                           config.intrude_margin, config.intrude_tol, config.open_face_band)
    h.n_pred, h.support = int(n_pred) * stride, int(sup) * stride
    h.intruders = int(intr) * stride
    h.blocked = int(blk) * stride
    # a return across the open face is the strongest evidence against a reading (the berth
    # cannot open through a wall): it counts score_block_weight contradictions in all
    extra = int(round((config.score_block_weight - 1.0) * h.blocked))
    if dropout > 0.0:
        p = min(dropout, 0.95)
        miss = max(0, int(miss - math.floor(config.dropout_excuse * p / (1.0 - p) * sup)))
    h.contra = (int(con) + int(miss)) * stride + h.intruders + extra
    h.wall_support = ws * stride if stride != 1 else ws  # (ws is this call's own array)
    # each wall on its own: seen through over a stretch (a U of another size read on its
    # walls: the nominal wall reaches past the real one's end into open water). Only where
    # the scan shows no dropout: a wall's few dozen beams are too few to tell a real wall's
    # dropout from open water (docs/perception.md, "A wall of the U ends at its corners")
    h.seen_through = False
    if dropout > 0.0:
        h.wall_through = np.zeros(3, dtype=np.int64)
    else:
        through = wt[0] + wt[1]
        h.wall_through = through * stride if stride != 1 else through
        # per wall, on Python numbers (the same comparisons: the counts are small integers,
        # exact as floats): wall_through >= wall_through_min and through > ratio (ws + through)
        ratio, least = config.wall_through_ratio, config.wall_through_min
        h.seen_through = any(t * stride >= least and t > ratio * float(w + t)
                             for t, w in zip(through.tolist(), ws.tolist(), strict=True))
    h.score = float(h.support) - config.score_contra_weight * float(h.contra)


def accepted(h: Hypothesis, config: PerceptionConfig) -> bool:
    """A scored reading the detector may report: enough support, few enough
    contradictions, not blocked across its open face, not crossed by a quay, not the wrong
    size by its walls' ends (``h.misfit``)."""
    return (h.support >= config.min_support and h.contra_ratio <= config.max_contra_ratio
            and h.blocked < config.max_blocked and not h.crossed and not h.runs_on
            and not h.seen_through and not h.misfit)


def contradicted(h: Hypothesis, config: PerceptionConfig) -> bool:
    """The scan rules ``h`` out: its open face is blocked (``max_blocked`` returns or more
    across it), a long straight structure runs through its open water (``h.crossed``), one
    of its walls runs on past its end (``h.runs_on``), or ``min_support`` or more
    contradictions make up more than ``max_contra_ratio`` of its evidence."""
    if h.blocked >= config.max_blocked or h.crossed or h.runs_on or h.misfit:
        return True
    return h.contra >= config.min_support and h.contra_ratio > config.max_contra_ratio


def crosses_structure(center, theta: float, dock: DockConfig, structures,
                      config: PerceptionConfig) -> bool:
    """Whether a long straight structure runs through the open water of the U at
    ``(center, theta)`` (docs/perception.md, "Quays, moored boats and several berths").

    ``structures`` are ``(line, points)`` pairs: a line (:class:`~mppidock.perception.lines.Line`,
    world frame) longer than any wall of the U (a quay, a pier) and the scan's returns
    ``(K, 2)`` within ``ransac_threshold`` of its infinite line. A reading is crossed when a
    structure's line passes through the berth's open water (the rectangle between the side
    walls' and before the back wall's inner faces, each ``structure_margin`` further in, from
    the open face on; a chord at least half the water's width or depth, not a corner) and
    ``structure_min_returns`` of those returns lie along that chord or within
    ``structure_extend`` beyond the walls' outer faces where it leaves the water, clear of
    the walls by ``intrude_tol``: the structure is seen going on right where the berth's
    water would be. A berth built against a quay has the quay behind its back wall (its line
    never enters the water); a boat moored against the quay and read as a U has the quay
    through its "water", seen beside the boat where it is not hidden behind it.
    """
    if not structures:
        return False
    hd, hw, ht = dock.depth / 2, dock.width / 2, dock.wall_thickness / 2
    m = config.structure_margin
    x0, x1 = -hd, hd - ht - m
    y1 = hw - ht - m
    if x1 <= x0 or y1 <= 0.0:
        return False
    c, s = math.cos(theta), math.sin(theta)
    cx, cy = float(center[0]), float(center[1])
    # along the line, returns this far beyond where it leaves the water count: the wall
    # between (2 ht), the margin, and structure_extend beyond the walls' outer faces
    reach_out = config.structure_extend + 2.0 * ht + m
    min_chord = 0.5 * min(x1 - x0, 2.0 * y1)
    reach = 1.0e4  # m, the infinite line as a long segment
    for ln, pts in structures:
        if pts.shape[0] < config.structure_min_returns:
            continue
        d = ln.direction
        mid = ln.midpoint  # 0.5 (ends[0] + ends[1])
        # the line's far points on Python floats (numpy's element-wise numbers)
        (m0, m1), (d0, d1) = mid.tolist(), d.tolist()
        a0, a1, b0, b1 = m0 - reach * d0, m1 - reach * d1, m0 + reach * d0, m1 + reach * d1
        ax, ay = c * (a0 - cx) + s * (a1 - cy), -s * (a0 - cx) + c * (a1 - cy)
        bx, by = c * (b0 - cx) + s * (b1 - cy), -s * (b0 - cx) + c * (b1 - cy)
        span = _clip(ax, ay, bx, by, x0, x1, -y1, y1)
        if span is None:
            continue
        # the chord through the water, in along-line coordinates from mid
        s0, s1 = -reach + 2.0 * reach * span[0], -reach + 2.0 * reach * span[1]
        if s1 - s0 < min_chord:
            continue  # the line only clips a corner of the water: not through the berth
        if npblas.AVAILABLE:
            if _chord_returns(npblas.FNS, np.ascontiguousarray(pts, dtype=np.float64),
                              np.ascontiguousarray(mid, dtype=np.float64),
                              np.ascontiguousarray(d, dtype=np.float64), s0 - reach_out,
                              s1 + reach_out, cx, cy, c, s, hd, hw, ht, config.intrude_tol,
                              config.structure_min_returns):
                return True
            continue
        t = (pts - mid) @ d
        near = (t >= s0 - reach_out) & (t <= s1 + reach_out)
        if int(near.sum()) < config.structure_min_returns:
            continue
        dx, dy = pts[near, 0] - cx, pts[near, 1] - cy
        x = c * dx + s * dy
        y = -s * dx + c * dy
        # clear of the three wall boxes (dock frame, axis-aligned) by intrude_tol
        ex = np.maximum(np.abs(x) - hd, 0.0)
        dw = np.minimum(np.hypot(ex, np.maximum(np.abs(y + hw) - ht, 0.0)),
                        np.hypot(ex, np.maximum(np.abs(y - hw) - ht, 0.0)))
        bx_ = np.maximum(np.abs(x - hd) - ht, 0.0)
        dw = np.minimum(dw, np.hypot(bx_, np.maximum(np.abs(y) - hw - ht, 0.0)))
        if int(np.sum(dw > config.intrude_tol)) >= config.structure_min_returns:
            return True
    return False


def _clip(ax: float, ay: float, bx: float, by: float, x0: float, x1: float, y0: float,
          y1: float) -> tuple[float, float] | None:
    """The part ``(t0, t1)`` (fractions of ``a -> b``) of the segment inside the box
    ``[x0, x1] x [y0, y1]``, or ``None`` when it misses it (Liang-Barsky)."""
    t0, t1 = 0.0, 1.0
    dx, dy = bx - ax, by - ay
    for p, q in ((-dx, ax - x0), (dx, x1 - ax), (-dy, ay - y0), (dy, y1 - ay)):
        if p == 0.0:
            if q < 0.0:
                return None
            continue
        r = q / p
        if p < 0.0:
            t0 = max(t0, r)
        else:
            t1 = min(t1, r)
        if t0 > t1:
            return None
    return t0, t1
