"""A wall of the U ends at its corners (docs/perception.md, "A wall of the U ends at its
corners"): the scan's unbroken straight surfaces longer than any wall of the U
(:func:`unbroken`), and the rule that no wall of a reading may lie along one that runs on
past the wall's end (:func:`runs_on`). Used by :mod:`mppidock.perception.detector`."""

from __future__ import annotations

import math

import numba
import numpy as np

from mppidock.config import DockConfig
from mppidock.perception import npblas
from mppidock.perception.config import PerceptionConfig
from mppidock.perception.linejoin import band_of, band_of_numpy
from mppidock.perception.lines import Line
from mppidock.perception.npblas import matvec2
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
    if npblas.AVAILABLE:
        return _unbroken(npblas.FNS, np.ascontiguousarray(world, dtype=np.float64),
                         pts.beam, pts.ranges, np.ascontiguousarray(ln.ends, dtype=np.float64),
                         ln.direction, np.ascontiguousarray(ln.normal, dtype=np.float64),
                         float(ln.offset), float(thr), int(config.line_min_inliers),
                         max_missing_run(dropout))
    band, _ = band_of_numpy(world, ln, thr)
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


@numba.njit(cache=True)
def _unbroken(fns, world, beam, ranges, ends, direction, normal, offset, thr, min_inliers,
              max_run):  # pragma: no cover - compiled
    """:func:`unbroken`'s numpy code compiled, the same steps on the same numbers (each
    product numpy's, npblas: the band's along the whole of ``world``, the off-line test's on
    the gathered returns, as numpy forms them; a beam with a range but no return reads the
    last return, as numpy's index -1)."""
    m = world.shape[0]
    band = band_of(fns, world, ends, direction, normal, offset, thr)[0]
    nb = band.shape[0]
    if nb < min_inliers:
        return False
    b = np.empty(nb, dtype=np.int64)  # the band's beams, ascending
    for i in range(nb):
        b[i] = beam[band[i]]
    n_beams = ranges.shape[0]
    # the sweep over the surface: from after the widest circular gap between its beams
    wrap = b[0] + n_beams - b[nb - 1]
    k = -1
    for i in range(nb - 1):
        if k < 0 or b[i + 1] - b[i] > b[k + 1] - b[k]:
            k = i
    if k >= 0 and b[k + 1] - b[k] > wrap:
        start, span = b[k + 1], b[k] + n_beams - b[k + 1] + 1
    else:
        start, span = b[0], b[nb - 1] - b[0] + 1
    pt_of = np.full(n_beams, -1, dtype=np.int64)
    for i in range(beam.shape[0]):
        pt_of[beam[i]] = i
    # the sweep's beams with a return, and whether each known beam has one
    nf = 0
    sel = np.empty(span, dtype=np.int64)
    miss = np.zeros(span, dtype=np.bool_)
    nk = 0
    for q in range(span):
        bb = (start + q) % n_beams
        r = ranges[bb]
        if r != r:
            continue  # unknown: no evidence
        if math.isfinite(r):
            sel[nf] = pt_of[bb] if pt_of[bb] >= 0 else m + pt_of[bb]
            nf += 1
        else:
            miss[nk] = True
        nk += 1
    p = np.empty((nf, 2))
    for i in range(nf):
        p[i, 0] = world[sel[i], 0]
        p[i, 1] = world[sel[i], 1]
    if nf:
        off = matvec2(fns, p, normal)
        for i in range(nf):
            if abs(off[i] - offset) >= _OFF_BANDS * thr:
                return False
    # the longest run of missing returns
    longest, run = 0, 0
    for q in range(nk):
        run = run + 1 if miss[q] else 0
        longest = max(longest, run)
    return longest <= max_run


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
    # the surfaces' numbers as Python floats (the same products and sums as numpy's on
    # their arrays' elements, without numpy's scalars)
    faces = [(*ln.normal.tolist(), float(ln.offset), *ln.ends.ravel().tolist())
             for ln in surfaces]
    for x0, y0, x1, y1 in dock_wall_segments_local(dock).tolist():
        # the wall's ends in the world frame, its direction and length
        ax, ay = cx + c * x0 - s * y0, cy + s * x0 + c * y0
        bx, by = cx + c * x1 - s * y1, cy + s * x1 + c * y1
        length = math.hypot(bx - ax, by - ay)
        ux, uy = (bx - ax) / length, (by - ay) / length
        for n0, n1, d, e0x, e0y, e1x, e1y in faces:
            if abs(n0 * ux + n1 * uy) > math.sin(config.parallel_tol):
                continue  # not parallel
            if abs(n0 * ax + n1 * ay - d) > near or abs(n0 * bx + n1 * by - d) > near:
                continue  # not on the wall's line
            t0 = (e0x - ax) * ux + (e0y - ay) * uy
            t1 = (e1x - ax) * ux + (e1y - ay) * uy
            lo, hi = min(t0, t1), max(t0, t1)
            if min(hi, length) - max(lo, 0.0) < 0.5 * length:
                continue  # it does not cover the wall
            if max(-lo, 0.0) + max(hi - length, 0.0) >= config.runon_min:
                return True
    return False


__all__ = ["unbroken", "runs_on", "max_missing_run"]
