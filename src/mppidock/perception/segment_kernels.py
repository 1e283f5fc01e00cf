"""The compiled parts of the scan's segmentation (:mod:`mppidock.perception.segmentation`):
the voxel grid, DBSCAN over it, the clusters' extents along fixed axes and the growth of a
group of clusters (docs/perception.md)."""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True)
def _usable(r, a, d_max, min_range):  # pragma: no cover - compiled
    """:func:`scan_points`' range filter: ``ranges`` (a usable return's range, ``inf``
    where none, NaN where the range or the angle is unknown) and the usable beams'
    indices, as its numpy masks give them."""
    n = r.shape[0]
    ranges = np.empty(n)
    beam = np.empty(n, dtype=np.int64)
    m = 0
    for i in range(n):
        ri = r[i]
        unknown = math.isnan(ri) or not math.isfinite(a[i])
        if unknown:
            ranges[i] = np.nan
        elif math.isfinite(ri) and ri <= d_max and ri >= min_range:
            ranges[i] = ri
            beam[m] = i
            m += 1
        else:
            ranges[i] = np.inf
    return ranges, beam[:m].copy()


@numba.njit(cache=True)
def _placed(rr, cos_a, sin_a, x, y, c, s):  # pragma: no cover - compiled
    """:func:`scan_points`' returns in the vessel frame (``rr cos``, ``rr sin``) and the world
    frame (``x + c v0 - s v1``, ``y + s v0 + c v1``), numpy's element-wise operations in its
    order."""
    m = rr.shape[0]
    vessel = np.empty((m, 2))
    world = np.empty((m, 2))
    for i in range(m):
        v0 = rr[i] * cos_a[i]
        v1 = rr[i] * sin_a[i]
        vessel[i, 0], vessel[i, 1] = v0, v1
        world[i, 0] = x + c * v0 - s * v1
        world[i, 1] = y + s * v0 + c * v1
    return vessel, world


@numba.njit(cache=True)
def _voxel_grid(points, size):  # pragma: no cover - compiled
    """:func:`voxel_grid` of ``M >= 1`` finite points."""
    m = points.shape[0]
    i0 = np.empty(m, dtype=np.int64)
    i1 = np.empty(m, dtype=np.int64)
    for i in range(m):
        i0[i] = np.int64(np.floor(points[i, 0] / size))
        i1[i] = np.int64(np.floor(points[i, 1] / size))
    lo0, lo1 = i0.min(), i1.min()
    for i in range(m):
        i0[i] -= lo0
        i1[i] -= lo1
    width = i1.max() + 1
    key = i0 * width + i1
    order = np.argsort(key)
    inverse = np.empty(m, dtype=np.int64)
    n = 0
    for k in range(m):
        if k > 0 and key[order[k]] != key[order[k - 1]]:
            n += 1
        inverse[order[k]] = n
    n += 1
    counts = np.zeros(n, dtype=np.int64)
    sx = np.zeros(n)
    sy = np.zeros(n)
    for i in range(m):
        v = inverse[i]
        counts[v] += 1
        sx[v] += points[i, 0]
        sy[v] += points[i, 1]
    cent = np.empty((n, 2))
    for v in range(n):
        cent[v, 0] = sx[v] / counts[v]
        cent[v, 1] = sy[v] / counts[v]
    return cent, counts, inverse


@numba.njit(cache=True)
def _dbscan(points, eps, min_samples, grid):  # pragma: no cover - compiled
    n = points.shape[0]
    labels = np.full(n, -1, dtype=np.int64)
    if n == 0:
        return labels
    # neighbours through a grid of eps cells: only the 3 x 3 cells around a point's own
    # can hold points within eps; points sorted by cell, each cell a contiguous run
    inv = 1.0 / eps
    ix = np.empty(n, dtype=np.int64)
    iy = np.empty(n, dtype=np.int64)
    for i in range(n):
        if grid:
            ix[i] = int(math.floor(points[i, 0] * inv))
            iy[i] = int(math.floor(points[i, 1] * inv))
        else:  # too many cells for int64 keys: one cell, every pair tested
            ix[i] = 0
            iy[i] = 0
    x0, y0 = ix.min(), iy.min()
    ny = iy.max() - y0 + 3
    key = (ix - x0 + 1) * ny + (iy - y0 + 1)
    order = np.argsort(key, kind="mergesort")
    skey = key[order]
    eps2 = eps * eps
    # neighbourhoods (a point is its own neighbour, as in scikit-learn), CSR layout
    start = np.zeros(n + 1, dtype=np.int64)
    buf = np.empty(16 * n, dtype=np.int64)
    m = 0
    for i in range(n):
        start[i] = m
        for dxc in range(-1, 2):
            for dyc in range(-1, 2):
                k = key[i] + dxc * ny + dyc
                lo = np.searchsorted(skey, k, side="left")
                hi = np.searchsorted(skey, k, side="right")
                for q in range(lo, hi):
                    j = order[q]
                    dx = points[j, 0] - points[i, 0]
                    dy = points[j, 1] - points[i, 1]
                    if dx * dx + dy * dy <= eps2:
                        if m >= buf.shape[0]:
                            grown = np.empty(2 * buf.shape[0], dtype=np.int64)
                            grown[:m] = buf[:m]
                            buf = grown
                        buf[m] = j
                        m += 1
    start[n] = m
    core = np.empty(n, dtype=np.bool_)
    for i in range(n):
        core[i] = start[i + 1] - start[i] >= min_samples
    # scikit-learn's dbscan_inner: clusters numbered in the order of their lowest-index
    # core point, grown depth-first through core points; a border point joins the first
    # cluster that reaches it (so the labels do not depend on the neighbours' order)
    stack = np.empty(m + 1, dtype=np.int64)
    label = 0
    for s in range(n):
        if labels[s] != -1 or not core[s]:
            continue
        top = 0
        i = s
        while True:
            if labels[i] == -1:
                labels[i] = label
                if core[i]:
                    for q in range(start[i], start[i + 1]):
                        v = buf[q]
                        if labels[v] == -1:
                            stack[top] = v
                            top += 1
            if top == 0:
                break
            top -= 1
            i = stack[top]
        label += 1
    return labels


