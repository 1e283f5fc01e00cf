"""The line extraction's compiled inner loops (docs/perception.md): the centring of a
total-least-squares fit with numpy's pairwise summation, the RANSAC pair search, the
inlier bands, the removal of spent points, a segment's ends and its largest run, the
corner clearing and the refit's ownership of points by lines. :mod:`mppidock.perception.lines`
calls these; each gives the numbers of the numpy code it replaced, tested in
tests/perception/test_perception_compiled.py.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from mppidock.npsum import pairwise_sum
from mppidock.perception.npblas import dot, matmul_t2, matvec2


@numba.njit(cache=True)
def _centred(points):  # pragma: no cover - compiled
    """``(mean (2,), points - mean)`` of ``(K, 2)`` points (K >= 1), the mean as
    ``np.add.reduce(points, axis=0) / K`` gives it: numpy reduces over the rows of a C-ordered
    ``(K, 2)`` array one row after another, from the first (``tests/perception/
    test_perception_compiled.py`` checks it against numpy)."""
    k = points.shape[0]
    s0, s1 = points[0, 0], points[0, 1]
    for i in range(1, k):
        s0 += points[i, 0]
        s1 += points[i, 1]
    mean = np.empty(2)
    mean[0] = s0 / k
    mean[1] = s1 / k
    q = np.empty((k, 2))
    for i in range(k):
        q[i, 0] = points[i, 0] - mean[0]
        q[i, 1] = points[i, 1] - mean[1]
    return mean, q


@numba.njit(cache=True)
def _within(x, d, thr):  # pragma: no cover - compiled
    """``np.flatnonzero(np.abs(x - d) < thr)``."""
    n = 0
    for i in range(x.shape[0]):
        if abs(x[i] - d) < thr:
            n += 1
    out = np.empty(n, dtype=np.int64)
    n = 0
    for i in range(x.shape[0]):
        if abs(x[i] - d) < thr:
            out[n] = i
            n += 1
    return out


@numba.njit(cache=True)
def _drop(pool, idx):  # pragma: no cover - compiled
    """``pool`` without the positions ``idx`` (``keep = ones; keep[idx] = False;
    pool[keep]``)."""
    keep = np.ones(pool.shape[0], dtype=np.bool_)
    for i in idx:
        keep[i] = False
    n = 0
    for i in range(pool.shape[0]):
        if keep[i]:
            n += 1
    out = np.empty(n, dtype=pool.dtype)
    n = 0
    for i in range(pool.shape[0]):
        if keep[i]:
            out[n] = pool[i]
            n += 1
    return out


@numba.njit(cache=True)
def _segment(tt, foot0, foot1, d0, d1):  # pragma: no cover - compiled
    """A fitted segment's ``ends (2, 2)`` (``foot + min(tt) direction``, ``foot + max(tt)
    direction``) and its spread ``sum (tt - mean tt)^2``, as numpy computes them (the
    mean and sum pairwise, :func:`mppidock.npsum.pairwise_sum`)."""
    n = tt.shape[0]
    lo, hi = tt[0], tt[0]
    for i in range(1, n):
        lo = min(lo, tt[i])
        hi = max(hi, tt[i])
    ends = np.empty((2, 2))
    ends[0, 0] = foot0 + lo * d0
    ends[0, 1] = foot1 + lo * d1
    ends[1, 0] = foot0 + hi * d0
    ends[1, 1] = foot1 + hi * d1
    mean = pairwise_sum(tt, 0, n) / n
    dev = np.empty(n)
    for i in range(n):
        dev[i] = (tt[i] - mean) * (tt[i] - mean)
    return ends, pairwise_sum(dev, 0, n)


@numba.njit(cache=True)
def _corner_clear(points, x0, x1, radius, inside, i, j):  # pragma: no cover - compiled
    """Clear ``inside[:, i]`` and ``inside[:, j]`` for the points within ``radius`` of
    ``(x0, x1)`` (``np.hypot`` of the differences, as numpy computes them)."""
    for p in range(points.shape[0]):
        if np.hypot(points[p, 0] - x0, points[p, 1] - x1) < radius:
            inside[p, i] = False
            inside[p, j] = False


@numba.njit(cache=True)
def _best_pair_line(q, u, base, span, min_pair, sub, thr):  # pragma: no cover - compiled
    """The RANSAC round of :func:`extract_lines`, compiled: hypothesis ``k`` is the line
    through points ``i = floor(u[0, k] m)`` and ``j = i + base[k] + floor(u[1, k] span[k])``
    (``j = i + floor(u[1, k] m)`` where ``base[k] < 0``), modulo ``m``; pairs closer than
    ``min_pair`` are invalid. Each is scored by the points of ``sub`` within ``thr`` of it.
    Returns ``(k, score, nx, ny, d)`` of the first best one (``k = -1``: none valid)."""
    m = q.shape[0]
    best = -1
    top = -1
    bx = by = bd = 0.0
    # the scored points' coordinates as two contiguous columns: the count's loop below
    # runs on SIMD lanes (the same products and sums, point by point)
    n_sub = sub.shape[0]
    sx = np.empty(n_sub)
    sy = np.empty(n_sub)
    for p in range(n_sub):
        sx[p], sy[p] = sub[p, 0], sub[p, 1]
    for k in range(u.shape[1]):
        i = np.int64(u[0, k] * m)
        step = np.int64(u[1, k] * span[k]) + base[k]
        if step < 0:
            step = np.int64(u[1, k] * m)
        j = (i + step) % m
        ex = q[j, 0] - q[i, 0]
        ey = q[j, 1] - q[i, 1]
        length = np.hypot(ex, ey)
        if not length >= min_pair:
            continue
        nx = -ey / length
        ny = ex / length
        d = nx * q[i, 0] + ny * q[i, 1]
        c = 0
        for p in range(n_sub):
            if abs(sx[p] * nx + sy[p] * ny - d) < thr:
                c += 1
        if c > top:
            best, top, bx, by, bd = k, c, nx, ny, d
    return best, top, bx, by, bd


@numba.njit(cache=True)
def _largest_run(t: np.ndarray, max_gap: float) -> np.ndarray:  # pragma: no cover - compiled
    """Positions (into ``t``) of the largest run of sorted-adjacent values without a gap
    (the first of equally long ones)."""
    order = np.argsort(t, kind="mergesort")  # stable
    best_start = 0
    best_len = 0
    start = 0
    for q in range(1, t.shape[0] + 1):
        if q == t.shape[0] or t[order[q]] - t[order[q - 1]] > max_gap:
            if q - start > best_len:
                best_start, best_len = start, q - start
            start = q
    return order[best_start:best_start + best_len]


@numba.njit(cache=True)
def _ownership(dist, along, lo, hi, thr):  # pragma: no cover - compiled
    """:func:`refine_lines`' bands: ``inside (M, L)`` (within ``thr`` of line ``k`` and
    between ``lo[k]`` and ``hi[k]`` along it) and, per point, the nearest line it is inside
    (the first of equally near ones; 0 when none) and whether there is one, as
    ``np.argmin(np.where(inside, dist, inf), axis=1)`` and ``isfinite`` of that minimum."""
    m_n, l_n = dist.shape
    inside = np.empty((m_n, l_n), dtype=np.bool_)
    for p in range(m_n):
        for k in range(l_n):
            inside[p, k] = dist[p, k] < thr and along[p, k] >= lo[k] and along[p, k] <= hi[k]
    owner, owned = _nearest_inside(dist, inside)
    return inside, owner, owned


@numba.njit(cache=True)
def _nearest_inside(dist, inside):  # pragma: no cover - compiled
    m_n, l_n = dist.shape
    owner = np.zeros(m_n, dtype=np.int64)
    owned = np.zeros(m_n, dtype=np.bool_)
    for p in range(m_n):
        best = np.inf
        for k in range(l_n):
            if inside[p, k] and dist[p, k] < best:
                best = dist[p, k]
                owner[p] = k
        owned[p] = best < np.inf
    return owner, owned


# ------------------------------------------------------------------ fits through numpy's BLAS
# (mppidock.perception.npblas: the products numpy computes with its BLAS, called the same way)
@numba.njit(cache=True)
def _tls(fns, points):  # pragma: no cover - compiled
    """:func:`mppidock.perception.lines.tls_fit` compiled: ``(normal (2,), offset, sigma)``
    of C-contiguous ``(K, 2)`` points (K >= 2), each product numpy's."""
    mean, q = _centred(points)
    k = q.shape[0]
    sxx = dot(fns, k, q, 0, 2, q, 0, 2)
    syy = dot(fns, k, q, 1, 2, q, 1, 2)
    sxy = dot(fns, k, q, 0, 2, q, 1, 2)
    phi = 0.5 * math.atan2(2.0 * sxy, sxx - syy)
    n = np.empty(2)
    n[0] = -math.sin(phi)
    n[1] = math.cos(phi)
    res = matvec2(fns, q, n)
    rr = dot(fns, k, res, 0, 1, res, 0, 1)
    return n, dot(fns, 2, n, 0, 1, mean, 0, 1), math.sqrt(max(rr / k, 0.0))


