"""Compiled versions of the two grid algorithms behind the geodesic cost-to-go
(:func:`mppidock.control.field.march_cost_to_go`, docs/costs.md "Obstacles"), written to give
the same numbers as the library calls they replace, bit for bit, in a fraction of the time:

* :func:`fast_march`: the second-order fast marching method (Sethian's upwind update with
  the two-point one-sided difference where two frozen points line up) as scikit-fmm's
  ``skfmm.distance(phi, dx=h)`` computes it for a masked ``phi`` on a 2-D grid: the same
  initial front, the same updates and fallbacks, the same arithmetic in the same order and
  the same rounds (the band's cells of the least value frozen together, then their
  neighbours updated; within a round the order does not matter, so any exact priority
  queue gives the same numbers: a 4-ary heap here). The grids are bytes, padded, and the
  march is one compiled loop (15 -> 7.7 ms on the 225 x 225 harbour grid).
* :func:`nearest_reached`: the exact Euclidean feature transform of Maurer, Qi and
  Raghavan (IEEE PAMI 25, 2003) as ``scipy.ndimage.distance_transform_edt(~free,
  sampling=h, return_indices=True)`` computes it (lower envelope along the first axis, then
  along the second, ties to the lower index), but only where it is needed: the nearest
  reached cell and its distance at the cells the march did not reach. A reached cell's
  feature is itself (distance 0), so a column without an unreached cell needs no first
  pass and a row without one no second.

Both are tested against the library calls on random and harbour grids in
tests/control/test_fastmarch.py.
"""

from __future__ import annotations

import math

import numba
import numpy as np

# cell states of the march (scikit-fmm's numbering)
_FAR, _NARROW, _FROZEN, _MASK = 0, 1, 2, 3
_MAXD = np.finfo(np.float64).max
_EPS = np.finfo(np.float64).eps
_AA = 9.0 / 4.0
_THIRD = 1.0 / 3.0


@numba.njit(inline="always", cache=True)
def _nbr(flag, p, off, excl):
    """The cell ``off`` away from ``p`` (flat index on the padded grid), or -1 when it is
    in state ``excl`` (the padding is masked: off the grid reads as a masked cell)."""
    q = p + off
    if flag[q] == excl:
        return -1
    return q


@numba.njit(inline="always", cache=True)
def _side_ok(d2, v1):
    """The second point ``d2`` beyond the first ``v1`` is usable (monotone outward)."""
    return (d2 <= v1 and v1 >= 0) or (d2 >= v1 and v1 <= 0)


@numba.njit(inline="always", cache=True)
def _quadratic_root(a, b, c, upper):
    """``(True, root)`` of ``a x^2 + b x + c`` (the larger where ``upper``), or ``(False,
    0.0)`` where it has no real root."""
    det = b * b - 4 * a * c
    if det >= 0:
        if upper:
            return True, (-b + math.sqrt(det)) / 2.0 / a
        return True, (-b - math.sqrt(det)) / 2.0 / a
    return False, 0.0


