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

import numpy as np

from mppidock.config import DockConfig
from mppidock.perception.config import PerceptionConfig
from mppidock.perception.runon import max_missing_run
from mppidock.world.frames import frame_xy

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


def _walls_local(dock: DockConfig) -> list[tuple[str, float, float, float]]:
    """``(kind, line coordinate, extent lo, extent hi)`` of the three walls in the dock frame:
    a side wall's center line ``y = +-width/2`` over ``x`` from the open face to the back
    wall's outer face; the back wall's ``x = depth/2`` over ``y`` across the side walls'
    outer faces."""
    hw, hd, ht = dock.width / 2, dock.depth / 2, dock.wall_thickness / 2
    return [("side", -hw, -hd, hd + ht), ("side", hw, -hd, hd + ht),
            ("back", hd, -hw - ht, hw + ht)]


def misfit(center, theta: float, pts, dock: DockConfig, config: PerceptionConfig,
           noise_sigma: float = float("nan"), dropout: float = 0.0) -> bool:
    """Whether the scan ``pts`` (``segmentation.ScanPoints``) shows the nominal U at
    ``(center, theta)`` (world) to be the wrong size: a wall's free end short of the model's
    (:func:`end_shortfall` >= ``END_SHORTFALL_M``) or a wall running on
    (:func:`runs_past`). ``config`` is the scan's noise-scaled configuration,
    ``noise_sigma`` [m] the measured range noise, ``dropout`` the measured fraction of
    missing returns. Nothing is checked (``False``) where the noise could not be measured
    (NaN) or 3 sigma (at least ``range_sigma``) reaches ``END_SHORTFALL_M``: the ends cannot
    be placed to the tolerance the checks need."""
    world = pts.world
    if world.shape[0] == 0:
        return False
    if not math.isfinite(noise_sigma):
        return False  # too few returns to measure the noise the tolerances are set by
    sigma = max(config.range_sigma, float(noise_sigma))
    if 3.0 * sigma >= END_SHORTFALL_M:
        return False  # the ends cannot be placed to the tolerance the checks need
    local = np.column_stack(frame_xy(world, center, theta))
    ox, oy = frame_xy(np.asarray(pts.origin, dtype=float)[None, :2], center, theta)
    sensor = (ox[0], oy[0])
    ht = dock.wall_thickness / 2
    band = ht + config.ransac_threshold
    seen: list[bool] = []  # the side walls (starboard, port): returns along them
    for kind, line, lo, hi in _walls_local(dock):
        if kind == "side":
            off, along, sens = local[:, 1] - line, local[:, 0], (sensor[0], sensor[1] - line)
        else:
            off, along, sens = local[:, 0] - line, local[:, 1], (sensor[1], sensor[0] - line)
        near = np.abs(off) <= band
        if kind == "side":
            seen.append(int(np.sum(near & (along >= lo) & (along <= hi)))
                        >= config.line_min_inliers)
        if int(near.sum()) < config.line_min_inliers:
            continue
        if end_shortfall(pts, off, along, near, lo, hi, band, sens, sigma, config,
                         dropout) >= END_SHORTFALL_M:
            return True
        # the back wall not past a side wall seen standing at that end: a quay the berth is
        # built into goes on along the back wall's line there (its face flush with the back
        # wall's outer face, seen past the side wall from beside the berth)
        ends = (True, True) if kind == "side" else (not seen[0], not seen[1])
        if runs_past(pts, off, along, near, lo, hi, band, sigma, dock, config, dropout,
                     ends):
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
    missing return may be dropout) and 3 ``sigma``.
    """
    idx = np.flatnonzero(near & (along >= lo - END_MARGIN_M) & (along <= hi + END_MARGIN_M))
    if idx.size < config.line_min_inliers:
        return 0.0
    beam = pts.beam
    n_beams = pts.ranges.size
    order = idx[np.argsort(along[idx])]
    sens_along, sens_off = sensor
    if abs(sens_off) <= 2.0 * band:
        return 0.0  # the sensor on the wall's line: its far end is hidden behind its near end
    # the returns' scatter along the line from range noise: sigma times the beams' mean
    # |cosine| with the line (a face across the line seen end-on spreads along it that way)
    da, do = along[idx] - sens_along, off[idx] - sens_off
    cos_along = np.abs(da) / np.maximum(np.hypot(da, do), 1e-9)
    if along[order[-1]] - along[order[0]] < config.line_min_length + \
            6.0 * sigma * float(np.mean(cos_along)):
        return 0.0  # a patch across the line (another wall's corner), not a wall along it
    b_first, b_last = int(beam[idx].min()), int(beam[idx].max())
    steps = max_missing_run(dropout) + 1
    total = 0.0
    for end, nxt, model_end, sign in ((order[0], order[1], lo, -1.0),
                                      (order[-1], order[-2], hi, 1.0)):
        excess = sign * (model_end - along[end])
        if excess <= 0.0:
            continue
        b, b2 = int(beam[end]), int(beam[nxt])
        # the end along the line must be an end of the wall's sweep too (a straight wall
        # seen from one side: along-line and beam order agree); then outward is away from
        # the wall's other returns
        if b == b_last:
            out = 1
        elif b == b_first:
            out = -1
        else:
            continue
        spacing = abs(float(along[end] - along[nxt])) / abs(b - b2)
        if not _free(pts, b, out, steps, off, band, sens_off, n_beams):
            continue
        # the real end lies before the first beam past it that shows open water; a missing
        # return there may be dropout, so up to the last of the beams checked
        total += max(excess - steps * spacing - 3.0 * sigma, 0.0)
    return total


def _free(pts, b: int, out: int, steps: int, off: np.ndarray, band: float, sens_off: float,
          n_beams: int) -> bool:
    """Whether the ``steps`` beams after beam ``b`` in direction ``out`` all return nothing
    (``inf``) or beyond the wall's line (see :func:`end_shortfall`)."""
    side = 1.0 if sens_off >= 0.0 else -1.0
    for k in range(1, steps + 1):
        bb = b + out * k
        if bb < 0 or bb >= n_beams:
            return False  # the scan's edge (a full circle's seam too: unknown, not free)
        r = pts.ranges[bb]
        if math.isnan(r):
            return False
        if math.isinf(r):
            continue
        i = int(np.searchsorted(pts.beam, bb))
        if i >= pts.beam.size or int(pts.beam[i]) != bb:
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
    line is seen past the side walls standing in front of it.
    """
    reach = max(dock.width, dock.depth) + dock.wall_thickness + config.length_tol
    margin = max(END_MARGIN_M, 3.0 * sigma)
    for dist, check in ((lo - along, ends[0]), (along - hi, ends[1])):  # past either end
        if not check:
            continue
        sel = np.flatnonzero(near & (dist > margin) & (dist <= reach))
        if sel.size < RUN_MIN_RETURNS:
            continue
        at_end = np.flatnonzero(near & (dist <= margin) & (dist >= -RUN_GAP_M))
        if at_end.size == 0:
            continue  # the wall is not seen at that end
        sel = sel[np.argsort(dist[sel])]
        dsel = dist[sel]
        # the run follows the wall's last return at the end (or the end itself)
        start = max(0.0, float(dist[at_end].max()))
        gaps = np.diff(np.concatenate([[start], dsel]))
        breaks = np.flatnonzero(gaps > RUN_GAP_M)
        stop = int(breaks[0]) if breaks.size else dsel.size
        if stop < RUN_MIN_RETURNS or dsel[stop - 1] < config.runon_min:
            continue
        anchor = int(at_end[np.argmin(dist[at_end])])  # from up to RUN_GAP_M inside
        if _unbroken_between(pts, int(pts.beam[anchor]), int(pts.beam[sel[0]]), off, band,
                             dropout):
            return True
    return False


def _unbroken_between(pts, b0: int, b1: int, off: np.ndarray, band: float,
                      dropout: float) -> bool:
    """Whether the beams strictly between ``b0`` and ``b1`` return only on the line (within
    ``band``), unknown (NaN) or nothing in runs no longer than ``max_missing_run``."""
    lo_b, hi_b = min(b0, b1), max(b0, b1)
    r = pts.ranges[lo_b + 1:hi_b]
    r = r[~np.isnan(r)]
    miss = np.isinf(r)
    if miss.any():
        edges = np.diff(np.concatenate([[0], miss.astype(np.int8), [0]]))
        if int(np.max(np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1))) > \
                max_missing_run(dropout):
            return False
    i0, i1 = np.searchsorted(pts.beam, [lo_b + 1, hi_b])
    return bool(np.all(np.abs(off[i0:i1]) <= band))


__all__ = ["misfit", "end_shortfall", "runs_past", "END_SHORTFALL_M"]