@numba.njit(cache=True)
def _fit_line(fns, q, origin):  # pragma: no cover - compiled
    """:func:`mppidock.perception.lines._make_line`'s numbers for ``(K, 2)`` points
    (K >= 2): ``(normal, offset, ends (2, 2), sigma, spread)``, the normal toward
    ``origin``."""
    nb, db, sig = _tls(fns, q)
    if dot(fns, 2, nb, 0, 1, origin, 0, 1) - db < 0:
        nb = -nb
        db = -db
    direction = np.empty(2)
    direction[0] = -nb[1]
    direction[1] = nb[0]
    tt = matvec2(fns, q, direction)
    n = tt.shape[0]
    lo, hi = tt[0], tt[0]
    for i in range(1, n):
        lo = min(lo, tt[i])
        hi = max(hi, tt[i])
    f0, f1 = db * nb[0], db * nb[1]
    ends = np.empty((2, 2))
    ends[0, 0] = f0 + lo * direction[0]
    ends[0, 1] = f1 + lo * direction[1]
    ends[1, 0] = f0 + hi * direction[0]
    ends[1, 1] = f1 + hi * direction[1]
    mean = pairwise_sum(tt, 0, n) / n
    dev = np.empty(n)
    for i in range(n):
        dev[i] = (tt[i] - mean) * (tt[i] - mean)
    return nb, db, ends, sig, pairwise_sum(dev, 0, n)