@numba.njit(inline="always", cache=True)
def _update(flag, dist, up, p, stride, idx2):
    """The second-order upwind value of cell ``p`` from its frozen neighbours; where its
    quadratic has no real root, the first-order value; where that has none either, the
    first-order quadratic's minimum point (scikit-fmm's fallbacks). ``stride``: the padded
    grid's row length; ``up[p]``: ``phi > machine epsilon`` there, the root's side.

    Per axis: the frozen neighbour of least magnitude (the lower side first, the other
    only when strictly less), and the point beyond it when frozen and monotone; as
    scikit-fmm, the point beyond the lower side stays when the upper side's neighbour is
    taken without one. The selections are written without branches (the march spends
    most of its time here); adding ``0.0`` to ``a`` and ``c`` (never -0.0: sums of
    non-negative terms) and subtracting ``0.0`` from ``b`` leave them as they were, so an
    axis without a frozen neighbour changes nothing, as when it is skipped."""
    a = 0.0
    b = 0.0
    c = 0.0
    a1 = 0.0
    b1 = 0.0
    c1 = 0.0
    for dim in range(2):
        step = stride if dim == 0 else 1
        lo = p - step
        hi = p + step
        dl = dist[lo]
        dh = dist[hi]
        fl = flag[lo] == _FROZEN
        fh = flag[hi] == _FROZEN
        dl2 = dist[lo - step]
        dh2 = dist[hi + step]
        v1 = dl if fl else _MAXD
        v2 = dl2 if (fl and flag[lo - step] == _FROZEN and _side_ok(dl2, dl)) else _MAXD
        take = fh and abs(dh) < abs(v1)
        v1 = dh if take else v1
        v2 = dh2 if (take and flag[hi + step] == _FROZEN and _side_ok(dh2, dh)) else v2
        two = v2 < _MAXD
        one = v1 < _MAXD
        tp = _THIRD * (4 * v1 - v2)
        a += (idx2 * _AA) if two else (idx2 if one else 0.0)
        b -= (idx2 * 2 * _AA * tp) if two else ((idx2 * 2 * v1) if one else 0.0)
        c += (idx2 * _AA * (tp * tp)) if two else ((idx2 * (v1 * v1)) if one else 0.0)
        # the first-order terms, for the fallback
        a1 += idx2 if one else 0.0
        b1 -= (idx2 * 2 * v1) if one else 0.0
        c1 += (idx2 * (v1 * v1)) if one else 0.0
    ok, root = _quadratic_root(a, b, c - 1, up[p])
    if ok:
        return root
    ok, root = _quadratic_root(a1, b1, c1 - 1, up[p])  # first order
    if ok:
        return root
    return -b1 / (2.0 * a1)


# The narrow band's 4-ary min-heap, values stored by heap position: ``hv[k]`` the value at
# position k, ``hc[k]`` its cell, ``where[cell]`` the cell's position; the children of k
# are 4k + 1 .. 4k + 4 (half the levels of a binary heap: 9.5 -> 7.7 ms a harbour march).

@numba.njit(inline="always", cache=True)
def _heap_put(hv, hc, where, k, v, c):
    """Entry ``k`` of the heap holds cell ``c`` at value ``v``."""
    hv[k] = v
    hc[k] = c
    where[c] = k


@numba.njit(inline="always", cache=True)
def _heap_up(hv, hc, where, k):
    v = hv[k]
    c = hc[k]
    while k > 0:
        parent = (k - 1) >> 2
        if v < hv[parent]:
            _heap_put(hv, hc, where, k, hv[parent], hc[parent])
            k = parent
        else:
            break
    _heap_put(hv, hc, where, k, v, c)


@numba.njit(inline="always", cache=True)
def _heap_down(hv, hc, where, length, k):
    v = hv[k]
    c = hc[k]
    while True:
        first = 4 * k + 1
        if first >= length:
            break
        best = first
        bv = hv[first]
        last = min(first + 4, length)
        for ch in range(first + 1, last):
            if hv[ch] < bv:
                bv = hv[ch]
                best = ch
        if bv < v:
            _heap_put(hv, hc, where, k, bv, hc[best])
            k = best
        else:
            break
    _heap_put(hv, hc, where, k, v, c)


@numba.njit(inline="always", cache=True)
def _renew(flag, dist, up, q, stride, idx2, hv, hc, where, length):
    """Update the narrow-band cell ``q`` (:func:`_update`) and move it in the heap (``length``
    entries) to its new value; an update that finds nothing (0.0) leaves it as it was."""
    d = _update(flag, dist, up, q, stride, idx2)
    if d != 0.0:
        w = where[q]
        old = hv[w]
        hv[w] = abs(d)
        if hv[w] < old:
            _heap_up(hv, hc, where, w)
        elif hv[w] > old:
            _heap_down(hv, hc, where, length, w)
        dist[q] = d


