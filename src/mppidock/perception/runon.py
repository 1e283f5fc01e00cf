"""A wall of the U ends at its corners (docs/perception.md, "A wall of the U ends at its
corners"): the scan's unbroken straight surfaces longer than any wall of the U
(:func:`unbroken`), and the rule that no wall of a reading may lie along one that runs on
past the wall's end (:func:`runs_on`). Used by :mod:`mppidock.perception.detector`."""

from __future__ import annotations

import math

import numpy as np

from mppidock.config import DockConfig
from mppidock.perception.config import PerceptionConfig
from mppidock.perception.lines import Line
from mppidock.perception.segmentation import ScanPoints
from mppidock.world.geometry import dock_wall_segments_local

# a run of missing returns (inf) this unlikely under the scan's measured dropout breaks a
# surface (chosen: 1 in 1000 per run)
_RUN_P = 1.0e-3
# -, at least this many missing beams in a row are allowed with no dropout measured (a
# return lost at a grazing incidence or beyond the range filter; chosen)
_MIN_RUN = 2
# -, a return between two of the surface's returns, off its line by this many inlier
# bands, is something else there (an occluder in front, or a gap seen through): a break
_OFF_BANDS = 2.0


def max_missing_run(dropout: float) -> int:
    """The most missing returns (beams) in a row a real surface shows at the measured
    ``dropout`` rate ``p``: the run length ``k`` with ``p^k`` below 1 in 1000 (6 beams at
    30 %, 10 at 50 %), at least 2."""
    if dropout <= 0.0:
        return _MIN_RUN
    p = min(dropout, 0.95)
    return max(_MIN_RUN, int(math.ceil(math.log(_RUN_P) / math.log(p))))


def unbroken(pts: ScanPoints, ln: Line, config: PerceptionConfig, dropout: float = 0.0
             ) -> bool:
    """Whether ``ln`` (a fitted face, world frame) is one straight surface the sensor sees
    without a break from end to end.

    The scan's returns in the line's band (``ransac_threshold`` either side, between its
    ends) are taken in beam order, over the sweep between the first and the last of them.
    A surface in view returns on every beam of that sweep, so the sweep must hold, between
    them, no return off the line by more than twice the band (something in front of it, or
    a gap seen through) and no run of missing returns (``inf``) longer than a real surface
    shows at the scan's measured dropout (:func:`max_missing_run`). Unknown beams (NaN) are
    no evidence and are skipped. Needs ``line_min_inliers`` returns in the band.
    """
    world = pts.world
    thr = config.ransac_threshold
    t_all = world @ ln.direction
    te = ln.ends @ ln.direction
    band = np.flatnonzero((np.abs(world @ ln.normal - ln.offset) < thr)
                          & (t_all >= te.min() - 1e-9) & (t_all <= te.max() + 1e-9))
    if band.size < config.line_min_inliers:
        return False
    n_beams = pts.ranges.size
    b = pts.beam[band]  # ascending (the returns are in beam order)
    # the sweep over the surface: from after the widest circular gap between its beams
    gaps = np.diff(b)
    wrap = int(b[0] + n_beams - b[-1])
    if gaps.size and int(gaps.max()) > wrap:
        k = int(np.argmax(gaps))
        start, span = int(b[k + 1]), int(b[k] + n_beams - b[k + 1] + 1)
    else:
        start, span = int(b[0]), int(b[-1] - b[0] + 1)
    beams = (start + np.arange(span)) % n_beams
    r = pts.ranges[beams]
    r = r[~np.isnan(r)]
    beams = beams[~np.isnan(pts.ranges[beams])]
    fin = np.isfinite(r)
    # a return off the line between its returns: an occluder or a gap seen through
    pt_of = np.full(n_beams, -1, dtype=np.int64)
    pt_of[pts.beam] = np.arange(pts.beam.size)
    p = world[pt_of[beams[fin]]]
    if np.any(np.abs(p @ ln.normal - ln.offset) >= _OFF_BANDS * thr):
        return False
    # the longest run of missing returns
    miss = ~fin
    if not miss.any():
        return True
    edges = np.diff(np.concatenate([[0], miss.astype(np.int8), [0]]))
    longest = int(np.max(np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)))
    return longest <= max_missing_run(dropout)


def runs_on(center, theta: float, dock: DockConfig, surfaces, config: PerceptionConfig
            ) -> bool:
    """Whether a wall of the U at ``(center, theta)`` lies along an unbroken straight
    surface that runs on past the wall's end (docs/perception.md, "A wall of the U ends at
    its corners").

    ``surfaces`` are lines (:class:`~mppidock.perception.lines.Line`, world frame, the faces
    as fitted) longer than any wall of the U whose returns run along them without a break
    (``lines.unbroken``: no gap that would cut them). A model wall (its center line,
    ``dock_wall_segments_local``) lies along one when they are parallel within
    ``parallel_tol``, the surface's line passes within half a wall thickness plus
    ``ransac_threshold`` of the wall's center line at both of the wall's ends, and the
    surface covers at least half the wall's length. It runs on when it reaches beyond the
    wall's ends by ``runon_min`` or more (both ends together): the surface is that much
    longer than the wall. A wall of a U 7 m wide or 8 m deep
    is such a surface beside the nominal 4 x 4 m U read on part of it; a berth's walls end
    at its corners, and a quay behind its back wall is hidden behind the berth, so its line
    (with the back wall's returns in its band) is broken where the side walls stand in
    front of it.
    """
    if not surfaces:
        return False
    ht = dock.wall_thickness / 2
    c, s = math.cos(theta), math.sin(theta)
    cx, cy = float(center[0]), float(center[1])
    near = ht + config.ransac_threshold
    for x0, y0, x1, y1 in dock_wall_segments_local(dock):
        # the wall's ends in the world frame, its direction and length
        ax, ay = cx + c * x0 - s * y0, cy + s * x0 + c * y0
        bx, by = cx + c * x1 - s * y1, cy + s * x1 + c * y1
        length = math.hypot(bx - ax, by - ay)
        ux, uy = (bx - ax) / length, (by - ay) / length
        for ln in surfaces:
            n, d = ln.normal, ln.offset
            if abs(n[0] * ux + n[1] * uy) > math.sin(config.parallel_tol):
                continue  # not parallel
            if abs(n[0] * ax + n[1] * ay - d) > near or abs(n[0] * bx + n[1] * by - d) > near:
                continue  # not on the wall's line
            t = (ln.ends[:, 0] - ax) * ux + (ln.ends[:, 1] - ay) * uy
            lo, hi = float(t.min()), float(t.max())
            if min(hi, length) - max(lo, 0.0) < 0.5 * length:
                continue  # it does not cover the wall
            if max(-lo, 0.0) + max(hi - length, 0.0) >= config.runon_min:
                return True
    return False


__all__ = ["unbroken", "runs_on", "max_missing_run"]
