"""Scan -> point cloud -> clusters -> dock-sized candidate groups.

Stages (paper "Point Cloud Generation", "Clustering and Dock Identification"): drop returns
that are not finite or lie beyond ``d_max``; polar -> Cartesian in the vessel frame, then the
world frame through the scan pose; DBSCAN (:func:`dbscan`, compiled; the same labels as
scikit-learn's) on the centroids of a 0.2 m voxel grid of the points (a few hundred voxels
instead of up to 3600 points: DBSCAN's cost follows the area the returns cover, not the beam
count); merge clusters whose union still fits the
dock's footprint (grazing walls break into pieces or become DBSCAN noise; the merge puts them
back together).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from mppidock.config import DockConfig
from mppidock.perception.config import PerceptionConfig
from mppidock.perception.segment_kernels import (
    _cluster_extents,
    _cluster_order,
    _dbscan,
    _grow,
    _noise_fits,
    _placed,
    _usable,
    _voxel_grid,
)

# scan_points' filter and frames compiled (False: its numpy code, the reference)
_COMPILED = True

# Directions the cluster extents are measured along (0, 45, 90, 135 deg); the largest spread
# is within cos(22.5 deg) = 0.92 of the true diameter.
_MAX, _MIN = np.maximum.reduce, np.minimum.reduce
_AXES = np.array([[1.0, 0.0], [math.sqrt(0.5), math.sqrt(0.5)], [0.0, 1.0],
                  [-math.sqrt(0.5), math.sqrt(0.5)]])


@dataclass(frozen=True)
class ScanPoints:
    """The usable returns of one scan.

    Attributes
    ----------
    world : ndarray, shape (M, 2)
        Returns in the world frame [m], in beam order.
    vessel : ndarray, shape (M, 2)
        The same returns in the vessel frame [m].
    beam : ndarray, shape (M,)
        Index of each return's beam in the scan.
    ranges : ndarray, shape (N,)
        All beams' ranges with invalid / filtered beams set to ``inf`` (no return) and NaN
        kept as NaN (unknown).
    origin : ndarray, shape (2,)
        Sensor position in the world [m].
    psi : float
        Sensor heading [rad].
    """

    world: np.ndarray
    vessel: np.ndarray
    beam: np.ndarray
    ranges: np.ndarray
    origin: np.ndarray
    psi: float


def check_scan(scan) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Validated ``(ranges (N,), angles (N,), pose (3,))`` float arrays of ``scan``.

    Raises
    ------
    ValueError
        When ranges / angles are not 1-D of equal length or the pose is not ``(3,)``.
    """
    r = np.asarray(scan.ranges, dtype=float)
    a = np.asarray(scan.angles, dtype=float)
    pose = np.asarray(scan.pose, dtype=float)
    if r.ndim != 1 or a.ndim != 1 or r.shape != a.shape:
        raise ValueError(f"scan ranges and angles must be 1-D arrays of equal length, got "
                         f"{r.shape} and {a.shape}")
    if pose.shape != (3,):
        raise ValueError(f"scan pose must have shape (3,), got {pose.shape}")
    return r, a, pose


def scan_points(scan, config: PerceptionConfig) -> ScanPoints | None:
    """Range filter and polar -> Cartesian (vessel, then world frame).

    Returns ``None`` when the pose is not finite (nothing can be placed in the world).
    """
    r, a, pose = check_scan(scan)
    if not np.all(np.isfinite(pose)):
        return None
    d_max = config.max_range
    sensor_max = float(getattr(scan, "max_range", np.inf))
    if math.isfinite(sensor_max) and sensor_max > 0:
        d_max = min(d_max, sensor_max)
    c, s = math.cos(pose[2]), math.sin(pose[2])
    if _COMPILED:  # the same masks and element-wise numbers in two compiled calls
        r, a = np.ascontiguousarray(r), np.ascontiguousarray(a)
        ranges, beam = _usable(r, a, float(d_max), float(config.min_range))
        aa = a[beam]
        vessel, world = _placed(r[beam], np.cos(aa), np.sin(aa), float(pose[0]),
                                float(pose[1]), c, s)
        return ScanPoints(world=world, vessel=vessel, beam=beam, ranges=ranges,
                          origin=pose[:2].copy(), psi=float(pose[2]))
    nan = np.isnan(r) | ~np.isfinite(a)
    ok = np.isfinite(r) & (r <= d_max) & (r >= config.min_range) & ~nan
    ranges = np.where(ok, r, np.inf)
    ranges[nan] = np.nan
    beam = np.flatnonzero(ok)
    rr, aa = r[beam], a[beam]
    vessel = np.column_stack([rr * np.cos(aa), rr * np.sin(aa)])
    world = np.column_stack([pose[0] + c * vessel[:, 0] - s * vessel[:, 1],
                             pose[1] + s * vessel[:, 0] + c * vessel[:, 1]])
    return ScanPoints(world=world, vessel=vessel, beam=beam, ranges=ranges,
                      origin=pose[:2].copy(), psi=float(pose[2]))


