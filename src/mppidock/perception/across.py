"""Readings whose walls lie in different candidate groups (docs/perception.md, "Walls split
across groups"): the wall candidates of a group (lines cut where they run on, collinear
pieces joined), pairs of nearby groups read together, a side pair placed along its axis,
and the check that each wall of such a reading is supported where its returns are. Used by
:mod:`mppidock.perception.detector`."""

from __future__ import annotations

import math

import numba
import numpy as np

from mppidock.config import DockConfig
from mppidock.perception.config import PerceptionConfig
from mppidock.perception.crossing import cut_at_crossings
from mppidock.perception.linejoin import cut_long_lines, join_collinear, refit_near_parallel
from mppidock.perception.lines import Line, extract_lines, seeded_rng
from mppidock.perception.segmentation import ScanPoints, dock_diameter
from mppidock.perception.ufit import STAGES, Hypothesis, enumerate_hypotheses
from mppidock.perception.uscore import accepted
from mppidock.world.frames import frame_xy


def wall_candidates(q: np.ndarray, lines: list[Line], max_len: float, origin: np.ndarray,
                     config: PerceptionConfig) -> list[Line]:
    """The fitted lines plus the parts of over-long ones (``linejoin.cut_long_lines``, and
    where another line crosses them, ``crossing.cut_at_crossings``) and the joins of
    collinear pieces (``linejoin.join_collinear``): wall candidates of the U."""
    cut = cut_at_crossings(q, cut_long_lines(q, lines, max_len, origin, config), max_len,
                           origin, config)
    return join_collinear(q, cut, max_len, origin, config)


