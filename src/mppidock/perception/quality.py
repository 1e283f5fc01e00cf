"""What one scan says about the sensor: its range noise and its rate of missing returns.

Both are measured on the scan itself, so a detector configured for the paper's sensor
(``PerceptionConfig.range_sigma`` = 0.1 m) keeps working on a noisier or lossier one, and a
wrong ``noise_sigma`` in the configuration does not matter (docs/perception.md, "Noise and
missing returns").

Noise
    Each return ``r_i`` is compared with the line through the returns of its nearest
    neighbouring beams on either side (at most 3 beams away: missing returns are skipped),
    in range space (beams 0.1 deg apart: a wall's range profile is straight to well below a
    millimetre over a few beams). For two adjacent neighbours the residual
    ``e_i = r_i - (r_{i-1} + r_{i+1}) / 2`` of independent noise of sigma has standard
    deviation ``sigma sqrt(3 / 2)`` (others are scaled to it). A first estimate from the
    median of ``|e|`` (0.6745 sd for a Gaussian), then twice the RMS of the residuals within
    3 sd of it (corrected for the truncation), leave out the triplets that straddle a corner,
    an edge or a spray return.
Dropout
    A beam between two returns of one surface (at most 4 beams apart, their ranges within
    1 m + 4 sigma of each other) would have returned too; the fraction of such beams that
    have no return (``inf``) is the scan's dropout rate.
"""

from __future__ import annotations

import dataclasses
import math

import numba
import numpy as np

from mppidock.perception import npblas
from mppidock.perception.config import PerceptionConfig

# median |N(0, 1)| (Gaussian MAD constant)
_MAD = 0.6744897501960817
# a local fit may skip up to this many beams without a return on either side (dropout)
_MAX_STEP = 3
# RMS of a standard normal truncated to [-3, 3]
_TRUNC3 = 0.9865783925581086
# fields scaled with the measured noise (each a range tolerance written for range_sigma)
# (a noisy wall's seen extent, its ends and its offset spread with the noise too)
SCALED_FIELDS = ("ransac_threshold", "score_range_tol", "intrude_tol", "open_face_band",
                 "corner_exclusion", "length_tol", "corner_tol", "width_tol")


def local_residuals(ranges: np.ndarray) -> np.ndarray:
    """``(N,)`` absolute residual of each return against the line through its neighbours'
    returns, scaled to the three-consecutive-beams case (sd ``sigma sqrt(3/2)``); NaN where a
    beam has no return or no neighbouring return within 3 beams on either side."""
    return _local_residuals(np.ascontiguousarray(ranges, dtype=float), _MAX_STEP)


@numba.njit(cache=True)
def _local_residuals(r, max_step):  # pragma: no cover - compiled
    out = np.full(r.shape[0], np.nan)
    # consecutive returns (a, b, c), each neighbour at most max_step beams away
    ia = -1
    ib = -1
    for ic in range(r.shape[0]):
        if not math.isfinite(r[ic]):
            continue
        if ia >= 0 and ib - ia <= max_step and ic - ib <= max_step:
            da = float(ib - ia)
            dc = float(ic - ib)
            # interpolated from the neighbours (beams missing between them are skipped); the
            # residual of independent noise has variance sigma^2 (1 + (da^2 + dc^2) /
            # (da + dc)^2), scaled here to that of the three-consecutive-beams case (3/2)
            interp = (dc * r[ia] + da * r[ic]) / (da + dc)
            s = da + dc
            norm = math.sqrt(1.5 / (1.0 + (da * da + dc * dc) / (s * s)))
            out[ib] = abs(r[ib] - interp) * norm
        ia, ib = ib, ic
    return out


@numba.njit(cache=True)
def _sigma(fns, e, min_samples, mad, trunc3):  # pragma: no cover - compiled
    """:func:`sigma_from_residuals` compiled: numba's median is numpy's (the middle value,
    or the mean of the two middle values), ``inl @ inl`` numpy's product."""
    n = 0
    for i in range(e.shape[0]):
        if math.isfinite(e[i]):
            n += 1
    if n < min_samples:
        return np.nan, n
    f = np.empty(n)
    n = 0
    for i in range(e.shape[0]):
        if math.isfinite(e[i]):
            f[n] = e[i]
            n += 1
    s = np.median(f) / mad
    buf = np.empty(n)
    for _ in range(2):
        k = 0
        for i in range(n):
            if f[i] <= 3.0 * s:
                buf[k] = f[i]
                k += 1
        if k < min_samples or s <= 0.0:
            break
        s = math.sqrt(npblas.dot(fns, k, buf, 0, 1, buf, 0, 1) / k) / trunc3
    return s / math.sqrt(1.5), n