@numba.njit(cache=True)
def fast_march(phi, blocked, h):
    """``(n, m)``: the signed distance [m] from the zero contour of ``phi`` ``(n, m)``
    (cells ``h`` [m] apart) around the ``blocked`` cells ``(n, m)`` bool, NaN where the march
    did not reach (and on blocked cells): the numbers of
    ``np.ma.filled(skfmm.distance(np.ma.MaskedArray(phi, mask=blocked), dx=h), np.nan)``.
    Raises ValueError where ``phi`` has no zero contour off the blocked cells (as
    scikit-fmm does).

    The grid is padded with two masked cells on every side (a masked neighbour and one off
    the grid are the same to the march), so a neighbour is one offset away."""
    n, m = phi.shape
    P = 2
    stride = m + 2 * P
    size = (n + 2 * P) * stride
    ph = np.zeros(size)
    flag = np.full(size, _MASK, dtype=np.int8)
    dist = np.zeros(size)
    up = np.zeros(size, dtype=np.bool_)  # the root's side: phi > machine epsilon
    # the front: zeros of phi (off the blocked cells), then the cells where phi changes
    # sign toward a neighbour
    frozen = 0
    far = 0
    for i in range(n):
        for j in range(m):
            p = (i + P) * stride + j + P
            v = phi[i, j]
            ph[p] = v
            up[p] = v > _EPS
            if not blocked[i, j]:
                if v == 0.0:
                    flag[p] = _FROZEN
                    frozen += 1
                else:
                    flag[p] = _FAR
                    far += 1
    for p in range(size):
        if flag[p] != _FAR:
            continue
        borders = False
        dsum = 0.0
        for dim in range(2):
            step = stride if dim == 0 else 1
            ld = 0.0
            for s in (-1, 1):
                q = _nbr(flag, p, s * step, _MASK)
                if q != -1 and ph[p] * ph[q] < 0:
                    borders = True
                    d = h * ph[p] / (ph[p] - ph[q])
                    if ld == 0 or ld > d:
                        ld = d
            if ld > 0:
                dsum += 1 / ld / ld
        if borders:
            dist[p] = -math.sqrt(1 / dsum) if ph[p] < 0 else math.sqrt(1 / dsum)
            flag[p] = _FROZEN
            frozen += 1
            far -= 1
    if frozen == 0:
        raise ValueError("the array phi contains no zero contour (no zero level set)")
    idx2 = 1 / h / h
    hv = np.empty(far)
    hc = np.empty(far, dtype=np.int64)
    where = np.empty(size, dtype=np.int32)
    length = 0
    # the narrow band: far cells next to a frozen one
    for p in range(size):
        if flag[p] != _FAR:
            continue
        for dim in range(2):
            step = stride if dim == 0 else 1
            for s in (-1, 1):
                q = _nbr(flag, p, s * step, _MASK)
                if q != -1 and flag[q] == _FROZEN and flag[p] == _FAR:
                    flag[p] = _NARROW
                    d = _update(flag, dist, up, p, stride, idx2)
                    dist[p] = d
                    hv[length] = abs(d)
                    hc[length] = p
                    length += 1
                    _heap_up(hv, hc, where, length - 1)
    # The march. The cells of the least value are frozen together, then their neighbours
    # updated: every update of one round sees the same frozen cells, so what a round leaves
    # in the band does not depend on the order of its cells, and the order in which a heap
    # hands out cells of equal value does not matter (any heap gives scikit-fmm's numbers).
    batch = np.empty(far, dtype=np.int64)
    while length > 0:
        nb = 0
        value = hv[0]
        while length > 0 and hv[0] == value:
            c = hc[0]
            batch[nb] = c
            nb += 1
            flag[c] = _FROZEN
            length -= 1
            if length > 0:
                hv[0] = hv[length]
                hc[0] = hc[length]
                where[hc[0]] = 0
                _heap_down(hv, hc, where, length, 0)
        for k in range(nb):
            p = batch[k]
            for dim in range(2):
                step = stride if dim == 0 else 1
                for s in (-1, 1):
                    q = _nbr(flag, p, s * step, _FROZEN)
                    if q != -1:
                        f = flag[q]
                        if f == _NARROW:
                            _renew(flag, dist, up, q, stride, idx2, hv, hc, where, length)
                        elif f == _FAR:
                            d = _update(flag, dist, up, q, stride, idx2)
                            if d != 0.0:
                                dist[q] = d
                                flag[q] = _NARROW
                                hv[length] = abs(d)
                                hc[length] = q
                                length += 1
                                _heap_up(hv, hc, where, length - 1)
                    # the point beyond a frozen neighbour, whose second-order stencil
                    # now holds two frozen points
                    q1 = _nbr(flag, p, s * step, _MASK)
                    if q1 != -1 and flag[q1] == _FROZEN:
                        q2 = _nbr(flag, p, 2 * s * step, _FROZEN)
                        if q2 != -1 and flag[q2] == _NARROW:
                            _renew(flag, dist, up, q2, stride, idx2, hv, hc, where, length)
    out = np.empty((n, m))
    for i in range(n):
        for j in range(m):
            p = (i + P) * stride + j + P
            out[i, j] = dist[p] if flag[p] == _FROZEN else np.nan
    return out


