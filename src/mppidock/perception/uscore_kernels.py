"""The compiled parts of the U hypotheses' scoring (:mod:`mppidock.perception.uscore`):
the beams of a bearing sector, the ray-consistency counts of a placed model U, the
intruders in the berth's open water and the returns along a chord (docs/perception.md)."""

from __future__ import annotations

import math

import numba
import numpy as np

from mppidock.control.kernel import walls_clearance
from mppidock.perception import npblas
from mppidock.world.rays import nearest_segment_from, segment_terms

_TWO_PI = 2.0 * math.pi


@numba.njit(cache=True, inline="always")
def _mod_two_pi(x):  # pragma: no cover - compiled
    """``x % (2.0 * math.pi)`` as Python and numba make it (``fmod``, the divisor added where
    the signs differ, ``+0.0`` for a zero), without the slow ``fmod`` for ``x`` in
    ``[-2 pi, 4 pi)``: there ``fmod(x, 2 pi)`` is ``x`` itself or ``x - 2 pi`` (exact, ``x``
    within a factor two of ``2 pi``), and the rest is the same addition."""
    y = _TWO_PI
    if 0.0 < x < y:
        return x
    if x == 0.0:
        return 0.0
    if y <= x < 2.0 * y:
        return x - y
    if -y <= x < 0.0:
        return x + y
    return x % y


@numba.njit(cache=True)
def _sector(angles, psi, bearing, half, windows, ordered):  # pragma: no cover - compiled
    """The beams the bearing sector can hold, as index ranges ``windows[w] = (lo, hi)``
    (their number returned): beam ``i`` lies in the sector where
    ``|wrap(psi + angles[i] - bearing)| <= half``. With the angles ascending in
    ``[-2 pi, 2 pi]`` and ``half < pi / 2 + 0.02``, a beam in the sector lies within
    ``half`` (plus 1e-6 rad for the rounding of that test) of ``bearing - psi`` or that
    plus or minus ``2 pi``: three disjoint angle intervals found by bisection, every beam
    outside them out of the sector. Otherwise one range, all beams (each beam is still
    tested as before: the ranges only leave out beams the test refuses). ``ordered``:
    1 when the caller knows the angles ascend, 0 when not, -1 to check here."""
    n = angles.shape[0]
    windows[0, 0], windows[0, 1] = 0, n
    if n == 0 or half >= math.pi / 2 + 0.02 or not (angles[0] >= -2.0 * math.pi) or \
            not (angles[n - 1] <= 2.0 * math.pi):
        return 1
    if ordered == 0:
        return 1
    if ordered < 0:
        for i in range(1, n):
            if not angles[i] > angles[i - 1]:
                return 1
    two_pi = 2.0 * math.pi
    b = bearing - psi
    b -= two_pi * math.floor((b + math.pi) / two_pi)
    reach = half + 1e-6
    nw = 0
    for k in range(-1, 2):
        i0 = np.searchsorted(angles, b - reach + two_pi * k, side="left")
        i1 = np.searchsorted(angles, b + reach + two_pi * k, side="right")
        if i1 > i0:
            windows[nw, 0], windows[nw, 1] = i0, i1
            nw += 1
    return nw


