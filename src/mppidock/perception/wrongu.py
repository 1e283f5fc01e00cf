"""A U of another width seen from inside (docs/perception.md, "Seventh round: a U of another
width seen from inside"): :func:`wrong_width_us` finds it among the scan's wall lines,
:func:`outside_along` tells the readings it rules out. Used by
:mod:`mppidock.perception.detector`.

A U 7 m wide seen from in front or from inside shows its back wall over 4-5 m (the rest
hidden behind a side wall) and its side walls 7 m apart. No reading of the nominal U takes
all three walls; but each wall alone is a wall of the berth seen from behind, with the
nominal U placed on its far side and every other model wall hidden behind it, and the
U's other two walls then stand outside the reading, where returns count for nothing (a
quay behind the back wall, a boat beside a side wall). Such a reading explains the wall
the sensor sees from the U's inside as the outer face of a berth beyond it; the scan shows
the three walls meeting as a U of another width, whose inside the sensor looks into. So a
reading is ruled out when one of its model walls lies along a wall of such a U and the
reading lies on that wall's outer side.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from mppidock.config import DockConfig
from mppidock.perception import npblas
from mppidock.perception.config import PerceptionConfig
from mppidock.perception.lines import Line
from mppidock.perception.runon import max_missing_run
from mppidock.perception.segmentation import ScanPoints
from mppidock.world.frames import transform_segments
from mppidock.world.geometry import dock_wall_segments_local

# m, a U whose side walls stand this much or more farther apart or nearer than the berth's
# width is another U: half the 1.5 m size difference, midway between the berth (0)
# and a U 1.5 m narrower or wider (chosen, as shape.END_SHORTFALL_M)
WIDTH_OFF_M = 0.75


def _axial(a: float) -> float:
    """An axial angle difference wrapped to ``[-pi/2, pi/2)``."""
    return (a + math.pi / 2) % math.pi - math.pi / 2


def _dist(ln: Line, p: np.ndarray) -> float:
    """Signed distance [m] of ``p`` from ``ln``'s infinite line (+ toward the sensor)."""
    return float(p @ ln.normal - ln.offset)


# Two signed distances (a line's two ends from another's line) as numpy's min / argmax /
# argmin of their absolute values would read them (NaN: numpy's min is NaN, its arg* the
# first NaN; ties: the first), on Python floats
def _min_abs(d: tuple[float, float]) -> float:
    a, b = abs(d[0]), abs(d[1])
    if a != a or b != b:
        return math.nan
    return a if a <= b else b


def _arg_abs(d: tuple[float, float], largest: bool) -> int:
    a, b = abs(d[0]), abs(d[1])
    if a != a:
        return 0
    if b != b:
        return 1
    return 0 if (a >= b if largest else a <= b) else 1


def _argmax_abs(d: tuple[float, float]) -> int:
    return _arg_abs(d, True)


def _argmin_abs(d: tuple[float, float]) -> int:
    return _arg_abs(d, False)


def _other_width(s: float, dock: DockConfig) -> bool:
    """Whether walls ``s`` [m] apart (signed: toward the side looked at) can be a U of
    another width than the berth's (:func:`wrong_width_us`)."""
    return not (s < 0.5 * dock.width or abs(s - dock.width) < WIDTH_OFF_M)


@numba.njit(cache=True)
def _dist_table(fns, normals, offsets, points):  # pragma: no cover - compiled
    """``out[a, b]``: :func:`_dist` of line ``a`` (``normals (L, 2)``, ``offsets (L,)``) and
    point ``b`` of ``points (P, 2)`` (all C-contiguous), each ``p @ normal`` numpy's own
    product (npblas)."""
    out = np.empty((normals.shape[0], points.shape[0]))
    for a in range(normals.shape[0]):
        for b in range(points.shape[0]):
            out[a, b] = npblas.dot(fns, 2, points, 2 * b, 1, normals, 2 * a, 1) - offsets[a]
    return out


def _dists(lines: list[Line]) -> list[list[float]]:
    """``rows[a][2 b + e]``: :func:`_dist` of ``lines[a]`` and end ``e`` of ``lines[b]``;
    ``rows[a][2 L + b]``: of ``lines[a]`` and the midpoint ``0.5 (ends[0] + ends[1])`` of
    ``lines[b]`` (``L`` lines; the same numbers, compiled where npblas gives numpy's)."""
    if not lines:
        return []
    ends = np.array([ln.ends for ln in lines], dtype=np.float64)  # (L, 2, 2)
    points = np.concatenate([ends.reshape(-1, 2), 0.5 * (ends[:, 0] + ends[:, 1])])
    if npblas.AVAILABLE:
        normals = np.array([ln.normal for ln in lines], dtype=np.float64)
        offsets = np.array([ln.offset for ln in lines], dtype=np.float64)
        return _dist_table(npblas.FNS, normals, offsets, points).tolist()
    return [[_dist(ln, p) for p in points] for ln in lines]