def sigma_from_residuals(e: np.ndarray, min_samples: int = 50) -> tuple[float, int]:
    """Range-noise sigma [m] from :func:`local_residuals` values (NaN ignored) and how many
    were used (``nan`` when fewer than ``min_samples``)."""
    e = np.asarray(e, dtype=float)
    if npblas.AVAILABLE and e.ndim == 1:
        s, n = _sigma(npblas.FNS, np.ascontiguousarray(e), int(min_samples), _MAD, _TRUNC3)
        return float(s), int(n)
    e = e[np.isfinite(e)]
    n = int(e.size)
    if n < min_samples:
        return float("nan"), n
    s = float(np.median(e)) / _MAD  # sd of e from its median
    # a spray return or an edge spoils three residuals with errors of metres: the median is
    # still pulled up by them; two passes of the RMS of the residuals within 3 sd (divided
    # by the RMS of a standard normal truncated at 3, 0.9866) take them out
    for _ in range(2):
        inl = e[e <= 3.0 * s]
        if inl.size < min_samples or s <= 0.0:
            break
        s = math.sqrt(float(inl @ inl) / inl.size) / _TRUNC3
    return s / math.sqrt(1.5), n


def estimate_noise(ranges: np.ndarray, min_samples: int = 50) -> tuple[float, int]:
    """Range-noise sigma [m] of a scan's ``(N,)`` ranges and the number of local fits used
    (``nan`` when fewer than ``min_samples``)."""
    return sigma_from_residuals(local_residuals(ranges), min_samples)


def estimate_dropout(ranges: np.ndarray, sigma: float, min_samples: int = 50) -> float:
    """Fraction of beams with no return (``inf``) between two returns of one surface
    (``0`` when fewer than ``min_samples`` such beams).

    Two returns ``k`` beams apart (``k`` = 2 to ``_MAX_STEP + 1``) whose ranges are within
    1 m + 4 sigma of each other are taken as one surface; each of the ``k - 1`` beams between
    them would have returned from it (or from something nearer) and is a sample: missing or
    not (a NaN beam, unknown, is none). Every beam drops out independently, so each offset's
    samples are unbiased, and together they give several times the samples of the adjacent
    triplets alone (a far berth at 50 % dropout shows ~40 returns)."""
    r = np.ascontiguousarray(ranges, dtype=float)
    if r.shape[0] < 3:
        return 0.0
    s = sigma if math.isfinite(sigma) else 0.0
    n, miss = _dropout_counts(r, 1.0 + 4.0 * s, _MAX_STEP + 1)
    if n < min_samples:
        return 0.0
    return float(miss / n)


@numba.njit(cache=True)
def _dropout_counts(r, tol, max_k):  # pragma: no cover - compiled
    """(samples, missing) of :func:`estimate_dropout`: for every pair of returns ``k`` = 2 ..
    ``max_k`` beams apart within ``tol`` of each other, the beams between them that are not
    NaN, and of those the ones without a return (``inf``)."""
    n = 0
    miss = 0
    for k in range(2, max_k + 1):
        for i in range(r.shape[0] - k):
            a = r[i]
            c = r[i + k]
            if not (math.isfinite(a) and math.isfinite(c)) or not abs(a - c) < tol:
                continue
            for b in range(i + 1, i + k):
                v = r[b]
                if math.isnan(v):
                    continue
                n += 1
                if math.isinf(v):
                    miss += 1
    return n, miss


def isolated(ranges: np.ndarray, sigma: float, reach: int = 2) -> np.ndarray:
    """``(N,)`` mask of returns with no return of a similar range (within ``0.3 m + 4
    sigma``) on any beam up to ``reach`` beams away on either side: a surface returns on
    neighbouring beams, a spray droplet alone."""
    tol = 0.3 + 4.0 * (sigma if math.isfinite(sigma) else 0.0)
    return _isolated(np.ascontiguousarray(ranges, dtype=float), tol, int(reach))


@numba.njit(cache=True)
def _isolated(r, tol, reach):  # pragma: no cover - compiled
    n = r.shape[0]
    out = np.zeros(n, dtype=np.bool_)
    for i in range(n):
        if not math.isfinite(r[i]):
            continue
        alone = True
        for k in range(max(0, i - reach), min(n, i + reach + 1)):
            if k != i and abs(r[k] - r[i]) <= tol:
                alone = False
                break
        out[i] = alone
    return out


def adapted(config: PerceptionConfig, sigma: float) -> tuple[PerceptionConfig, float]:
    """``config`` with its range tolerances scaled to the measured noise ``sigma`` [m], and
    the scale (1 while ``sigma`` is unknown or within ``noise_adapt_ratio`` of
    ``range_sigma``: the tolerances stay as configured)."""
    if not math.isfinite(sigma) or sigma <= config.noise_adapt_ratio * config.range_sigma:
        return config, 1.0
    k = sigma / config.range_sigma
    return dataclasses.replace(config, **{f: getattr(config, f) * k
                                          for f in SCALED_FIELDS}), k


__all__ = ["local_residuals", "sigma_from_residuals", "estimate_noise", "estimate_dropout",
           "isolated", "adapted", "SCALED_FIELDS"]