@numba.njit(cache=True)
def _score_kernel(ox, oy, psi, angles, ranges, segs, seg_wall, cx, cy, radius, max_range,
                  range_tol, pose_tol, cos_floor, end_margin, wall_support, wall_through,
                  trig, ordered):
    """Cast the beams against the model edges; count support / see-through / occlusion
    (``wall_support (3,)`` and ``wall_through (2, 3)``: see-through returns, missing
    returns, per wall). Only the beams of the bearing sector the model lies in are cast
    (:func:`_sector` finds them; the counts are integers, the same in any order).
    ``trig (2, N)``: the beams' ``cos`` / ``sin`` of ``psi + angle``
    (NaN: not yet computed, filled in here) kept by the caller for one scan and ``psi``;
    ``(2, 0)``: none kept. ``ordered``: whether the angles ascend (:func:`_sector`)."""
    n_pred = 0
    n_sup = 0
    n_con = 0
    n_miss = 0
    dcx, dcy = cx - ox, cy - oy
    dist = math.sqrt(dcx * dcx + dcy * dcy)
    half = math.pi
    bearing = 0.0
    windows = np.empty((3, 2), dtype=np.int64)
    n_windows = 1
    windows[0, 0], windows[0, 1] = 0, angles.shape[0]
    if dist > radius:
        half = math.asin(radius / dist) + 0.01
        bearing = math.atan2(dcy, dcx)
        n_windows = _sector(angles, psi, bearing, half, windows, ordered)
    cached = trig.shape[1] == angles.shape[0]
    # the segments' direction-free terms and lengths, once for all beams (the same numbers)
    terms = segment_terms(segs, ox, oy)
    n_segs = segs.shape[0]
    lengths = np.empty(n_segs)
    for j in range(n_segs):
        lengths[j] = math.sqrt(terms[j, 2] * terms[j, 2] + terms[j, 3] * terms[j, 3])
    for w in range(n_windows):
        for i in range(windows[w, 0], windows[w, 1]):
            r = ranges[i]
            if math.isnan(r):
                continue
            a = psi + angles[i]
            if half < math.pi:
                da = _mod_two_pi(a - bearing + math.pi) - math.pi
                if abs(da) > half:
                    continue
            if cached:
                if math.isnan(trig[0, i]):
                    trig[0, i] = math.cos(a)
                    trig[1, i] = math.sin(a)
                dx, dy = trig[0, i], trig[1, i]
            else:
                dx, dy = math.cos(a), math.sin(a)
            best, bj, bs = nearest_segment_from(terms, dx, dy)
            if bj < 0 or best > max_range:
                continue
            ex, ey = terms[bj, 2], terms[bj, 3]
            length = lengths[bj]
            cosinc = abs(dx * ey - dy * ex) / length
            tol = range_tol + pose_tol / max(cosinc, cos_floor)
            n_pred += 1
            if abs(r - best) <= tol:
                n_sup += 1
                wall_support[seg_wall[bj]] += 1
            elif r > best + tol:
                if min(bs, 1.0 - bs) * length >= end_margin:
                    if math.isinf(r):
                        n_miss += 1
                        wall_through[1, seg_wall[bj]] += 1
                    else:
                        n_con += 1
                        wall_through[0, seg_wall[bj]] += 1
    return n_pred, n_sup, n_con, n_miss


@numba.njit(cache=True)
def _score_placed(fns, segs_local, seg_wall, ox, oy, psi, angles, ranges, points, cx, cy,
                  theta, radius, max_range, range_tol, pose_tol, cos_floor, end_margin, hd,
                  hw, ht, boxes, margin, tol, face_band, wall_support,
                  wall_through, trig, ordered):  # pragma: no cover - compiled
    """:func:`score_hypothesis`' counts in one call: the model placed at ``(cx, cy,
    theta)`` with numpy's products (:func:`mppidock.perception.npblas.place_segments`),
    the beams cast (:func:`_score_kernel`) and the intruders counted (:func:`_intruders`).
    Returns ``(n_pred, support, see-through, missing, intruders, blocked)``."""
    segs = npblas.place_segments(fns, segs_local, cx, cy, theta)
    n_pred, sup, con, miss = _score_kernel(ox, oy, psi, angles, ranges, segs, seg_wall, cx,
                                           cy, radius, max_range, range_tol, pose_tol,
                                           cos_floor, end_margin, wall_support, wall_through,
                                           trig, ordered)
    intr, blk = _intruders(points, cx, cy, theta, hd, hw, ht, boxes, margin, tol, face_band)
    return n_pred, sup, con, miss, intr, blk


@numba.njit(cache=True)
def _intruders(points, cx, cy, theta, hd, hw, ht, B, margin, tol, face_band):
    """Points inside the U's footprint (its outer faces; grown by ``margin`` beyond the open
    face) but ``tol`` clear of every wall box ``B`` (:func:`mppidock.control.field.wall_boxes`
    as 12 numbers): things where the dock's open water should be.

    Returns ``(intruders, blocked)``; ``blocked`` counts the intruders within ``face_band`` of
    the open-face line ``x = -hd`` (dock frame): returns lying across the hypothesised
    entrance, between the side walls' ends (a wall seen there means the berth does not open
    that way). Every return of the scan is tested, not only the candidate group's.
    """
    c, s = math.cos(theta), math.sin(theta)
    n = 0
    nb = 0
    for i in range(points.shape[0]):
        dx, dy = points[i, 0] - cx, points[i, 1] - cy
        x = c * dx + s * dy
        y = -s * dx + c * dy
        # beyond the walls' outer faces is outside the U (a quay behind the back wall, a boat
        # moored beside a side wall): only the open face side is grown by the margin
        if x < -hd - margin or x > hd + ht or abs(y) > hw + ht:
            continue
        # distance to the three wall boxes in the dock frame: the controller's own
        # point-box distance (control.kernel.walls_clearance; signed, > 0 outside)
        if walls_clearance(x, y, B) > tol:
            n += 1
            if abs(x + hd) <= face_band:
                nb += 1
    return n, nb


