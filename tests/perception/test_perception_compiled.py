"""The compiled scan-quality and line helpers give the numpy formulas' results exactly."""

import math

import numpy as np
import pytest

from mppidock.perception.lines import _largest_run
from mppidock.perception.quality import estimate_dropout, isolated, local_residuals


def _ranges(rng, n=600):
    r = 10.0 + np.cumsum(rng.normal(0.0, 0.05, n)) + rng.normal(0.0, 0.1, n)
    r[rng.random(n) < 0.3] = np.inf
    r[rng.random(n) < 0.05] = np.nan
    r[rng.random(n) < 0.03] = rng.uniform(0.0, 5.0)
    return r


def _local_residuals_np(r):
    out = np.full(r.shape[0], np.nan)
    f = np.flatnonzero(np.isfinite(r))
    if f.size < 3:
        return out
    ia, ib, ic = f[:-2], f[1:-1], f[2:]
    da, dc = ib - ia, ic - ib
    ok = (da <= 3) & (dc <= 3)
    da, dc = da[ok].astype(float), dc[ok].astype(float)
    interp = (dc * r[ia[ok]] + da * r[ic[ok]]) / (da + dc)
    norm = np.sqrt(1.5 / (1.0 + (da * da + dc * dc) / (da + dc) ** 2))
    out[ib[ok]] = np.abs(r[ib[ok]] - interp) * norm
    return out


def _isolated_np(r, sigma, reach=2):
    fin = np.isfinite(r)
    tol = 0.3 + 4.0 * (sigma if math.isfinite(sigma) else 0.0)
    near = np.zeros(r.shape[0], dtype=bool)
    with np.errstate(invalid="ignore"):
        for k in range(1, reach + 1):
            d = np.abs(r[k:] - r[:-k]) <= tol
            near[k:] |= d
            near[:-k] |= d
    return fin & ~near


def _dropout_np(r, sigma, min_samples):
    tol = 1.0 + 4.0 * (sigma if math.isfinite(sigma) else 0.0)
    n = miss = 0
    for i in range(r.shape[0]):
        for k in range(2, 5):
            if i + k >= r.shape[0] or not (np.isfinite(r[i]) and np.isfinite(r[i + k])):
                continue
            if abs(r[i] - r[i + k]) < tol:
                mid = r[i + 1:i + k]
                n += int(np.sum(~np.isnan(mid)))
                miss += int(np.sum(np.isinf(mid)))
    return 0.0 if n < min_samples else miss / n


@pytest.mark.parametrize("seed", range(4))
def test_scan_quality_helpers_match_numpy(seed):
    rng = np.random.default_rng(seed)
    r = _ranges(rng)
    np.testing.assert_array_equal(local_residuals(r), _local_residuals_np(r))
    for sigma in (0.1, float("nan")):
        np.testing.assert_array_equal(isolated(r, sigma), _isolated_np(r, sigma))
        assert estimate_dropout(r, sigma, 15) == _dropout_np(r, sigma, 15)
    assert local_residuals(np.full(5, np.inf)).shape == (5,)
    assert not isolated(np.full(5, np.nan), 0.1).any()


def test_largest_run_is_the_first_longest():
    t = np.array([5.0, 0.0, 0.5, 9.0, 1.0, 5.4, 5.8, 20.0])
    # runs (gap 0.6): {0, 0.5, 1.0} and {5.0, 5.4, 5.8} (equally long: the first), 9, 20
    np.testing.assert_array_equal(np.sort(t[_largest_run(t, 0.6)]), [0.0, 0.5, 1.0])
    assert _largest_run(np.zeros(0), 0.6).size == 0