def wrong_width_us(lines: list[Line], dock: DockConfig, config: PerceptionConfig,
                   pts: ScanPoints, dropout: float = 0.0
                   ) -> list[tuple[tuple[Line, float], ...]]:
    """The U shapes of another width among ``lines`` (wall center lines, world frame,
    normals toward the sensor), each as its three walls ``(line, side)``: the wall's
    inside is where ``side * (normal . p - offset) > 0``.

    A U here: two parallel walls ``i`` and ``j`` (within ``parallel_tol``), each at least
    ``single_wall_min_length`` long (as long as a wall seen alone must be: boats and boxes
    are shorter) and at least half the berth's width apart (narrower, two lines of one
    wall, or a wall and a boat beside it, are no U), and a wall ``k`` perpendicular to them
    that meets ``i`` at a corner (an end of each within ``corner_tol`` of the other's line)
    and runs from it toward ``j``
    for half their separation ``s`` or ``single_wall_min_length``, whichever is less, and
    either on to ``j``'s line (within ``corner_tol``) or to where ``j``, standing in front
    of it, hides the rest (:func:`_hidden_past`); ``j``
    ends within ``corner_tol`` of ``k``'s line, on the same side of it as ``i``, and that
    side is the one the sensor sees ``k`` from (the sensor looks into the U). No line
    along ``k``'s line (``k`` itself included) reaches more than ``corner_tol`` past ``i``
    or ``j``: ``k`` ends at the U's corners (a quay face between two berths goes on behind
    them), and no wall parallel to ``i`` stands between ``i`` and ``j`` with an end at
    ``k``'s line (two berths side by side are not one wide U). It is of another width when
    ``|s - width| >= WIDTH_OFF_M``.
    """
    least = config.single_wall_min_length
    tol, ctol = config.parallel_tol, config.corner_tol
    band = dock.wall_thickness / 2 + config.ransac_threshold
    steps = max_missing_run(dropout) + 1
    longs = [(a, ln) for a, ln in enumerate(lines) if ln.length >= least]
    out = []
    if len(longs) < 2:
        return out
    mid = 2 * len(lines)  # rows[a][mid + b]: line a's distance of line b's midpoint
    rows = _dists(lines)
    for ia, i in longs:
        # the walls parallel to i with their midpoints' distances from i's line: the tests on
        # j that do not depend on k, made once (i without such a wall at another width on
        # either side makes no U)
        par = [(ja, j, rows[ia][mid + ja]) for ja, j in longs
               if j is not i and not abs(_axial(j.angle - i.angle)) > tol]
        if not any(_other_width(d, dock) or _other_width(-d, dock) for _, _, d in par):
            continue
        for ka, k in enumerate(lines):
            if k is i or abs(_axial(i.angle - k.angle - math.pi / 2)) > tol:
                continue
            di = (rows[ka][2 * ia], rows[ka][2 * ia + 1])  # i's ends from k's line
            dk = (rows[ia][2 * ka], rows[ia][2 * ka + 1])  # k's ends from i's line
            if _min_abs(di) > ctol or _min_abs(dk) > ctol:
                continue
            far_i = di[_argmax_abs(di)]
            if far_i <= 0.0:
                continue  # i runs from k's line away from the side the sensor sees k from
            k_far = _argmax_abs(dk)
            far_k = dk[k_far]
            sgn = 1.0 if far_k >= 0.0 else -1.0  # k runs from i toward this side of i
            for ja, j, d_ij in par:
                if j is k:
                    continue
                s = sgn * d_ij
                if not _other_width(s, dock):
                    continue
                if abs(far_k) < min(0.5 * s, least) or abs(far_k) > s + ctol:
                    continue
                if abs(s - abs(far_k)) > ctol and not _hidden_past(
                        k, k.ends[k_far], k.ends[_argmin_abs(dk)], j, pts, band, steps):
                    continue  # k ends short of j in view: no U's back wall between them
                dj = (rows[ka][2 * ja], rows[ka][2 * ja + 1])
                if _min_abs(dj) > ctol or dj[_argmax_abs(dj)] <= 0.0:
                    continue
                if _runs_past_corners(k, i, j, lines, band, tol, ctol) or \
                        _divided(k, i, j, sgn, s, lines, band, tol, ctol):
                    continue
                side_j = 1.0 if rows[ja][mid + ia] > 0.0 else -1.0
                out.append(((i, sgn), (k, 1.0), (j, side_j)))
    return out


def _runs_past_corners(k: Line, i: Line, j: Line, lines: list[Line], band: float,
                       tol: float, ctol: float) -> bool:
    """Whether a line along ``k``'s line (parallel, its ends within ``band`` of it) reaches
    more than ``ctol`` past the line of ``i`` or of ``j`` (positions along ``k``)."""
    d = k.direction
    pi = float(0.5 * (i.ends[0] + i.ends[1]) @ d)
    pj = float(0.5 * (j.ends[0] + j.ends[1]) @ d)
    lo, hi = min(pi, pj) - ctol, max(pi, pj) + ctol
    for m in lines:
        if abs(_axial(m.angle - k.angle)) > tol:
            continue
        if max(abs(_dist(k, e)) for e in m.ends) > band:
            continue
        t = m.ends @ d
        if float(t.min()) < lo or float(t.max()) > hi:
            return True
    return False