@numba.njit(cache=True)
def _chord_returns(fns, pts, mid, d, t_lo, t_hi, cx, cy, c, s, hd, hw, ht, tol,
                   min_returns):  # pragma: no cover - compiled
    """:func:`crosses_structure`'s test of one structure, compiled: whether
    ``min_returns`` of its returns ``pts`` along the chord (``t_lo <= (p - mid) . d <=
    t_hi``, numpy's product) also lie ``tol`` clear of the three wall boxes (the same
    element-wise numbers as the numpy code)."""
    k = pts.shape[0]
    rel = np.empty((k, 2))
    for i in range(k):
        rel[i, 0] = pts[i, 0] - mid[0]
        rel[i, 1] = pts[i, 1] - mid[1]
    t = npblas.matvec2(fns, rel, d) if k > 0 else np.empty(0)
    n_near = 0
    for i in range(k):
        if t[i] >= t_lo and t[i] <= t_hi:
            n_near += 1
    if n_near < min_returns:
        return False
    clear = 0
    for i in range(k):
        if not (t[i] >= t_lo and t[i] <= t_hi):
            continue
        dx, dy = pts[i, 0] - cx, pts[i, 1] - cy
        x = c * dx + s * dy
        y = -s * dx + c * dy
        ex = max(abs(x) - hd, 0.0)
        dw = min(np.hypot(ex, max(abs(y + hw) - ht, 0.0)),
                 np.hypot(ex, max(abs(y - hw) - ht, 0.0)))
        bx = max(abs(x - hd) - ht, 0.0)
        dw = min(dw, np.hypot(bx, max(abs(y) - hw - ht, 0.0)))
        if dw > tol:
            clear += 1
    return clear >= min_returns


# the entries of _score_counts' parameter array (uscore._score_params)
P_RADIUS, P_RANGE_TOL, P_POSE_TOL, P_COS_FLOOR, P_END_MARGIN, P_HD, P_HW, P_HT = range(8)
P_BOXES = 8  # 12 numbers: the wall boxes (mppidock.control.field.wall_boxes)
P_MARGIN, P_TOL, P_FACE_BAND, P_BLOCK_W, P_EXCUSE, P_RATIO, P_LEAST, P_CONTRA_W = range(20,
                                                                                         28)
N_PARAMS = 28


@numba.njit(cache=True)
def _score_counts(fns, segs_local, seg_wall, prm, ox, oy, psi, angles, ranges, points, cx,
                  cy, theta, max_range, stride, dropout, wall_support, wall_through, trig,
                  ordered):  # pragma: no cover - compiled
    """:func:`mppidock.perception.uscore.score_hypothesis` of the reading at ``(cx, cy,
    theta)`` in one call: :func:`_score_placed`'s counts, then the same integer and float
    operations the Python code makes of them. ``prm``: the berth's and configuration's
    numbers (``P_*``). Fills ``wall_support (3,)`` (scaled by ``stride``) and
    ``wall_through (3,)``; returns ``(n_pred, support, contra, intruders, blocked,
    seen_through, score)``."""
    b = prm[P_BOXES:P_BOXES + 12]
    boxes = (b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7], b[8], b[9], b[10], b[11])
    wt = np.zeros((2, 3), dtype=np.int64)
    n_pred, sup, con, miss, intr, blk = _score_placed(
        fns, segs_local, seg_wall, ox, oy, psi, angles, ranges, points, cx, cy, theta,
        prm[P_RADIUS], max_range, prm[P_RANGE_TOL], prm[P_POSE_TOL], prm[P_COS_FLOOR],
        prm[P_END_MARGIN], prm[P_HD], prm[P_HW], prm[P_HT], boxes, prm[P_MARGIN], prm[P_TOL],
        prm[P_FACE_BAND], wall_support, wt, trig, ordered)
    n_pred *= stride
    support = sup * stride
    intruders = intr * stride
    blocked = blk * stride
    # Python's round of a float: to the nearest integer, halves to even (np.rint's)
    extra = np.int64(np.rint((prm[P_BLOCK_W] - 1.0) * blocked))
    if dropout > 0.0:
        p = min(dropout, 0.95)
        miss = max(0, np.int64(miss - math.floor(prm[P_EXCUSE] * p / (1.0 - p) * sup)))
    contra = (con + miss) * stride + intruders + extra
    seen = False
    for w in range(3):
        through = wt[0, w] + wt[1, w]
        if not dropout > 0.0 and through * stride >= prm[P_LEAST] and \
                through > prm[P_RATIO] * float(wall_support[w] + through):
            seen = True
        wall_through[w] = 0 if dropout > 0.0 else through * stride
        wall_support[w] *= stride
    score = float(support) - prm[P_CONTRA_W] * float(contra)
    return n_pred, support, contra, intruders, blocked, seen, score