def column_extents(a: np.ndarray) -> list[float]:
    """``a.max(axis=0) - a.min(axis=0)`` of an ``(M, K)`` array, as a list of K floats: the
    same maxima, minima and differences (max / min are exact, NaN propagates as in numpy),
    reduced column by column. numpy reduces ``axis=0`` of a C-ordered array with few
    columns one row at a time (~240 us for 2000 x 2 against ~15 us for its two columns)."""
    return [float(_MAX(a[:, j]) - _MIN(a[:, j])) for j in range(a.shape[1])]


def voxel_grid(points: np.ndarray, size: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Merge ``(M, 2)`` points on a square grid of ``size`` [m].

    Returns
    -------
    centroids : ndarray, shape (V, 2)
        Mean of the points in each occupied voxel.
    counts : ndarray, shape (V,)
        Points per voxel.
    inverse : ndarray, shape (M,)
        Voxel index of every point.

    Voxels are numbered in ascending key order (``np.unique``'s); the centroids are the
    points' sums in point order over the counts (``np.bincount``'s). Compiled
    (:func:`_voxel_grid`, the same numbers) for finite points.
    """
    p = np.ascontiguousarray(points, dtype=np.float64)
    if p.ndim == 2 and p.shape[0] > 0 and p.shape[1] == 2 and bool(np.isfinite(p).all()):
        return _voxel_grid(p, float(size))
    ij = np.floor(points / size).astype(np.int64)
    ij -= ij.min(axis=0)
    key = ij[:, 0] * (int(ij[:, 1].max()) + 1) + ij[:, 1]
    _, inverse, counts = np.unique(key, return_inverse=True, return_counts=True)
    inverse = inverse.reshape(-1)
    cx = np.bincount(inverse, weights=points[:, 0]) / counts
    cy = np.bincount(inverse, weights=points[:, 1]) / counts
    return np.column_stack([cx, cy]), counts, inverse


def dbscan(points: np.ndarray, eps: float, min_samples: int) -> np.ndarray:
    """``(V,)`` DBSCAN labels of ``(V, 2)`` points (``-1`` = noise), as
    ``sklearn.cluster.DBSCAN(eps, min_samples=min_samples).fit_predict`` gives them: a point
    with ``min_samples`` points within ``eps`` (itself included, distances ``<= eps``) is a
    core point, clusters are the connected core points (numbered in the order of their
    lowest-index core point) and the non-core points within ``eps`` of one (the first such
    cluster). Compiled, with a grid of ``eps`` cells for the neighbour search: scikit-learn's
    per-call argument checks alone took ~45 % of its DBSCAN time on the few hundred voxels
    of a scan (``tests/perception/test_dbscan.py`` checks the labels against it)."""
    p = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 2)
    # np.max(np.ptp(p, axis=0)) column by column (the same numbers, column_extents)
    grid = p.shape[0] > 0 and float(np.max(column_extents(p))) / eps < 1.0e6
    return _dbscan(p, float(eps), int(min_samples), bool(grid))


def cluster_points(points: np.ndarray, config: PerceptionConfig) -> np.ndarray:
    """``(M,)`` DBSCAN labels of ``(M, 2)`` points (``-1`` = noise).

    DBSCAN runs on the occupied voxels' centroids (``min_samples`` counts voxels), so its cost
    depends on the area the returns cover, not on how many beams hit (a berth seen from inside
    returns ~2700 points but only ~150 voxels of 0.2 m).
    """
    if points.shape[0] == 0:
        return np.zeros(0, dtype=int)
    cent, _, inverse = voxel_grid(points, config.voxel_size)
    vlab = dbscan(cent, config.dbscan_eps, config.dbscan_min_samples)
    return vlab[inverse]


def dock_diameter(dock: DockConfig) -> float:
    """Largest extent [m] of the nominal U (outer corners' diagonal)."""
    t = dock.wall_thickness
    return math.hypot(dock.depth + t, dock.width + t)


def candidate_groups(points: np.ndarray, labels: np.ndarray, dock: DockConfig,
                     config: PerceptionConfig, oversized: list | None = None
                     ) -> list[np.ndarray]:
    """Groups of point indices that could hold the whole dock, largest first.

    Clusters are merged greedily (largest first, nearest next) while the union's spread along
    four directions stays within the dock diagonal plus ``merge_margin``; clusters larger than
    that on their own are skipped. DBSCAN noise points that fit inside a group's allowed spread
    join it (grazing walls give sparse returns DBSCAN calls noise).

    Parameters
    ----------
    points : ndarray, shape (M, 2)
    labels : ndarray, shape (M,)

    oversized : list, optional
        Receives the index arrays of the clusters too large to be the dock on their own (a
        quay the berth is built against: see :func:`split_oversized`).

    Returns
    -------
    list of ndarray
        Index arrays into ``points``, at most ``config.max_candidates``.
    """
    limit = dock_diameter(dock) + config.merge_margin
    kept = labels[labels >= 0]
    # np.unique of integer labels as the ascending values bincount finds present (the same
    # ids, without its sort)
    ids = np.flatnonzero(np.bincount(kept)) if kept.dtype.kind in "iu" else np.unique(kept)
    if ids.size == 0:
        return []
    proj = points @ _AXES.T  # (M, 4)
    # each cluster's members (ascending) and extents along the four directions
    lo, hi, start, flat = _cluster_extents(proj, np.ascontiguousarray(labels, dtype=np.int64),
                                           ids.astype(np.int64))
    bounds = start.tolist()
    members = [flat[bounds[c]:bounds[c + 1]] for c in range(ids.size)]
    center = 0.5 * (lo[:, ::2] + hi[:, ::2])  # directions 0 and 2: x and y
    # np.argsort(-np.diff(start), kind="stable") and np.max(hi - lo, axis=1) > limit,
    # compiled (the same order and tests)
    order, big = _cluster_order(start, lo, hi, float(limit))
    used = big.copy()
    if oversized is not None:
        oversized.extend(members[k].copy() for k in np.flatnonzero(big))
    noise = np.flatnonzero(labels < 0)
    pn = np.ascontiguousarray(proj[noise])  # the noise points' projections, for every seed
    groups: list[np.ndarray] = []
    chosen_buf = np.empty(ids.size, dtype=np.int64)
    for seed in order:
        if used[seed]:
            continue
        used[seed] = True
        glo, ghi = lo[seed].copy(), hi[seed].copy()
        dist = np.hypot(*(center - center[seed]).T)
        n = _grow(np.argsort(dist, kind="stable"), used, lo, hi, glo, ghi, float(limit),
                  chosen_buf)
        idx = np.concatenate([members[seed]] + [members[k] for k in chosen_buf[:n]])
        if noise.size:
            # np.all((np.maximum(ghi, pn) - np.minimum(glo, pn)) <= limit, axis=1), compiled
            idx = np.concatenate([idx, noise[_noise_fits(pn, glo, ghi, float(limit))]])
        groups.append(np.sort(idx))
        if len(groups) >= config.max_candidates:
            break
    return groups


def split_oversized(points: np.ndarray, idx: np.ndarray, origin: np.ndarray,
                    dock: DockConfig, config: PerceptionConfig,
                    rng: np.random.Generator, structures: list | None = None
                    ) -> list[np.ndarray]:
    """Dock-sized groups inside a cluster too large to be the dock (``idx`` into ``points``).

    A berth built against a quay or a longer pier is one cluster with it. The cluster's
    straight structures longer than any wall of the U (``max(width, depth) + wall thickness
    + length_tol``) are found by :func:`mppidock.perception.lines.extract_lines`; what is not
    on them is clustered again, and each dock-sized remainder (the side walls standing out
    from the quay) becomes a group together with the stretch of the long structure beside
    it: its extent along the structure, plus a wall thickness and 0.2 m either side (the
    back wall, where it is collinear with the quay or touches it). A cluster without such a
    structure is clustered again at half ``dbscan_eps`` and the dock-sized merges of its
    pieces are the candidates (boats moored close beside the walls).

    ``structures``, when given, receives the long structures' lines (world frame): a berth
    cannot lie across one (``uscore.crosses_structure``).
    """
    from mppidock.perception.linejoin import step_parts
    from mppidock.perception.lines import extract_lines

    if idx.size < config.line_min_inliers:
        return []
    limit = dock_diameter(dock) + config.merge_margin
    max_len = max(dock.width, dock.depth) + dock.wall_thickness + config.length_tol
    thin = max(1, -(-idx.size // config.max_fit_points))
    sub = idx[::thin]
    lines = extract_lines(points[sub], origin, config, rng)
    long = []
    for ln in lines:
        if ln.length <= max_len:
            continue
        # two surfaces, one continuing the other beside its line (a boat's face flush with
        # the back wall's), are no one long structure: only a part longer than any wall is
        parts = step_parts(points[sub], ln, origin, config)
        long += [ln] if parts is None else [p for p in parts if p.length > max_len]
    if structures is not None:
        structures.extend(long)
    p = points[idx]
    if not long:
        # boats moored close beside the walls: at half the neighbourhood they come apart
        # from the berth, and the dock-sized merges of the pieces are tried instead
        fine = dataclasses.replace(config, dbscan_eps=0.5 * config.dbscan_eps)
        return [idx[g] for g in candidate_groups(p, cluster_points(p, fine), dock, fine)]
    on = np.zeros(idx.size, dtype=bool)
    for ln in long:
        t = p @ ln.direction
        lo, hi = (ln.ends @ ln.direction).min(), (ln.ends @ ln.direction).max()
        on |= (np.abs(p @ ln.normal - ln.offset) < config.ransac_threshold) \
            & (t >= lo - config.ransac_threshold) & (t <= hi + config.ransac_threshold)
    rest = np.flatnonzero(~on)
    if rest.size < config.line_min_inliers:
        return []
    labels = cluster_points(p[rest], config)
    out = []
    pad = dock.wall_thickness + 0.2
    # each structure's returns: along it, and within the inlier band of its line (the same
    # for every remainder)
    p_on = p[on]
    on_idx = np.flatnonzero(on)
    beside = [(p_on @ ln.direction,
               np.abs(p_on @ ln.normal - ln.offset) < config.ransac_threshold) for ln in long]
    for k in np.unique(labels[labels >= 0]):
        part = rest[labels == k]
        q = p[part]
        qa = q @ _AXES.T
        spread = np.max(qa, axis=0) - np.min(qa, axis=0)
        if np.max(spread) > limit or part.size < config.line_min_inliers:
            continue
        take = [part]
        for ln, (tp, near) in zip(long, beside, strict=True):
            t = q @ ln.direction
            dist = np.min(np.abs((q @ ln.normal) - ln.offset))
            if dist > dock.depth + config.corner_tol:
                continue  # this remainder does not reach the structure
            sel = near & (tp >= t.min() - pad) & (tp <= t.max() + pad)
            take.append(on_idx[sel])
        out.append(idx[np.unique(np.concatenate(take))])
    out.sort(key=lambda g: -g.size)
    return out


__all__ = ["ScanPoints", "split_oversized", "check_scan", "scan_points", "voxel_grid",
           "column_extents",
           "dbscan", "cluster_points",
           "candidate_groups", "dock_diameter"]
