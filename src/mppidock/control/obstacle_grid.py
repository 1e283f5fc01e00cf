"""The obstacle evidence map's compiled grid work (docs/costs.md, "Obstacles"): the
evidence rays of a scan, the occupied cells, the cells that changed between two scans, the
neighbour counts of returns, and the distance field of the obstacle cells, built whole or
updated in place around the cells that changed. :class:`mppidock.control.obstacles.ObstacleMap`
holds the grids and calls these; each is tested against a plain numpy or Python version in
tests/control/test_obstacle_map.py.
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True)
def _update_evidence(E, mark, seen, ox, oy, h, border, hx, hy, sx, sy, psi, angles, ranges,
                     max_range, every, margin, gain, max_level, free_factor, decay=1.0,
                     blank=False, defer_seen=False):
    """One scan's evidence: all evidence times ``decay`` (the fade since the last scan),
    then the hit cells of the returns ``(hx, hy)`` gain ``gain`` (capped at ``max_level``),
    then every cell a freeing ray passes through and no return hit keeps ``free_factor`` of
    its evidence, each cell once per scan (the module docstring). Returns the flat (C order)
    indices of the hit cells, in the order first hit.

    ``mark`` ``(nx, ny)`` uint8 is scratch, all 0 on entry and left so (1 hit, 2 freed
    this scan while in use). The rays only mark cells; the fade and the freed cells'
    factor are applied in one pass over the grid afterwards, without a branch (a hit cell's
    evidence is faded where it is hit; the other cells are read by nothing before the pass,
    so each is the same number ``E decay`` or ``(E decay) free_factor`` as when faded
    first; ``x * 1.0`` is ``x``): the rays' loop then reads the 1-byte marks alone,
    without a branch (measured: 1.6 -> 0.7 ms per harbour scan; the same evidence grid bit
    for bit; listing the marked cells instead of the pass over the grid put a branch back
    in the rays' loop and cost 1.3 ms more). A ray's samples on the grid are a prefix of
    them (:func:`_ray_prefix`), marked without a bounds test. Each ray's cells are computed
    in one loop, which vectorises, and marked in a second (measured on harbour scans: 1.1 ->
    0.57 ms per call; the same grids and hits bit for bit).

    ``blank``: the caller knows every evidence value is 0 on entry (no return has ever been
    a hit: empty water). With no hit in this scan either, fading and freeing leave every
    value 0 (0 times a finite factor), so only ``seen`` changes: the rays mark it directly
    (:func:`mark_seen`) and the pass over the grid is skipped: the same grids. With
    ``defer_seen`` as well, not even ``seen`` is marked: the caller (which sees that case
    as ``blank`` with no hit returned) marks it later with :func:`mark_seen` from the
    same scan, before anything reads it."""
    nx, ny = E.shape
    Ef = E.ravel()
    Mf = mark.ravel()
    Vf = seen.ravel()
    # v / h as v * (1 / h) where h is a power of two: the same number (both are the exact
    # quotient, rounded once), without a division in the ray loop
    inv = 1.0 / h
    pow2 = math.frexp(h)[0] == 0.5
    hits = np.empty(hx.shape[0], dtype=np.int64)
    nh = 0
    for q in range(hx.shape[0]):
        if pow2:
            i = int(math.floor((hx[q] - ox) * inv + 0.5))
            j = int(math.floor((hy[q] - oy) * inv + 0.5))
        else:
            i = int(math.floor((hx[q] - ox) / h + 0.5))
            j = int(math.floor((hy[q] - oy) / h + 0.5))
        if border <= i < nx - border and border <= j < ny - border:
            c = i * ny + j
            if Mf[c] == 0:
                Mf[c] = 1
                Ef[c] = min(max_level, Ef[c] * decay + gain)
                Vf[c] = True
                hits[nh] = c
                nh += 1
    if blank and nh == 0:  # nothing to fade or free: only seen changes
        if not defer_seen:
            mark_seen(seen, ox, oy, h, sx, sy, psi, angles, ranges, max_range, every, margin)
        return hits[:0].copy()
    cells = np.empty(int(max_range / h) + 2, dtype=np.int64)  # one ray's cells
    for b in range(0, angles.shape[0], every):
        stop, cells = _ray_cells(cells, ox, oy, h, inv, pow2, nx, ny, sx, sy, psi, angles[b],
                                 ranges[b], max_range, margin)
        for m in range(stop):
            c = cells[m]
            Mf[c] |= 2 if Mf[c] == 0 else 0
    for c in range(Ef.shape[0]):
        mk = Mf[c]
        e = Ef[c]
        e = e if mk == 1 else e * decay
        Ef[c] = e * free_factor if mk == 2 else e
        Vf[c] = Vf[c] | (mk == 2)
        Mf[c] = 0
    return hits[:nh].copy()


@numba.njit(inline="always", cache=True)
def _ray_cells(cells, ox, oy, h, inv, pow2, nx, ny, sx, sy, psi, angle, r, max_range,
               margin):
    """The flat indices of a freeing ray's cells on the grid, ``(stop, cells)``: the ray
    at ``psi + angle`` from ``(sx, sy)`` with range ``r`` (no return: ``max_range``) up to
    ``margin`` short of it, its cells ``cells[:stop]`` (``cells`` grown when too short).
    The cells are computed in one loop, which vectorises (the same operations on the same
    numbers); the callers mark them in a second, whose stores stay scalar."""
    if not math.isfinite(r):
        r = max_range
    length = r - margin
    if length <= 0.0:
        return 0, cells
    a = psi + angle
    dx = math.cos(a)
    dy = math.sin(a)
    stop = _ray_prefix(sx, sy, int(length / h), h, dx, dy, ox, oy, inv, pow2, nx, ny)
    if stop > cells.shape[0]:  # (a range beyond max_range)
        cells = np.empty(stop, dtype=np.int64)
    for m in range(stop):
        i, j = _ray_cell(sx, sy, m, h, dx, dy, ox, oy, inv, pow2)
        cells[m] = i * ny + j
    return stop, cells


@numba.njit(cache=True)
def mark_seen(seen, ox, oy, h, sx, sy, psi, angles, ranges, max_range, every, margin):
    """Mark in ``seen`` every cell that the freeing rays of one scan cross (the rays of
    :func:`_update_evidence`: every ``every``-th beam, up to ``margin`` short of its
    return or out to ``max_range``). ``seen`` only ever gains cells this way, so scans may
    be marked in any order, and later than they came (:class:`~mppidock.control.obstacles.
    ObstacleMap` defers them while nothing reads ``seen``)."""
    nx, ny = seen.shape
    Vf = seen.ravel()
    inv = 1.0 / h
    pow2 = math.frexp(h)[0] == 0.5
    cells = np.empty(int(max_range / h) + 2, dtype=np.int64)
    for b in range(0, angles.shape[0], every):
        stop, cells = _ray_cells(cells, ox, oy, h, inv, pow2, nx, ny, sx, sy, psi, angles[b],
                                 ranges[b], max_range, margin)
        for m in range(stop):
            Vf[cells[m]] = True


@numba.njit(inline="always", cache=True)
def _ray_cell(sx, sy, m, h, dx, dy, ox, oy, inv, pow2):
    """The cell ``(i, j)`` of a ray's ``m``-th sample, ``(sx, sy) + m h (dx, dy)``."""
    t = m * h
    if pow2:
        i = int(math.floor((sx + t * dx - ox) * inv + 0.5))
        j = int(math.floor((sy + t * dy - oy) * inv + 0.5))
    else:
        i = int(math.floor((sx + t * dx - ox) / h + 0.5))
        j = int(math.floor((sy + t * dy - oy) / h + 0.5))
    return i, j


@numba.njit(inline="always", cache=True)
def _on_grid(sx, sy, m, h, dx, dy, ox, oy, inv, pow2, nx, ny):
    """Whether a ray's ``m``-th sample lies on the ``(nx, ny)`` grid."""
    i, j = _ray_cell(sx, sy, m, h, dx, dy, ox, oy, inv, pow2)
    return 0 <= i < nx and 0 <= j < ny


@numba.njit(cache=True)
def _ray_prefix(sx, sy, n, h, dx, dy, ox, oy, inv, pow2, nx, ny):
    """How many of a ray's samples ``0 .. n`` come before the first off the grid (the rays
    stop there). Each of :func:`_ray_cell`'s operations rounds monotonically, so a cell
    index is monotone in ``m`` and the samples on the grid are one run of them: all where
    the first and the last are on it, else a prefix ended by bisection (none where the
    first is off)."""
    if not _on_grid(sx, sy, 0, h, dx, dy, ox, oy, inv, pow2, nx, ny):
        return 0
    if _on_grid(sx, sy, n, h, dx, dy, ox, oy, inv, pow2, nx, ny):
        return n + 1
    lo, hi = 0, n  # lo on the grid, hi off it
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if _on_grid(sx, sy, mid, h, dx, dy, ox, oy, inv, pow2, nx, ny):
            lo = mid
        else:
            hi = mid
    return hi


@numba.njit(cache=True)
def _offset_table(h, cap):
    """``(reach, table)``: ``reach = ceil(cap / h)`` and the distance ``h sqrt(di^2 + dj^2)``
    of every offset ``(di, dj)`` within ``reach`` along each axis, ``table[di + reach,
    dj + reach]``."""
    reach = int(math.ceil(cap / h))
    w = 2 * reach + 1
    table = np.empty((w, w))  # the distance of every offset, computed once
    for a in range(w):
        for b in range(w):
            di = a - reach
            dj = b - reach
            table[a, b] = h * math.sqrt(di * di + dj * dj)
    return reach, table


@numba.njit(inline="always", cache=True)
def _stamp_window(D, table, reach, i0, j0):
    """``D = min(D, table)`` over the window of cell ``(i0, j0)`` (clipped to the grid)."""
    nx, ny = D.shape
    w = 2 * reach + 1
    a0 = max(0, reach - i0)
    a1 = min(w, nx + reach - i0)
    b0 = max(0, reach - j0)
    b1 = min(w, ny + reach - j0)
    for a in range(a0, a1):
        row = D[i0 + a - reach]
        t = table[a]
        off = j0 - reach
        for b in range(b0, b1):
            row[off + b] = min(row[off + b], t[b])


@numba.njit(cache=True)
def _distance_field(D, ci, cj, h, cap):
    """``D`` ``(nx, ny)``: at every cell the least of ``cap`` and ``h sqrt(di^2 + dj^2)``
    over the cells ``(ci, cj)`` within ``ceil(cap / h)`` cells along each axis."""
    D[:, :] = cap
    reach, table = _offset_table(h, cap)
    for q in range(ci.shape[0]):
        _stamp_window(D, table, reach, ci[q], cj[q])


@numba.njit(cache=True)
def _distance_field_update(D, ci, cj, ai, aj, ri, rj, h, cap):
    """:func:`_distance_field` of the cells ``(ci, cj)`` from ``D``, that of an earlier set
    of cells, where ``(ai, aj)`` are the cells added since and ``(ri, rj)`` those removed
    (the same numbers: a value is the least of the same offsets' distances). A removed
    cell's window is reset to ``cap`` and stamped again by every cell within twice the
    reach of it (all that reach into that window); the added cells are stamped.

    The stamps again are clipped to the box around the reset windows: outside those
    windows no removed cell reached, so the values there are already the least over the
    remaining cells and a stamp leaves them as they are."""
    nx, ny = D.shape
    reach, table = _offset_table(h, cap)
    if ri.shape[0]:
        bi0, bi1 = nx, -1
        bj0, bj1 = ny, -1
        for q in range(ri.shape[0]):
            i0 = ri[q]
            j0 = rj[q]
            for i in range(max(0, i0 - reach), min(nx, i0 + reach + 1)):
                for j in range(max(0, j0 - reach), min(ny, j0 + reach + 1)):
                    D[i, j] = cap
            bi0 = min(bi0, max(0, i0 - reach))
            bi1 = max(bi1, min(nx - 1, i0 + reach))
            bj0 = min(bj0, max(0, j0 - reach))
            bj1 = max(bj1, min(ny - 1, j0 + reach))
        w = 2 * reach + 1
        for q in range(ci.shape[0]):
            for r in range(ri.shape[0]):
                if abs(ci[q] - ri[r]) <= 2 * reach and abs(cj[q] - rj[r]) <= 2 * reach:
                    i0 = ci[q]
                    j0 = cj[q]
                    a0 = max(reach - i0, bi0 - i0 + reach)
                    a1 = min(w, bi1 - i0 + reach + 1)
                    b0 = max(reach - j0, bj0 - j0 + reach)
                    b1 = min(w, bj1 - j0 + reach + 1)
                    for a in range(max(0, a0), a1):
                        row = D[i0 + a - reach]
                        t = table[a]
                        off = j0 - reach
                        for b in range(max(0, b0), b1):
                            row[off + b] = min(row[off + b], t[b])
                    break
    for q in range(ai.shape[0]):
        _stamp_window(D, table, reach, ai[q], aj[q])


@numba.njit(cache=True)
def _occupied_among(E, level, old, hits):
    """The flat (C order) indices, sorted, of the cells with ``E >= level`` among the
    cells ``old`` (sorted) and ``hits`` (any order): every occupied cell where no other
    cell can be occupied, as after an evidence update whose only gains are the hit
    cells' (the decay and the freeing keep a fraction at most 1 of a cell's evidence, so a
    cell below ``level`` before and not hit stays below)."""
    Ef = E.ravel()
    hs = np.sort(hits)
    out = np.empty(old.shape[0] + hs.shape[0], dtype=np.int64)
    n = 0
    a = 0
    b = 0
    last = -1
    while a < old.shape[0] or b < hs.shape[0]:
        if b >= hs.shape[0] or (a < old.shape[0] and old[a] <= hs[b]):
            c = old[a]
            a += 1
        else:
            c = hs[b]
            b += 1
        if c == last:
            continue
        last = c
        if Ef[c] >= level:
            out[n] = c
            n += 1
    return out[:n].copy()


@numba.njit(cache=True)
def _sorted_diff(new, old):
    """``(added, removed)``: the values of sorted ``new`` not in sorted ``old`` and those of
    ``old`` not in ``new``, each sorted (flat cell indices: C order, as ``np.nonzero``
    orders cells)."""
    added = np.empty(new.shape[0], dtype=np.int64)
    removed = np.empty(old.shape[0], dtype=np.int64)
    na = 0
    nr = 0
    a = 0
    b = 0
    while a < new.shape[0] or b < old.shape[0]:
        if b >= old.shape[0] or (a < new.shape[0] and new[a] < old[b]):
            added[na] = new[a]
            na += 1
            a += 1
        elif a >= new.shape[0] or old[b] < new[a]:
            removed[nr] = old[b]
            nr += 1
            b += 1
        else:
            a += 1
            b += 1
    return added[:na].copy(), removed[:nr].copy()


@numba.njit(cache=True)
def _dense(px, py, query, radius, need):
    """For every ``k`` in ``query``: whether at least ``need`` points ``(px, py)`` (itself
    included) lie within ``radius`` of point ``k`` (the squared distance test of
    :func:`_neighbor_counts`), that is ``_neighbor_counts(...) >= need``. The points come in
    scan order, so a return's neighbours are mostly the returns on the beams beside it: the
    ``need`` nearest indices each side are counted first, and only a point with too few
    there is counted among all (a subset's count is a lower bound of the full count)."""
    n = px.shape[0]
    out = np.zeros(query.shape[0], dtype=np.bool_)
    r2 = radius * radius
    rest = np.empty(query.shape[0], dtype=np.int64)
    nrest = 0
    for qi in range(query.shape[0]):
        k = query[qi]
        c = 0
        for m in range(max(0, k - need), min(n, k + need + 1)):
            dx = px[m] - px[k]
            dy = py[m] - py[k]
            if dx * dx + dy * dy <= r2:
                c += 1
        if c >= need:
            out[qi] = True
        else:
            rest[nrest] = qi
            nrest += 1
    if nrest:
        sub = np.empty(nrest, dtype=np.int64)
        for t in range(nrest):
            sub[t] = query[rest[t]]
        counts = _neighbor_counts(px, py, sub, radius)
        for t in range(nrest):
            out[rest[t]] = counts[t] >= need
    return out


@numba.njit(cache=True)
def _neighbor_counts(px, py, query, radius):
    """For every ``k`` in ``query``: the points ``(px, py)`` (itself included) at squared
    distance ``(px - px[k])^2 + (py - py[k])^2 <= radius^2``, summed in that order (as
    scipy's ``cKDTree.query_ball_point(..., return_length=True)`` counts them, p = 2).
    Points are binned in square cells a little wider than ``radius``, so every point within
    ``radius`` lies in the 3 x 3 cells about the query's."""
    n = px.shape[0]
    out = np.zeros(query.shape[0], dtype=np.int64)
    if n == 0:
        return out
    r2 = radius * radius
    size = radius * 1.001
    xmin = px.min()
    ymin = py.min()
    nbx = int((px.max() - xmin) / size) + 1
    nby = int((py.max() - ymin) / size) + 1
    cell = np.empty(n, dtype=np.int64)
    for k in range(n):
        cell[k] = int((px[k] - xmin) / size) * nby + int((py[k] - ymin) / size)
    start = np.zeros(nbx * nby + 1, dtype=np.int64)
    for k in range(n):
        start[cell[k] + 1] += 1
    for c in range(nbx * nby):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    order = np.empty(n, dtype=np.int64)
    for k in range(n):
        order[fill[cell[k]]] = k
        fill[cell[k]] += 1
    for qi in range(query.shape[0]):
        k = query[qi]
        cx = int((px[k] - xmin) / size)
        cy = int((py[k] - ymin) / size)
        c = 0
        for bx in range(max(0, cx - 1), min(nbx, cx + 2)):
            for by in range(max(0, cy - 1), min(nby, cy + 2)):
                b = bx * nby + by
                for p in range(start[b], start[b + 1]):
                    m = order[p]
                    dx = px[m] - px[k]
                    dy = py[m] - py[k]
                    if dx * dx + dy * dy <= r2:
                        c += 1
        out[qi] = c
    return out


@numba.njit(cache=True)
def _disc_test(px, py, x, y, r_near, r_shell):
    """``(near, shell)`` for the points ``(px, py)``: ``r < r_near`` and the indices,
    ascending, of those not near with ``r < r_shell``, where ``r = hypot(px - x, py - y)``
    (numpy's ``np.hypot``: libm's ``hypot``, as numba's) (``obstacles.explained``'s disc and
    the shell outside it)."""
    n = px.shape[0]
    near = np.empty(n, dtype=np.bool_)
    shell = np.empty(n, dtype=np.int64)
    m = 0
    for k in range(n):
        r = np.hypot(px[k] - x, py[k] - y)
        near[k] = r < r_near
        if not near[k] and r < r_shell:
            shell[m] = k
            m += 1
    return near, shell[:m].copy()