@numba.njit(cache=True)
def _gather(points, idx):  # pragma: no cover - compiled
    """``points[idx]`` of ``(M, 2)`` points (C-contiguous)."""
    out = np.empty((idx.shape[0], 2))
    for i in range(idx.shape[0]):
        out[i, 0] = points[idx[i], 0]
        out[i, 1] = points[idx[i], 1]
    return out


@numba.njit(cache=True)
def _ransac_step(fns, points, pool, u, base, span, min_pair, sub_idx, thr, max_gap,
                 min_inliers, min_length, origin):  # pragma: no cover - compiled
    """One round of :func:`mppidock.perception.lines.extract_lines` after its draw ``u``:
    ``(state, normal, offset, ends, sigma, spread, run (indices into points), pool left)``
    with state 0 (stop: no line left), 1 (a line) or 2 (a run too short: points spent).
    ``sub_idx``: the scored subsample's positions in the pool (empty: all of it)."""
    q = _gather(points, pool)
    m = q.shape[0]
    sub = q if sub_idx.shape[0] == 0 else _gather(q, sub_idx)
    nb = np.empty(2)
    ends = np.zeros((2, 2))
    empty = np.empty(0, dtype=np.int64)
    best, top, nb0, nb1, db = _best_pair_line(q, u, base, span, min_pair, sub, thr)
    if best < 0:
        return 0, nb, 0.0, ends, 0.0, 0.0, empty, pool
    if top * (m / sub.shape[0]) < min_inliers:
        return 0, nb, 0.0, ends, 0.0, 0.0, empty, pool
    nb[0], nb[1] = nb0, nb1
    inl = _within(matvec2(fns, q, nb), db, thr)
    if inl.shape[0] < 2:
        return 0, nb, 0.0, ends, 0.0, 0.0, empty, pool
    nb, db, _ = _tls(fns, _gather(q, inl))
    new = _within(matvec2(fns, q, nb), db, thr)
    if new.shape[0] >= 2:
        inl = new
    direction = np.empty(2)
    direction[0], direction[1] = -nb[1], nb[0]
    run = inl[_largest_run(matvec2(fns, _gather(q, inl), direction), max_gap)]
    q_run = _gather(q, run)
    sig = 0.0
    if run.shape[0] >= 2:
        nb, db, sig = _tls(fns, q_run)
    direction[0], direction[1] = -nb[1], nb[0]
    tt = matvec2(fns, q_run, direction)
    state = 2
    spread = 0.0
    if run.shape[0] >= min_inliers and tt.max() - tt.min() >= min_length:
        if dot(fns, 2, nb, 0, 1, origin, 0, 1) - db < 0:  # the normal toward the sensor
            nb, db, direction, tt = -nb, -db, -direction, -tt
        ends, spread = _segment(tt, db * nb[0], db * nb[1], direction[0], direction[1])
        state = 1
    index = pool[run]
    left = _drop(pool, run if run.shape[0] >= 2 else inl)
    return state, nb, db, ends, sig, spread, index, left