def across_groups(pts: ScanPoints, examined: list[tuple[list[Line], np.ndarray, int]],
                   small: list[np.ndarray], dock: DockConfig, config: PerceptionConfig,
                   half_t: float, max_len: float, score, run_on: bool = False
                   ) -> list[tuple[Hypothesis, list[Line], list[int]]]:
    """Readings whose walls lie in two different candidate groups (docs/perception.md,
    "Walls split across groups").

    DBSCAN joins a wall to whatever stands within ``dbscan_eps`` of it: a boat moored beside
    a side wall, a quay just behind the back wall. That cluster can be dock-sized but too
    large to merge with the berth's other walls, which then form a group of their own, and
    no group holds two walls of the U. Here the wall lines of every pair of groups near
    enough to be parts of one U (some wall end of one within the dock diagonal plus
    ``merge_margin`` of a wall end of the other; groups too small to be examined alone
    contribute their lines too) are read together, with the joins of collinear pieces from
    both (one wall split between the groups): the U readings (``full``, then ``pair`` and
    ``L``) that use a wall of each group, or a joined one, are scored on the whole scan by
    the same ray consistency as every reading, and kept when accepted and when each of
    their walls is supported where its returns are (:func:`walls_supported`). ``run_on``:
    as :func:`mppidock.perception.ufit.enumerate_hypotheses`'.
    """
    xrng = seeded_rng(config.ransac_seed + 2)  # the earlier draws stay as they were
    sets = list(examined)
    for g in small:
        if g.size < config.line_min_inliers:
            continue
        thin = max(1, -(-g.size // config.max_fit_points))
        q = pts.world[g[::thin]]
        lines = extract_lines(q, pts.origin, config, xrng)
        if lines:
            sets.append((wall_candidates(q, lines, max_len, pts.origin, config), q, thin))
    sets = [([ln for ln in lines if ln.length <= max_len], q, thin) for lines, q, thin in sets]
    sets = [st for st in sets if st[0]]
    if len(sets) < 2:
        return []
    limit = dock_diameter(dock) + config.merge_margin
    ends = [np.vstack([ln.ends for ln in lines]) for lines, _, _ in sets]
    # each group's center lines, made once for all its pairs (a second group's are the same
    # lines re-indexed: shifted(reindexed(ln, n)) has the numbers of reindexed(shifted(ln), n))
    centers = [[ln.shifted(half_t) for ln in lines] for lines, _, _ in sets]
    out: list[tuple[Hypothesis, list[Line], list[int]]] = []
    for a in range(len(sets)):
        for b in range(a + 1, len(sets)):
            # (np.min(np.hypot(...)) over every pair of ends, compiled)
            if _least_gap(ends[a], ends[b]) > limit:
                continue  # no wall of one is near a wall of the other: not one U
            (la, qa, ta), (lb, qb, tb) = sets[a], sets[b]
            na = qa.shape[0]
            qab = np.vstack([qa, qb])
            lab = la + [ln.reindexed(na) for ln in lb]
            # (only the pairs of a line of each group are tried: the joins and refits within
            # one group were made there, and each pair's is made on its own)
            joined = [ln for ln in join_collinear(qab, lab, max_len, pts.origin, config,
                                                  across=len(la))[len(lab):]
                      if ln.index.min() < na <= ln.index.max()]
            # a side pair split between the groups that misses the parallel test narrowly
            refits = [ln for i, j, ri, rj in refit_near_parallel(
                qab, lab, dock.width, dock.wall_thickness, max_len, pts.origin, config,
                across=len(la)) if (i < len(la)) != (j < len(la)) for ln in (ri, rj)]
            raw = lab + joined + refits
            own = [0 if ln.index.max() < na else 1 for ln in refits]
            src = [0] * len(la) + [1] * len(lb) + [2] * len(joined) + own
            lines = centers[a] + [ln.reindexed(na) for ln in centers[b]] + [
                ln.shifted(half_t) for ln in raw[len(lab):]]
            thins = [ta] * len(la) + [tb] * len(lb) + [max(ta, tb)] * len(joined) + \
                [(ta, tb)[g] for g in own]
            # the readings within one group (read there already) are not made
            alone = [g if g < 2 else -1 for g in src]
            memo: dict = {}  # the lines' table and pairs, made once for the stages
            for kinds in STAGES[:-1]:
                found = False
                for h in enumerate_hypotheses(lines, dock, config, kinds, run_on, alone,
                                              memo):
                    score(h)
                    if accepted(h, config) and walls_supported(h, lines, thins):
                        if h.kind == "pair":
                            h = _place_pair(h, pts, dock, config, score)
                        out.append((h, lines, thins))
                        found = True
                if found:
                    break
    return out


@numba.njit(cache=True)
def _least_gap(ea, eb):  # pragma: no cover - compiled
    """``np.min(np.hypot(*(ea[:, None, :] - eb[None, :, :]).T))`` of ``(A, 2)`` and ``(B, 2)``
    points (the least distance between the two sets; ``np.hypot``'s numbers, libm's
    ``hypot``; a NaN distance is the minimum, as numpy's)."""
    best = np.inf
    for i in range(ea.shape[0]):
        for j in range(eb.shape[0]):
            d = np.hypot(ea[i, 0] - eb[j, 0], ea[i, 1] - eb[j, 1])
            if d < best or d != d:
                best = d
                if d != d:
                    return d
    return best


def _place_pair(h: Hypothesis, pts: ScanPoints, dock: DockConfig, config: PerceptionConfig,
                score) -> Hypothesis:
    """A side pair's position along the berth's axis from the back wall's returns.

    The pair alone fixes the axis and the lateral position; along the axis the extents put
    it (``ufit._anchors``), and a side wall's line reaches as far as whatever stands in its
    inlier band beyond its end (a quay 0.2 m behind the back wall). When at least
    ``line_min_inliers`` returns lie between the side walls within ``score_range_tol`` of the
    back wall's face the sensor sees (the inner face from in front of it), the reading is
    moved along its axis so that their median lies on that face, and kept when it then
    scores at least as well."""
    hd, hw, ht = dock.depth / 2, dock.width / 2, dock.wall_thickness / 2
    c, s = math.cos(h.theta), math.sin(h.theta)
    x, y = frame_xy(pts.world, h.center, h.theta)
    face = hd - ht if frame_xy(pts.origin[None, :2], h.center, h.theta)[0][0] < hd else hd + ht
    sel = (np.abs(y) < hw - ht - config.structure_margin) & \
        (np.abs(x - face) < config.score_range_tol)
    if int(sel.sum()) < config.line_min_inliers:
        return h
    shift = float(np.median(x[sel]) - face)
    moved = Hypothesis(center=h.center + shift * np.array([c, s]), theta=h.theta,
                       roles=h.roles, kind=h.kind, covariance=h.covariance)
    score(moved)
    if moved.score >= h.score and accepted(moved, config):
        return moved
    return h


_WALL_OF_LABEL = {"side_starboard": 0, "side_port": 1, "back": 2}  # ufit model wall order


def walls_supported(h: Hypothesis, lines: list[Line], thins: list[int]) -> bool:
    """Every wall the reading is built from is where its own returns are: the model wall
    gets at least half as many supporting beams as the line it stands for has returns (a
    stretch of a quay beside the berth, collinear with where a deeper berth's back wall
    would be, lies beyond the model wall's ends and supports nothing)."""
    return all(h.wall_support[_WALL_OF_LABEL[label]] >= 0.5 * lines[k].count * thins[k]
               for k, label in h.roles)