@numba.njit(cache=True)
def nearest_reached(free, h):
    """``(ii, jj, dist)`` ``(n, m)``: at every cell the nearest cell where ``free`` (index
    arrays, int32) and the distance [m] to it on cells ``h`` [m] apart, the numbers of
    ``dist, (ii, jj) = ndimage.distance_transform_edt(~free, sampling=h,
    return_indices=True)`` (``free`` must hold at least one cell).

    Maurer's transform in two passes, as scipy orders them: along each column the nearest
    free cell (ties to the lower row; every free cell is its own), then along each row the
    lower envelope of the columns' features (the same removal test, in the same floating
    point operations) and each cell's least-distance feature on it (ties to the lower
    column). A free cell's feature is itself at both passes (no other point is at distance
    0), so a column without an unreached cell skips the first pass and a row without one
    the second."""
    n, m = free.shape
    ii = np.empty((n, m), dtype=np.int32)
    jj = np.empty((n, m), dtype=np.int32)
    dist = np.zeros((n, m))
    for i in range(n):
        for j in range(m):
            ii[i, j] = i
            jj[i, j] = j
    # first pass: per column, the nearest free row (-1: the column has none)
    fi = np.empty((n, m), dtype=np.int64)
    col_has = np.zeros(m, dtype=np.bool_)  # the column holds an unreached cell
    row_has = np.zeros(n, dtype=np.bool_)
    for i in range(n):
        for j in range(m):
            fi[i, j] = i
            if not free[i, j]:
                col_has[j] = True
                row_has[i] = True
    for j in range(m):
        if not col_has[j]:
            continue
        last = -1  # the last free row above
        for i in range(n):
            if free[i, j]:
                last = i
            fi[i, j] = last
        nxt = -1  # the next free row below
        for i in range(n - 1, -1, -1):
            if free[i, j]:
                nxt = i
            elif nxt >= 0 and (fi[i, j] < 0 or nxt - i < i - fi[i, j]):
                fi[i, j] = nxt
    # second pass, on the rows with an unreached cell
    g = np.empty(m, dtype=np.int64)
    for i in range(n):
        if not row_has[i]:
            continue
        row = fi[i]
        top = -1
        for j in range(m):
            if row[j] < 0:
                continue
            tw = float(row[j] - i) * h
            wR = tw * tw
            fd = float(j)
            while top >= 1:
                idx1 = g[top]
                idx2 = g[top - 1]
                f1 = float(idx1)
                a = (f1 - float(idx2)) * h
                b = (fd - f1) * h
                c = a + b
                tu = float(row[idx2] - i) * h
                tv = float(row[idx1] - i) * h
                uR = tu * tu
                vR = tv * tv
                if c * vR - b * uR - a * wR - a * b * c <= 0.0:
                    break
                top -= 1
            top += 1
            g[top] = j
        maxtop = top
        if maxtop < 0:
            continue
        top = 0
        for j in range(m):
            t0 = float(row[g[top]] - i) * h
            t1 = float(g[top] - j) * h
            delta1 = t0 * t0 + t1 * t1
            while top < maxtop:
                t0 = float(row[g[top + 1]] - i) * h
                t1 = float(g[top + 1] - j) * h
                delta2 = t0 * t0 + t1 * t1
                if delta1 <= delta2:
                    break
                delta1 = delta2
                top += 1
            if not free[i, j]:
                ii[i, j] = row[g[top]]
                jj[i, j] = g[top]
                di = float(row[g[top]] - i) * h
                dj = float(g[top] - j) * h
                dist[i, j] = math.sqrt(di * di + dj * dj)
    return ii, jj, dist