@numba.njit(cache=True)
def _refit_owned(fns, points, owner, owned, owner_all, owned_all, n_lines, min_inliers,
                 origin):  # pragma: no cover - compiled
    """:func:`mppidock.perception.lines.refine_lines`' refits: per line ``k`` the line
    through the points it owns (``owned & (owner == k)``) when they are ``min_inliers`` or
    more, its ends from all the points it owns corners included (``owned_all & (owner_all
    == k)``). Returns ``refit (L,)`` (False: the line stays as it was), ``normal (L, 2)``,
    ``offset``, ``ends (L, 2, 2)``, ``sigma``, ``spread``, and the owned points' indices
    of line ``k`` as ``index[start[k]:start[k + 1]]``."""
    m = points.shape[0]
    refit = np.zeros(n_lines, dtype=np.bool_)
    normal = np.zeros((n_lines, 2))
    offset = np.zeros(n_lines)
    ends = np.zeros((n_lines, 2, 2))
    sigma = np.zeros(n_lines)
    spread = np.zeros(n_lines)
    start = np.zeros(n_lines + 1, dtype=np.int64)
    index = np.empty(m, dtype=np.int64)
    at = 0
    for k in range(n_lines):
        start[k] = at
        for p in range(m):
            if owned[p] and owner[p] == k:
                index[at] = p
                at += 1
        start[k + 1] = at
        c = at - start[k]
        if c < min_inliers or c < 2:
            continue
        e = 0
        for p in range(m):
            if owned_all[p] and owner_all[p] == k:
                e += 1
        if e == 0:
            continue  # (not reached: a line's own points are among those)
        idx = index[start[k]:at]
        nb, db, _, sig, spr = _fit_line(fns, _gather(points, idx), origin)
        ends_idx = np.empty(e, dtype=np.int64)
        e = 0
        for p in range(m):
            if owned_all[p] and owner_all[p] == k:
                ends_idx[e] = p
                e += 1
        direction = np.empty(2)
        direction[0], direction[1] = -nb[1], nb[0]
        tt = matvec2(fns, _gather(points, ends_idx), direction)
        lo, hi = tt[0], tt[0]
        for i in range(1, tt.shape[0]):
            lo = min(lo, tt[i])
            hi = max(hi, tt[i])
        f0, f1 = db * nb[0], db * nb[1]
        ends[k, 0, 0] = f0 + lo * direction[0]
        ends[k, 0, 1] = f1 + lo * direction[1]
        ends[k, 1, 0] = f0 + hi * direction[0]
        ends[k, 1, 1] = f1 + hi * direction[1]
        refit[k] = True
        normal[k, 0], normal[k, 1] = nb[0], nb[1]
        offset[k], sigma[k], spread[k] = db, sig, spr
    return refit, normal, offset, ends, sigma, spread, index, start


@numba.njit(cache=True)
def _bands(fns, points, normals, offsets, dirs, ends, thr):  # pragma: no cover - compiled
    """:func:`mppidock.perception.lines.refine_lines`' distances to and positions along the
    ``L`` lines of ``M >= 2`` points (numpy's ``points @ normals.T`` and ``points @
    dirs.T``), the lines' extents (``ends[k] @ dirs[k]`` widened by ``thr``) and
    :func:`_ownership` of them: ``(dist, along, lo, hi, inside, owner_all, owned_all)``."""
    m, n_lines = points.shape[0], normals.shape[0]
    dist = matmul_t2(fns, points, normals)
    for i in range(m):
        for k in range(n_lines):
            dist[i, k] = abs(dist[i, k] - offsets[k])
    along = matmul_t2(fns, points, dirs)
    lo = np.empty(n_lines)
    hi = np.empty(n_lines)
    for k in range(n_lines):
        t = matvec2(fns, np.ascontiguousarray(ends[k]), np.ascontiguousarray(dirs[k]))
        lo[k] = min(t[0], t[1]) - thr
        hi[k] = max(t[0], t[1]) + thr
    inside, owner_all, owned_all = _ownership(dist, along, lo, hi, thr)
    return dist, along, lo, hi, inside, owner_all, owned_all
