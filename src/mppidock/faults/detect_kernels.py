"""The fault detector's compiled sums (docs/faults.md, "Cost"): the parts of
:meth:`mppidock.faults.detect.ThrusterFaultDetector.diagnose` and ``update`` that need no
BLAS, each giving the numpy formulation's numbers (the same elementwise operations, the
sums in numpy's pairwise order through :mod:`mppidock.npsum`).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from mppidock.npsum import pairwise_sum
from mppidock.vessel.model import rk4_single


@numba.njit(cache=True)
def window_sums(R, F, Dn, Bf, Bw, a2, b2, P, pp, bb, g1, skip, pi, pj):
    """The sums of ``ThrusterFaultDetector.diagnose`` that need no BLAS, compiled: each the
    numpy expression's numbers (the same elementwise operations, summed as
    :func:`mppidock.npsum.np_sum`). ``P`` (4, n) the projections ``R @ b_i / bb_i``, ``pp``
    their squared norms, ``bb`` the columns' squared norms, ``g1`` the reduced fit's gain
    (NaN: none), ``skip`` thrusters not fitted (reduced), ``pi``, ``pj`` the pairs. Returns
    ``(total, ss_mis, v, dev, ss_s, ss_l, miss_v, miss_0, ss_r, miss_r, ss_p, miss_p)``."""
    n = R.shape[0]
    buf = np.empty(3 * n)
    total = residual_total(R, buf)
    for k in range(n):
        for c in range(3):
            e = (R[k, c] - a2 * Bf[k, c]) - b2 * Dn[k, c]
            buf[3 * k + c] = e * e
    ss_mis = 0.0 + pairwise_sum(buf, 0, 3 * n)
    v = np.zeros(4)
    dev = np.zeros(4)
    ss_s = np.zeros(4)
    ss_l = np.zeros(4)
    miss_v = np.zeros(4)
    miss_0 = np.zeros(4)
    ss_r = np.zeros(4)
    miss_r = np.zeros(4)
    pf = np.empty(n)
    tmp = np.empty(n)
    for i in range(4):
        if skip[i]:
            continue
        perp = total - bb[i] * pp[i]
        for k in range(n):
            pf[k] = P[i, k] + F[k, i]
        vi = (0.0 + pairwise_sum(pf, 0, n)) / n
        v[i] = vi
        for k in range(n):
            d = pf[k] - vi
            tmp[k] = d * d
        dev[i] = 0.0 + pairwise_sum(tmp, 0, n)
        ss_s[i] = perp + bb[i] * dev[i]
        for k in range(n):
            tmp[k] = pf[k] * pf[k]
        ss_l[i] = perp + bb[i] * (0.0 + pairwise_sum(tmp, 0, n))
        for k in range(n):
            tmp[k] = abs(vi - F[k, i])
        miss_v[i] = (0.0 + pairwise_sum(tmp, 0, n)) / n
        for k in range(n):
            tmp[k] = abs(F[k, i])
        miss_0[i] = (0.0 + pairwise_sum(tmp, 0, n)) / n
        g = g1[i]
        if g == g:  # not NaN: the reduced hypothesis is fitted
            for k in range(n):
                e = P[i, k] - g * F[k, i]
                tmp[k] = e * e
            ss_r[i] = perp + bb[i] * (0.0 + pairwise_sum(tmp, 0, n))
            for k in range(n):
                tmp[k] = abs(g * F[k, i])
            miss_r[i] = (0.0 + pairwise_sum(tmp, 0, n)) / n
    ss_p, miss_p = pair_sums(R, F, Bw, pi, pj, buf, tmp)
    return total, ss_mis, v, dev, ss_s, ss_l, miss_v, miss_0, ss_r, miss_r, ss_p, miss_p


@numba.njit(cache=True)
def residual_total(R, buf):
    """``float((R * R).sum())`` of ``R`` (n, 3) (``buf`` (3 n,) scratch)."""
    n = R.shape[0]
    for k in range(n):
        for c in range(3):
            buf[3 * k + c] = R[k, c] * R[k, c]
    return 0.0 + pairwise_sum(buf, 0, 3 * n)


@numba.njit(cache=True)
def max_norm(R) -> float:
    """``float(np.max(np.linalg.norm(R, axis=1)))`` of ``R`` (n, 3), n >= 1: each row's
    three squares summed in order (from numpy's 0.0, which adds nothing to a square) and
    rooted, the largest."""
    best = -np.inf
    for k in range(R.shape[0]):
        r = math.sqrt((R[k, 0] * R[k, 0] + R[k, 1] * R[k, 1]) + R[k, 2] * R[k, 2])
        if r > best or r != r:
            best = r
            if r != r:
                break
    return best


@numba.njit(cache=True)
def pair_sums(R, F, Bw, pi, pj, buf, tmp):
    """The pair hypotheses' ``(ss_p, miss_p)``: what ``-(f_i b_i + f_j b_j)`` leaves of
    ``R`` and the thrust it says is missing per tick (numpy's numbers)."""
    n = R.shape[0]
    m = pi.shape[0]
    ss_p = np.zeros(m)
    miss_p = np.zeros(m)
    for q in range(m):
        i, j = pi[q], pj[q]
        for k in range(n):
            for c in range(3):
                e = R[k, c] - -(F[k, i] * Bw[c, i] + F[k, j] * Bw[c, j])
                buf[3 * k + c] = e * e
        ss_p[q] = 0.0 + pairwise_sum(buf, 0, 3 * n)
        for k in range(n):
            tmp[k] = abs(F[k, i]) + abs(F[k, j])
        miss_p[q] = (0.0 + pairwise_sum(tmp, 0, n)) / n
    return ss_p, miss_p


@numba.njit(cache=True)
def unexplainable(R, F, Bw, bb, skip, pi, pj, explained):
    """True when no fault hypothesis of :meth:`ThrusterFaultDetector.diagnose` can explain
    ``explained`` of the window's residual energy (so none qualifies, whatever the
    ranking): a thruster's hypotheses leave at least the residual off its column, ``total
    - bb_i |proj_i|^2`` (each adds a non-negative sum to it), here ``|proj_i|^2`` summed
    in any order and held ``1e-6`` below the share (rounding is ~1e-15 of it); a pair's
    share exactly as diagnose computes it. False for a zero or non-finite residual."""
    n = R.shape[0]
    buf = np.empty(3 * n)
    tmp = np.empty(n)
    total = residual_total(R, buf)
    if not (total > 1e-12) or not np.isfinite(total):
        return False
    for i in range(4):
        if skip[i]:
            continue
        s = 0.0
        for k in range(n):
            d = (R[k, 0] * Bw[0, i] + R[k, 1] * Bw[1, i] + R[k, 2] * Bw[2, i]) / bb[i]
            s += d * d
        if not (bb[i] * s / total < explained - 1e-6):
            return False
    ss_p, _ = pair_sums(R, F, Bw, pi, pj, buf, tmp)
    for q in range(ss_p.shape[0]):
        if not (1.0 - ss_p[q] / total < explained):
            return False
    return True


@numba.njit(cache=True, error_model="numpy")
def predict_and_gain(x0, f, p, ref, dt, unit):
    """The tick's prediction ``rk4_single(x0, f, p, ref, dt, 4)`` (6,) and the input gain
    ``G`` (3, 3) of :meth:`ThrusterFaultDetector._body_force`: column ``j`` the velocity
    change of the same step with ``f + unit[:, j]``; the same calls as one by one."""
    pred = rk4_single(x0, f, p, ref, dt, 4)
    G = np.empty((3, 3))
    fj = np.empty(f.shape[0])
    for j in range(3):
        for i in range(f.shape[0]):
            fj[i] = f[i] + unit[i, j]
        x1 = rk4_single(x0, fj, p, ref, dt, 4)
        for c in range(3):
            G[c, j] = x1[3 + c] - pred[3 + c]
    return pred, G


@numba.njit(cache=True)
def signature(F, Bw, thr, par, mode):
    """``sum_i outer(along_i, Bw[:, i])`` over the thrusters ``thr`` (starting from zeros,
    one thruster after the other, as ``np.zeros`` and ``+= np.outer`` add them), ``along_i``
    ``par - f_i`` (``mode`` 0), ``(par - 1) f_i`` (1) or ``-f_i`` (2)."""
    n = F.shape[0]
    sig = np.zeros((n, 3))
    for q in range(thr.shape[0]):
        i = thr[q]
        for k in range(n):
            if mode == 0:
                along = par - F[k, i]
            elif mode == 1:
                along = (par - 1.0) * F[k, i]
            else:
                along = -F[k, i]
            for c in range(3):
                sig[k, c] += along * Bw[c, i]
    return sig
