"""Shape checks against the berth's known size (docs/perception.md, "Shape checks: a wall's
seen ends and its continuation"): :func:`misfit`.

A reading places the nominal U (``DockConfig`` width, depth, wall thickness) at a pose. Two
things the scan can show about each of its walls, from the returns along the wall's line and
the beams just past them, contradict the berth's size:

* **a free end short of the model's end** (:func:`end_shortfall`): the returns along a model
  wall stop, and the beams just past the last of them return nothing or beyond the wall's
  line (not occluded by something in front, not the wall going on, not unknown, not the
  scan's edge), while the model wall reaches on past that end: the real wall ends where the
  berth's would not (an L or a back wall of a U 1.5 m narrower, a pair or a wall seen alone
  too short for the berth);
* **a side wall that runs on** (:func:`runs_past`): returns continue the line of a model
  side wall beyond its end for ``runon_min`` or more, seen without a break from the returns
  at that end (nothing in front of the line between): a U deeper than the berth, or the
  side walls of a wider U read as its back wall. Back walls are not checked this way: a
  quay the berth is built into goes on along the back wall's line (``runon.runs_on``, with
  its unbroken-surface condition, covers them).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from mppidock.config import DockConfig
from mppidock.npsum import pairwise_sum
from mppidock.perception.config import PerceptionConfig
from mppidock.perception.runon import max_missing_run
from mppidock.world.geometry import dock_wall_segments_local

# m, a free end of a wall more than this short of the model's end (all free ends of the
# wall together, after the beam spacing and 3 sigma of range noise) rules the reading out:
# half the 1.5 m size difference, midway between the berth (0) and a U whose width
# or depth is off by 1.5 m (chosen)
END_SHORTFALL_M = 0.75
# m, along-line gap allowed between successive returns of a side wall's continuation, and
# between the model's end and the first of them (chosen: a grazing wall at 40 m shows a
# return every ~0.5 m)
RUN_GAP_M = 1.0
# m, returns within this of a model wall's end along its line belong to that end (the
# corner, a quay's face flush with the back wall): not a continuation (chosen: 3 sigma)
END_MARGIN_M = 0.3
# returns a side wall's continuation needs (chosen: a grazing 8 m wall at 30 m shows ~6 over
# its far 4 m)
RUN_MIN_RETURNS = 5


def _walls_local(dock: DockConfig) -> np.ndarray:
    """``(3, 3)`` rows ``(line coordinate, extent lo, extent hi)`` of the three walls in the
    dock frame (starboard side, port side, back, as ``world.geometry.dock_wall_segments_local``
    orders and places their center lines): a side wall's center line ``y = -+width/2`` over
    ``x`` from the open face on to the back wall's outer face (half a wall thickness past its
    center line's end); the back wall's ``x = depth/2`` over ``y`` across the side walls'
    outer faces."""
    seg = dock_wall_segments_local(dock)
    ht = dock.wall_thickness / 2
    return np.array([[seg[0, 1], seg[0, 0], seg[0, 2] + ht],
                     [seg[1, 1], seg[1, 0], seg[1, 2] + ht],
                     [seg[2, 0], seg[2, 1], seg[2, 3]]])


def misfit(center, theta: float, pts, dock: DockConfig, config: PerceptionConfig,
           noise_sigma: float = float("nan"), dropout: float = 0.0) -> bool:
    """Whether the scan ``pts`` (``segmentation.ScanPoints``) shows the nominal U at
    ``(center, theta)`` (world) to be the wrong size: a wall's free end short of the model's
    (:func:`end_shortfall` >= ``END_SHORTFALL_M``) or a wall running on
    (:func:`runs_past`). ``config`` is the scan's noise-scaled configuration,
    ``noise_sigma`` [m] the measured range noise, ``dropout`` the measured fraction of
    missing returns. Nothing is checked (``False``) where the noise could not be measured
    (NaN) or 3 sigma (at least ``range_sigma``) reaches ``END_SHORTFALL_M``: the ends cannot
    be placed to the tolerance the checks need.

    The returns are taken into the dock frame as ``world.frames.frame_xy`` does, element by
    element, and the walls checked in one compiled pass (:func:`_misfit`)."""
    world = pts.world
    if world.shape[0] == 0:
        return False
    if not math.isfinite(noise_sigma):
        return False  # too few returns to measure the noise the tolerances are set by
    sigma = max(config.range_sigma, float(noise_sigma))
    if 3.0 * sigma >= END_SHORTFALL_M:
        return False  # the ends cannot be placed to the tolerance the checks need
    c, s = math.cos(theta), math.sin(theta)  # as frame_xy takes them
    center = np.asarray(center, dtype=float)
    origin = np.asarray(pts.origin, dtype=float)
    return bool(_misfit(
        np.asarray(world, dtype=float), float(origin[0]), float(origin[1]), pts.beam,
        pts.ranges, float(center[0]), float(center[1]), c, s, _walls_local(dock),
        dock.wall_thickness / 2 + config.ransac_threshold, sigma, *_limits(dock, config,
                                                                            dropout)))


def _limits(dock: DockConfig, config: PerceptionConfig, dropout: float) -> tuple:
    """The compiled checks' remaining numbers (the module's rule constants read at the call,
    so that a changed one takes effect)."""
    steps = max_missing_run(dropout) + 1
    return (int(config.line_min_inliers), float(config.line_min_length), steps, steps - 1,
            max(dock.width, dock.depth) + dock.wall_thickness + config.length_tol,
            float(config.runon_min), float(END_SHORTFALL_M), float(END_MARGIN_M),
            float(RUN_GAP_M), int(RUN_MIN_RETURNS))


@numba.njit(cache=True)
def _misfit(world, ox_w, oy_w, beam, ranges, cx, cy, c, s, walls, band, sigma, lmi, lml,
            steps, max_run, reach, runon_min, shortfall_m, end_margin, run_gap,
            run_min):  # pragma: no cover - compiled
    """:func:`misfit`'s checks: ``world (M, 2)`` into the dock frame at ``(cx, cy)`` with
    ``c, s = cos, sin`` of its heading (``frame_xy``'s products and sums), then each wall
    of ``walls`` (:func:`_walls_local`) in turn."""
    m = world.shape[0]
    lx = np.empty(m)
    ly = np.empty(m)
    for i in range(m):
        dx, dy = world[i, 0] - cx, world[i, 1] - cy
        lx[i] = c * dx + s * dy
        ly[i] = -s * dx + c * dy
    dx, dy = ox_w - cx, oy_w - cy
    sx, sy = c * dx + s * dy, -s * dx + c * dy
    seen0 = seen1 = False  # the side walls (starboard, port): returns along them
    for w in range(3):
        line, lo, hi = walls[w, 0], walls[w, 1], walls[w, 2]
        side = w < 2
        if side:
            off = ly - line
            along = lx
            sens_along, sens_off = sx, sy - line
        else:
            off = lx - line
            along = ly
            sens_along, sens_off = sy, sx - line
        near = np.abs(off) <= band
        n_near = 0
        n_seen = 0
        for i in range(m):
            if near[i]:
                n_near += 1
                if along[i] >= lo and along[i] <= hi:
                    n_seen += 1
        if w == 0:
            seen0 = n_seen >= lmi
        elif w == 1:
            seen1 = n_seen >= lmi
        if n_near < lmi:
            continue
        if _shortfall(beam, ranges, off, along, near, lo, hi, band, sens_along, sens_off,
                      sigma, lmi, lml, steps, end_margin) >= shortfall_m:
            return True
        # the back wall not past a side wall seen standing at that end: a quay the berth is
        # built into goes on along the back wall's line there (its face flush with the back
        # wall's outer face, seen past the side wall from beside the berth)
        lo_end, hi_end = (True, True) if side else (not seen0, not seen1)
        if _runs_past(beam, ranges, off, along, near, lo, hi, band, sigma, max_run, reach,
                      runon_min, end_margin, run_gap, run_min, lo_end, hi_end):
            return True
    return False


def end_shortfall(pts, off: np.ndarray, along: np.ndarray, near: np.ndarray, lo: float,
                  hi: float, band: float, sensor: tuple[float, float], sigma: float,
                  config: PerceptionConfig, dropout: float = 0.0) -> float:
    """How far [m] the model wall ``[lo, hi]`` (along-line coordinates, dock frame) reaches on
    past the free ends of the returns along it, both ends together.

    ``off`` / ``along`` are every return's offset from the wall's center line and position
    along it, ``near`` the returns within ``band`` of the line, ``sensor`` the sensor's
    ``(position along, offset)``. The wall's returns are those near the line within
    ``END_MARGIN_M`` of the model's extent: ``line_min_inliers`` of them, seen from more
    than ``2 band`` off the line (from on it, the far end hides behind the near one), and
    spanning ``line_min_length`` along the line plus 6 ``sigma`` times the beams' mean
    |cosine| with it (the scatter range noise alone gives them along it: a face across the
    line seen end-on). An end (the extreme return along the line, also the first or the
    last of them in beam order) is free when the next ``max_missing_run(dropout) + 1``
    beams past it (away from the wall, in beam order) all return nothing or a point beyond
    the wall's line (farther from the sensor than ``band``). A beam that is unknown (NaN),
    filtered out, past the scan's first or last beam, on the line (the wall goes on) or in
    front of it (an occluder) leaves the end unknown. At a free end the model's excess over
    the extreme return counts, less the along-line spacing of the returns there times the
    beams checked (the real end lies before the first of them that shows open water, and a
    missing return may be dropout) and 3 ``sigma``. (Compiled: :func:`_shortfall`.)
    """
    return float(_shortfall(pts.beam, pts.ranges, np.asarray(off, dtype=float),
                            np.asarray(along, dtype=float), np.asarray(near, dtype=np.bool_),
                            float(lo), float(hi), float(band), float(sensor[0]),
                            float(sensor[1]), float(sigma), int(config.line_min_inliers),
                            float(config.line_min_length), max_missing_run(dropout) + 1,
                            float(END_MARGIN_M)))


@numba.njit(cache=True)
def _wall_returns(near, along, lo, hi, end_margin):  # pragma: no cover - compiled
    """The positions of the returns ``near`` the wall's line within ``end_margin`` of its
    extent ``[lo, hi]`` along it (:func:`end_shortfall`'s wall returns), ascending."""
    n = 0
    for i in range(near.shape[0]):
        if near[i] and along[i] >= lo - end_margin and along[i] <= hi + end_margin:
            n += 1
    idx = np.empty(n, dtype=np.int64)
    n = 0
    for i in range(near.shape[0]):
        if near[i] and along[i] >= lo - end_margin and along[i] <= hi + end_margin:
            idx[n] = i
            n += 1
    return idx


@numba.njit(cache=True)
def _shortfall(beam, ranges, off, along, near, lo, hi, band, sens_along, sens_off, sigma,
               lmi, lml, steps, end_margin):  # pragma: no cover - compiled
    idx = _wall_returns(near, along, lo, hi, end_margin)
    n = idx.shape[0]
    if n < lmi:
        return 0.0
    if abs(sens_off) <= 2.0 * band:
        return 0.0  # the sensor on the wall's line: its far end is hidden behind its near end
    # the returns' scatter along the line from range noise: sigma times the beams' mean
    # |cosine| with the line (a face across the line seen end-on spreads along it that way)
    vals = np.empty(n)
    b_first, b_last = beam[idx[0]], beam[idx[0]]
    for k in range(n):
        i = idx[k]
        vals[k] = along[i]
        b_first = min(b_first, beam[i])
        b_last = max(b_last, beam[i])
    # the first two and the last two of idx in the stable ascending order of vals
    a0, a1, z1, z0 = _sorted_ends(vals)
    first, second, last, before_last = idx[a0], idx[a1], idx[z0], idx[z1]
    span = along[last] - along[first]
    # the mean |cosine| is at most 1 (to rounding far below 1e-9), and the bound grows with
    # it for sigma >= 0: a span reaching the bound at 1 + 1e-9 passes without the cosines
    if not (sigma >= 0.0 and span >= lml + 6.0 * sigma * (1.0 + 1e-9)):
        cos_along = np.empty(n)
        for k in range(n):
            i = idx[k]
            da, do = along[i] - sens_along, off[i] - sens_off
            cos_along[k] = abs(da) / max(np.hypot(da, do), 1e-9)
        if span < lml + 6.0 * sigma * (pairwise_sum(cos_along, 0, n) / n):
            return 0.0  # a patch across the line (another wall's corner), not a wall along it
    return _free_ends(beam, ranges, off, along, first, second, last, before_last, b_first,
                      b_last, lo, hi, band, sens_off, sigma, steps)


@numba.njit(cache=True)
def _free_ends(beam, ranges, off, along, first, second, last, before_last, b_first, b_last,
               lo, hi, band, sens_off, sigma, steps):  # pragma: no cover - compiled
    """:func:`_shortfall`'s sum over the wall's two ends: ``first`` / ``second`` and
    ``last`` / ``before_last`` the returns at either end along the line, ``b_first`` /
    ``b_last`` the wall's first and last beams."""
    total = 0.0
    for e in range(2):
        if e == 0:
            end, nxt, model_end, sign = first, second, lo, -1.0
        else:
            end, nxt, model_end, sign = last, before_last, hi, 1.0
        excess = sign * (model_end - along[end])
        if excess <= 0.0:
            continue
        b, b2 = beam[end], beam[nxt]
        # the end along the line must be an end of the wall's sweep too (a straight wall
        # seen from one side: along-line and beam order agree); then outward is away from
        # the wall's other returns
        if b == b_last:
            out = 1
        elif b == b_first:
            out = -1
        else:
            continue
        spacing = abs(along[end] - along[nxt]) / abs(b - b2)
        if not _free(beam, ranges, b, out, steps, off, band, sens_off):
            continue
        # the real end lies before the first beam past it that shows open water; a missing
        # return there may be dropout, so up to the last of the beams checked
        total += max(excess - steps * spacing - 3.0 * sigma, 0.0)
    return total


@numba.njit(cache=True)
def _sorted_ends(vals):  # pragma: no cover - compiled
    """Positions ``(o[0], o[1], o[-2], o[-1])`` of ``o = np.argsort(vals, kind="mergesort")``
    for ``vals`` of two or more floats, found in one pass where none is NaN: a stable sort
    orders by ``(value, position)``, so ``o[0]`` is the least such pair, ``o[1]`` the least
    of the others, ``o[-1]`` the greatest, ``o[-2]`` the greatest of the others (NaN, which
    the sort puts last: the sort itself)."""
    n = vals.shape[0]
    for i in range(n):
        if math.isnan(vals[i]):
            o = np.argsort(vals, kind="mergesort")
            return o[0], o[1], o[n - 2], o[n - 1]
    a0, z0 = 0, 0  # the least and the greatest (value, position)
    for i in range(1, n):
        if vals[i] < vals[a0]:
            a0 = i
        if vals[i] >= vals[z0]:
            z0 = i
    a1, z1 = -1, -1  # the least and the greatest of the others
    for i in range(n):
        if i != a0 and (a1 < 0 or vals[i] < vals[a1]):
            a1 = i
        if i != z0 and (z1 < 0 or vals[i] >= vals[z1]):
            z1 = i
    return a0, a1, z1, z0


@numba.njit(cache=True)
def _free(beam, ranges, b, out, steps, off, band, sens_off):  # pragma: no cover - compiled
    """Whether the ``steps`` beams after beam ``b`` in direction ``out`` all return nothing
    (``inf``) or beyond the wall's line (see :func:`end_shortfall`)."""
    side = 1.0 if sens_off >= 0.0 else -1.0
    n_beams = ranges.shape[0]
    for k in range(1, steps + 1):
        bb = b + out * k
        if bb < 0 or bb >= n_beams:
            return False  # the scan's edge (a full circle's seam too: unknown, not free)
        r = ranges[bb]
        if math.isnan(r):
            return False
        if math.isinf(r):
            continue
        i = np.searchsorted(beam, bb)
        if i >= beam.shape[0] or beam[i] != bb:
            return False  # filtered out (spray): unknown
        if side * off[i] >= -band:
            return False  # on the line (the wall goes on) or in front of it (occluded)
    return True


def runs_past(pts, off: np.ndarray, along: np.ndarray, near: np.ndarray, lo: float,
              hi: float, band: float, sigma: float, dock: DockConfig,
              config: PerceptionConfig, dropout: float = 0.0,
              ends: tuple[bool, bool] = (True, True)) -> bool:
    """Whether returns continue a model wall's line beyond either of its ends (those of
    ``ends``, ``(lo end, hi end)``, that are ``True``), seen without a break from the
    returns at that end.

    ``off`` / ``along`` are every return's offset from the wall's center line and position
    along it (dock frame), ``near`` the returns within ``band`` (half a wall thickness plus
    ``ransac_threshold``) of it, ``[lo, hi]`` the model wall's extent. The near returns
    beyond ``END_MARGIN_M`` (or 3 ``sigma``, the range noise [m], if more) past an end (up
    to the longest wall of the U plus ``length_tol`` past it), taken outward from the end,
    form a run while each follows the last (the first, the wall's last return at that end,
    or the end if that lies inside) within ``RUN_GAP_M``. The
    wall runs on when such a run of ``RUN_MIN_RETURNS`` or more reaches ``runon_min`` or
    more past the end and the beams between the near return farthest inside the wall within
    ``RUN_GAP_M`` of the end and the run's first return show nothing off the line (no occluder
    in front, no gap seen through) and no run of missing returns longer than the measured
    dropout explains (``runon.max_missing_run``). A run that long inside the band is
    straight and parallel to the wall; a face across the line (a quay behind the back wall,
    a boat's end) is no longer than the band is wide; a quay flush with the back wall's
    line is seen past the side walls standing in front of it. (Compiled:
    :func:`_runs_past`.)
    """
    lim = _limits(dock, config, dropout)
    return bool(_runs_past(pts.beam, pts.ranges, np.asarray(off, dtype=float),
                           np.asarray(along, dtype=float), np.asarray(near, dtype=np.bool_),
                           float(lo), float(hi), float(band), float(sigma), lim[3], lim[4],
                           lim[5], lim[7], lim[8], lim[9], bool(ends[0]), bool(ends[1])))


@numba.njit(cache=True)
def _runs_past(beam, ranges, off, along, near, lo, hi, band, sigma, max_run, reach,
               runon_min, end_margin, run_gap, run_min, lo_end,
               hi_end):  # pragma: no cover - compiled
    margin = max(end_margin, 3.0 * sigma)
    n = along.shape[0]
    dist = np.empty(n)
    for e in range(2):  # past either end
        if e == 0:
            if not lo_end:
                continue
            for i in range(n):
                dist[i] = lo - along[i]
        else:
            if not hi_end:
                continue
            for i in range(n):
                dist[i] = along[i] - hi
        n_sel = 0
        n_at = 0
        for i in range(n):
            if near[i]:
                if dist[i] > margin and dist[i] <= reach:
                    n_sel += 1
                if dist[i] <= margin and dist[i] >= -run_gap:
                    n_at += 1
        if n_sel < run_min or n_at == 0:
            continue  # too few returns past the end, or the wall is not seen at that end
        sel = np.empty(n_sel, dtype=np.int64)
        dsel = np.empty(n_sel)
        k = 0
        start = -np.inf  # the wall's last return at the end (or the end itself)
        anchor = -1  # the return from up to run_gap inside, nearest the end's inside
        for i in range(n):
            if near[i]:
                if dist[i] > margin and dist[i] <= reach:
                    sel[k] = i
                    dsel[k] = dist[i]
                    k += 1
                if dist[i] <= margin and dist[i] >= -run_gap:
                    start = max(start, dist[i])
                    if anchor < 0 or dist[i] < dist[anchor]:
                        anchor = i
        o = np.argsort(dsel, kind="mergesort")
        sel = sel[o]
        dsel = dsel[o]
        # the run follows the wall's last return at the end (or the end itself)
        prev = max(0.0, start)
        stop = n_sel
        for q in range(n_sel):
            if dsel[q] - prev > run_gap:
                stop = q
                break
            prev = dsel[q]
        if stop < run_min or dsel[stop - 1] < runon_min:
            continue
        if _unbroken_between(beam, ranges, beam[anchor], beam[sel[0]], off, band, max_run):
            return True
    return False


@numba.njit(cache=True)
def _unbroken_between(beam, ranges, b0, b1, off, band, max_run):  # pragma: no cover
    """Whether the beams strictly between ``b0`` and ``b1`` return only on the line (within
    ``band``), unknown (NaN) or nothing in runs no longer than ``max_run``."""
    lo_b, hi_b = min(b0, b1), max(b0, b1)
    run = 0
    for bb in range(lo_b + 1, hi_b):
        r = ranges[bb]
        if math.isnan(r):
            continue  # unknown: no evidence, and no break in a run of missing returns
        if math.isinf(r):
            run += 1
            if run > max_run:
                return False
        else:
            run = 0
    i0 = np.searchsorted(beam, lo_b + 1)
    i1 = np.searchsorted(beam, hi_b)
    for i in range(i0, i1):
        if not abs(off[i]) <= band:
            return False
    return True


__all__ = ["misfit", "end_shortfall", "runs_past", "END_SHORTFALL_M"]