def _hidden_past(k: Line, end: np.ndarray, other: np.ndarray, j: Line, pts: ScanPoints,
                 band: float, steps: int) -> bool:
    """Whether ``k``'s end ``end`` is where the wall ``j`` hides its continuation: a
    return on one of the ``steps`` beams' worth of bearing just past ``end`` (away from
    ``k``'s other end ``other``) lies nearer the sensor than ``k``'s line by more than
    ``band`` and within ``band`` of ``j``'s line."""
    o = pts.origin
    n = pts.ranges.shape[0]
    if n == 0 or pts.world.shape[0] == 0:
        return False
    a_end = math.atan2(end[1] - o[1], end[0] - o[0])
    a_oth = math.atan2(other[1] - o[1], other[0] - o[0])
    out = 1.0 if (a_end - a_oth + math.pi) % (2.0 * math.pi) - math.pi >= 0.0 else -1.0
    rel = out * ((np.arctan2(pts.world[:, 1] - o[1], pts.world[:, 0] - o[0]) - a_end
                  + math.pi) % (2.0 * math.pi) - math.pi)
    win = (rel > 0.0) & (rel <= steps * 2.0 * math.pi / n)
    if not win.any():
        return False
    p = pts.world[win]
    return bool(np.any((p @ k.normal - k.offset > band)
                       & (np.abs(p @ j.normal - j.offset) <= band)))


def _divided(k: Line, i: Line, j: Line, sgn: float, s: float, lines: list[Line],
             band: float, tol: float, ctol: float) -> bool:
    """Whether a line parallel to ``i`` stands between ``i`` and ``j`` (more than ``band``
    from either, ``s`` apart on ``i``'s side ``sgn``) with an end within ``ctol`` of ``k``'s
    line: a wall across the U (two berths side by side, the walls between them), not one
    U."""
    for m in lines:
        if m is i or m is j or abs(_axial(m.angle - i.angle)) > tol:
            continue
        p = sgn * _dist(i, 0.5 * (m.ends[0] + m.ends[1]))
        if band < p < s - band and min(abs(_dist(k, e)) for e in m.ends) <= ctol:
            return True
    return False


def outside_along(center, theta: float, dock: DockConfig,
                  us: list[tuple[tuple[Line, float], ...]], config: PerceptionConfig) -> bool:
    """Whether the nominal U at ``(center, theta)`` (world) has a model wall along a wall of
    one of ``us`` (:func:`wrong_width_us`) and lies on that wall's outer side.

    Along: parallel within ``parallel_tol``, both ends of the model wall's center line
    within half a wall thickness plus ``ransac_threshold`` of the wall's line, and half the
    model wall's length or more within the wall's seen extent."""
    if not us:
        return False
    segs = transform_segments(dock_wall_segments_local(dock), center, theta)
    c = np.asarray(center, dtype=float)
    band = dock.wall_thickness / 2 + config.ransac_threshold
    tol = config.parallel_tol
    for walls in us:
        for ln, side in walls:
            if side * _dist(ln, c) >= 0.0:
                continue  # the reading lies on this wall's inside
            d = ln.direction
            t_ln = ln.ends @ d
            lo, hi = float(t_ln.min()), float(t_ln.max())
            for x0, y0, x1, y1 in segs:
                a, b = np.array([x0, y0]), np.array([x1, y1])
                if abs(_axial(math.atan2(y1 - y0, x1 - x0) - ln.angle)) > tol:
                    continue
                if abs(_dist(ln, a)) > band or abs(_dist(ln, b)) > band:
                    continue
                ta, tb = float(a @ d), float(b @ d)
                inside = min(max(ta, tb), hi) - max(min(ta, tb), lo)
                if inside >= 0.5 * abs(tb - ta):
                    return True
    return False


def inside_wrong_us(scored: list, examined: list, structures: list, pts: ScanPoints,
                    dropout: float, dock: DockConfig, config: PerceptionConfig) -> list:
    """The detector's ``scored`` readings ``(h, lines, thin)`` less those
    :func:`outside_along` rules out, the U shapes found (:func:`wrong_width_us`) among the
    wall lines of the ``examined`` groups ``(lines, points, thin)`` and the scan's long
    ``structures`` ``(line, points)``, all taken as center lines (half a wall thickness
    away from the sensor)."""
    half_t = dock.wall_thickness / 2
    us = wrong_width_us([ln.shifted(half_t) for lines, _, _ in examined for ln in lines]
                        + [ln.shifted(half_t) for ln, _ in structures], dock, config, pts,
                        dropout)
    if not us:
        return scored
    return [hl for hl in scored
            if not outside_along(hl[0].center, hl[0].theta, dock, us, config)]


__all__ = ["wrong_width_us", "outside_along", "inside_wrong_us", "WIDTH_OFF_M"]
