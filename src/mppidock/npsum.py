"""numpy's float64 sums reproduced in compiled code, to the last bit.

``np.add.reduce`` of a contiguous float64 run (``a.sum()``, the sum inside ``a.mean()``) is
a *pairwise* summation (numpy's ``pairwise_sum`` in ``loops_utils.h.src``): a run of at
most 128 numbers is summed with eight interleaved partial sums joined as a tree (fewer than
8 one by one), a longer run is split in two at a multiple of 8 and the halves' sums added;
the reduction starts from the identity ``+0.0``. A plain loop rounds differently, so the
compiled perception fits (docs/perception.md) and the fault detector's diagnosis
(docs/faults.md, "Cost") sum through these functions to keep numpy's numbers.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True)
def block_sum(a, lo, n):  # pragma: no cover - compiled
    """numpy's pairwise-sum leaf over ``a[lo:lo + n]`` (``n <= 128``): below 8 one running
    sum, else 8 accumulators combined as a tree, then the remainder."""
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[lo + i]
        return res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = 8
    while i < n - n % 8:
        r0 += a[lo + i]
        r1 += a[lo + i + 1]
        r2 += a[lo + i + 2]
        r3 += a[lo + i + 3]
        r4 += a[lo + i + 4]
        r5 += a[lo + i + 5]
        r6 += a[lo + i + 6]
        r7 += a[lo + i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@numba.njit(cache=True)
def pairwise_sum(a, lo, n):  # pragma: no cover - compiled
    """The pairwise sum of the contiguous ``a[lo:lo + n]`` as numpy forms it (leaves of at
    most 128, :func:`block_sum`; a longer run split in halves at a multiple of 8 and the
    halves' sums added), without the reduction's ``+0.0`` start (:func:`np_sum` adds it).
    The recursion is walked on an explicit stack (a compiled recursive function does not
    cache)."""
    if n <= 128:
        return block_sum(a, lo, n)
    s_lo = np.empty(128, dtype=np.int64)
    s_n = np.empty(128, dtype=np.int64)
    s_join = np.empty(128, dtype=np.bool_)
    res = np.empty(128)
    sp = 1
    s_lo[0], s_n[0], s_join[0] = lo, n, False
    rp = 0
    while sp > 0:
        sp -= 1
        at, m, join = s_lo[sp], s_n[sp], s_join[sp]
        if join:  # both halves summed: left, right on top
            res[rp - 2] = res[rp - 2] + res[rp - 1]
            rp -= 1
        elif m <= 128:
            res[rp] = block_sum(a, at, m)
            rp += 1
        else:
            n2 = m // 2
            n2 -= n2 % 8
            # popped in the order: left half, right half, then the join
            s_lo[sp], s_n[sp], s_join[sp] = at, m, True
            s_lo[sp + 1], s_n[sp + 1], s_join[sp + 1] = at + n2, m - n2, False
            s_lo[sp + 2], s_n[sp + 2], s_join[sp + 2] = at, n2, False
            sp += 3
    return res[0]


@numba.njit(cache=True)
def np_sum(a) -> float:  # pragma: no cover - compiled
    """``float(a.sum())`` of a contiguous 1-D float64 array ``a``, the same number: numpy's
    reduction starts from its identity ``+0.0`` and adds the pairwise sum."""
    return 0.0 + pairwise_sum(a, 0, a.shape[0])