@numba.njit(cache=True)
def _cluster_extents(proj, labels, ids):  # pragma: no cover - compiled
    """Per cluster ``ids[c]`` (sorted labels >= 0): the least and largest ``proj`` ``(M, D)``
    of its points ``(C, D)`` each, and its members in ascending order,
    ``flat[start[c]:start[c + 1]]`` (``np.flatnonzero(labels == ids[c])``)."""
    c_n = ids.shape[0]
    d_n = proj.shape[1]
    pos = np.full(ids[c_n - 1] + 1, -1, dtype=np.int64)
    for c in range(c_n):
        pos[ids[c]] = c
    lo = np.full((c_n, d_n), np.inf)
    hi = np.full((c_n, d_n), -np.inf)
    count = np.zeros(c_n, dtype=np.int64)
    for p in range(labels.shape[0]):
        lab = labels[p]
        if lab < 0:
            continue
        c = pos[lab]
        count[c] += 1
        for d in range(d_n):
            v = proj[p, d]
            # NaN wins, as numpy's min / max propagate it
            if v < lo[c, d] or v != v:
                lo[c, d] = v
            if v > hi[c, d] or v != v:
                hi[c, d] = v
    start = np.zeros(c_n + 1, dtype=np.int64)
    for c in range(c_n):
        start[c + 1] = start[c] + count[c]
    fill = start[:-1].copy()
    flat = np.empty(start[c_n], dtype=np.int64)
    for p in range(labels.shape[0]):
        lab = labels[p]
        if lab < 0:
            continue
        c = pos[lab]
        flat[fill[c]] = p
        fill[c] += 1
    return lo, hi, start, flat


@numba.njit(cache=True)
def _grow(ks, used, lo, hi, glo, ghi, limit, chosen):  # pragma: no cover - compiled
    """The greedy merge of :func:`candidate_groups` for one seed: each unused cluster ``k``
    in the order ``ks`` joins while the union's spread ``max(max(ghi, hi[k]) - min(glo,
    lo[k]))`` stays within ``limit`` (``glo`` / ``ghi`` grow in place, ``used`` is marked).
    Writes the clusters taken into ``chosen`` and returns how many."""
    n = 0
    d_n = glo.shape[0]
    for q in range(ks.shape[0]):
        k = ks[q]
        if used[k]:
            continue
        m = -np.inf
        for d in range(d_n):
            v = max(ghi[d], hi[k, d]) - min(glo[d], lo[k, d])
            if v > m or v != v:
                m = v
                if v != v:
                    break
        if m <= limit:
            for d in range(d_n):
                glo[d] = min(glo[d], lo[k, d])
                ghi[d] = max(ghi[d], hi[k, d])
            chosen[n] = k
            n += 1
            used[k] = True
    return n


@numba.njit(cache=True)
def _noise_fits(pn, glo, ghi, limit):  # pragma: no cover - compiled
    """Which of the noise points ``pn (K, D)`` (projections) fit in a group's spread:
    ``np.all((np.maximum(ghi, pn) - np.minimum(glo, pn)) <= limit, axis=1)`` of finite
    numbers."""
    k_n, d_n = pn.shape
    out = np.empty(k_n, dtype=np.bool_)
    for p in range(k_n):
        fit = True
        for d in range(d_n):
            v = pn[p, d]
            if not (max(ghi[d], v) - min(glo[d], v) <= limit):
                fit = False
                break
        out[p] = fit
    return out


@numba.njit(cache=True)
def _cluster_order(start, lo, hi, limit):  # pragma: no cover - compiled
    """:func:`candidate_groups`' seed order and oversized clusters from the members' bounds
    ``start`` and extents ``lo`` / ``hi`` ``(C, D)``: ``np.argsort(-np.diff(start),
    kind="stable")`` and ``np.max(hi - lo, axis=1) > limit`` (a NaN extent is no maximum
    above the limit, as numpy's)."""
    c_n, d_n = lo.shape
    neg = np.empty(c_n, dtype=np.int64)
    big = np.empty(c_n, dtype=np.bool_)
    for c in range(c_n):
        neg[c] = -(start[c + 1] - start[c])
        m = -np.inf
        for d in range(d_n):
            v = hi[c, d] - lo[c, d]
            if v > m or v != v:
                m = v
                if v != v:
                    break
        big[c] = m > limit
    return np.argsort(neg, kind="mergesort"), big
