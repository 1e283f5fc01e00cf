"""The compiled scan-quality and line helpers give the numpy formulas' results exactly."""

import math

import numpy as np
import pytest

from mppidock.perception.line_kernels import _largest_run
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


def _candidate_groups_np(points, labels, limit, max_candidates):
    """candidate_groups' merge as it was written in numpy (the reference)."""
    from mppidock.perception.segmentation import _AXES

    ids = np.unique(labels[labels >= 0])
    proj = points @ _AXES.T
    members = [np.flatnonzero(labels == k) for k in ids]
    lo = np.array([proj[m].min(axis=0) for m in members])
    hi = np.array([proj[m].max(axis=0) for m in members])
    size = np.array([m.size for m in members])
    center = 0.5 * (lo[:, [0, 2]] + hi[:, [0, 2]])
    used = np.max(hi - lo, axis=1) > limit
    noise = np.flatnonzero(labels < 0)
    groups = []
    for seed in np.argsort(-size, kind="stable"):
        if used[seed]:
            continue
        used[seed] = True
        glo, ghi = lo[seed].copy(), hi[seed].copy()
        chosen = [seed]
        for k in np.argsort(np.hypot(*(center - center[seed]).T), kind="stable"):
            if used[k]:
                continue
            nlo, nhi = np.minimum(glo, lo[k]), np.maximum(ghi, hi[k])
            if np.max(nhi - nlo) <= limit:
                glo, ghi = nlo, nhi
                chosen.append(k)
                used[k] = True
        idx = np.concatenate([members[k] for k in chosen])
        pn = proj[noise]
        fits = np.all((np.maximum(ghi, pn) - np.minimum(glo, pn)) <= limit, axis=1)
        groups.append(np.sort(np.concatenate([idx, noise[fits]])))
        if len(groups) >= max_candidates:
            break
    return groups


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_candidate_groups_merge_as_the_numpy_loop(seed):
    from mppidock.config import DockConfig
    from mppidock.perception.config import PerceptionConfig
    from mppidock.perception.segmentation import candidate_groups, dock_diameter

    rng = np.random.default_rng(seed)
    # clusters of random sizes scattered over 40 m, labels not contiguous, some noise
    centers = rng.uniform(-20.0, 20.0, (25, 2))
    sizes = rng.integers(3, 60, 25)
    points = np.vstack([c + rng.normal(0.0, rng.uniform(0.2, 3.0), (n, 2))
                        for c, n in zip(centers, sizes, strict=True)])
    labels = np.repeat(rng.permutation(40)[:25] * 2, sizes)
    labels[rng.random(labels.size) < 0.1] = -1
    dock, cfg = DockConfig(), PerceptionConfig(max_candidates=10)
    limit = dock_diameter(dock) + cfg.merge_margin
    over = []
    got = candidate_groups(points, labels, dock, cfg, over)
    want = _candidate_groups_np(points, labels, limit, cfg.max_candidates)
    assert len(got) == len(want) and len(got) > 2
    assert all(np.array_equal(a, b) for a, b in zip(got, want, strict=True))
    assert over and all(np.array_equal(o, np.flatnonzero(labels == labels[o[0]])) for o in over)


def test_line_fit_helpers_match_numpy():
    """tls_fit's centring (a running sum down each column, as numpy reduces a (K, 2) array
    over its rows), the corner solve and the corner clearing give numpy's numbers."""
    from mppidock.perception.line_kernels import _centred, _corner_clear
    from mppidock.perception.lines import _solve

    rng = np.random.default_rng(4)
    for k in list(range(1, 300)) + [1000, 4096, 9000]:
        p = rng.normal(size=(k, 2)) * 20.0 + rng.normal(size=2) * 100.0
        p = p[rng.permutation(k)]  # a gathered copy, as the fits take them
        mean, q = _centred(p)
        want = np.add.reduce(p, axis=0) / k
        assert np.array_equal(mean, want) and np.array_equal(q, p - want)
    for _ in range(200):
        a = rng.normal(size=(2, 2))
        b = rng.normal(size=2)
        assert np.array_equal(_solve(a, b), np.linalg.solve(a, b))
        pts = rng.normal(size=(50, 2))
        x = rng.normal(size=2) * 0.5
        inside = np.ones((50, 3), dtype=bool)
        _corner_clear(pts, float(x[0]), float(x[1]), 0.7, inside, 0, 2)
        near = np.hypot(*(pts - x).T) < 0.7
        assert np.array_equal(inside[:, 0], ~near) and np.array_equal(inside[:, 2], ~near)
        assert inside[:, 1].all()


def test_line_extraction_helpers_match_numpy():
    """extract_lines' inlier band, spent-point removal and segment ends / spread give
    numpy's numbers."""
    from mppidock.perception.line_kernels import _drop, _segment, _within

    rng = np.random.default_rng(5)
    for n in list(range(1, 200)) + [700, 3000]:
        x = rng.normal(size=n)
        d = float(rng.normal()) * 0.1
        assert np.array_equal(_within(x, d, 0.25), np.flatnonzero(np.abs(x - d) < 0.25))
        pool = np.sort(rng.choice(5 * n, n, replace=False)).astype(np.int64)
        idx = rng.choice(n, rng.integers(0, n + 1), replace=False)
        keep = np.ones(n, dtype=bool)
        keep[idx] = False
        assert np.array_equal(_drop(pool, idx), pool[keep])
        tt = rng.normal(size=n) * 3.0 + rng.normal() * 50.0
        db, nb = float(rng.normal() * 20.0), rng.normal(size=2)
        direction = np.array([-nb[1], nb[0]])
        foot = db * nb
        ends, spread = _segment(tt, float(foot[0]), float(foot[1]), float(direction[0]),
                                float(direction[1]))
        assert np.array_equal(ends, np.array([foot + tt.min() * direction,
                                              foot + tt.max() * direction]))
        assert spread == float(np.sum((tt - tt.mean()) ** 2))


def test_numpy_blas_products_from_compiled_code():
    """The compiled calls of numpy's BLAS (npblas) give numpy's ``@`` to the last bit,
    a single row included; where they would not, AVAILABLE is False and numpy stays."""
    from mppidock.perception import npblas

    if not npblas.AVAILABLE:
        pytest.skip("numpy's OpenBLAS not found: the line fits keep their numpy code")
    rng = np.random.default_rng(6)
    for k in list(range(1, 40)) + [257, 1000]:
        q = rng.normal(size=(k, 2)) * rng.uniform(0.1, 50.0)
        v = rng.normal(size=2)
        assert np.array_equal(npblas.matvec2(npblas.FNS, q, v), q @ v)
        assert npblas.dot(npblas.FNS, k, q, 0, 2, q, 1, 2) == q[:, 0] @ q[:, 1]
        assert npblas.dot(npblas.FNS, 2, v, 0, 1, q, 0, 1) == v @ q[0]


def _walls(rng, n_walls=3):
    pts = []
    for w in range(n_walls):
        k = int(rng.integers(2, 200))
        t = np.sort(rng.uniform(-3.0, 3.0, k))
        a = rng.uniform(0.0, math.pi)
        pts.append(np.column_stack([10.0 + w + t * math.cos(a), -3.0 + w + t * math.sin(a)])
                   + rng.normal(0.0, 0.05, (k, 2)))
    return np.vstack(pts)


def test_compiled_line_fits_match_the_numpy_fits(monkeypatch):
    """tls_fit, a line through points and the whole extraction (its RANSAC rounds compiled
    with numpy's BLAS products) give every number of the numpy code."""
    from mppidock.perception import lines as L
    from mppidock.perception.config import PerceptionConfig

    if not L._COMPILED:
        pytest.skip("numpy's OpenBLAS not found: only the numpy code runs")
    cfg = PerceptionConfig()
    rng = np.random.default_rng(7)
    fields = ("normal", "offset", "ends", "count", "sigma", "index", "spread")
    for _ in range(60):
        p = _walls(rng)
        got = (L.tls_fit(p), L._make_line(p, np.arange(len(p)), np.zeros(2)),
               L.extract_lines(p, np.zeros(2), cfg, np.random.default_rng(5)))
        monkeypatch.setattr(L, "_COMPILED", False)
        want = (L.tls_fit(p), L._make_line(p, np.arange(len(p)), np.zeros(2)),
                L.extract_lines(p, np.zeros(2), cfg, np.random.default_rng(5)))
        monkeypatch.setattr(L, "_COMPILED", True)
        assert np.array_equal(got[0][0], want[0][0]) and got[0][1:] == want[0][1:]
        assert len(got[2]) == len(want[2]) and len(got[2]) > 0
        for a, b in [(got[1], want[1])] + list(zip(got[2], want[2], strict=True)):
            assert all(np.array_equal(getattr(a, f), getattr(b, f)) for f in fields)


def test_seeded_rng_draws_as_a_fresh_generator():
    """The detection's kept generators start where default_rng(seed) starts, every time."""
    from mppidock.perception.lines import seeded_rng

    for seed in (0, 1, 7):
        want = np.random.default_rng(seed).random((2, 30))
        for _ in range(3):
            rng = seeded_rng(seed)
            assert np.array_equal(rng.random((2, 30)), want)
            rng.random(5)  # left part-used: the next call starts over


def test_voxel_grid_compiled_matches_numpy():
    """The compiled voxel grid numbers voxels, counts and averages as np.unique /
    np.bincount do."""
    from mppidock.perception import segmentation as S

    rng = np.random.default_rng(8)
    for m in list(range(1, 40)) + [500, 3000]:
        p = rng.normal(size=(m, 2)) * rng.uniform(0.1, 30.0) + rng.normal(size=2) * 80.0
        got = S._voxel_grid(np.ascontiguousarray(p), 0.2)
        ij = np.floor(p / 0.2).astype(np.int64)
        ij -= ij.min(axis=0)
        key = ij[:, 0] * (int(ij[:, 1].max()) + 1) + ij[:, 1]
        _, inverse, counts = np.unique(key, return_inverse=True, return_counts=True)
        inverse = inverse.reshape(-1)
        cent = np.column_stack([np.bincount(inverse, weights=p[:, 0]) / counts,
                                np.bincount(inverse, weights=p[:, 1]) / counts])
        assert np.array_equal(got[0], cent) and np.array_equal(got[1], counts)
        assert np.array_equal(got[2], inverse)


def test_noise_sigma_compiled_matches_numpy(monkeypatch):
    """The compiled noise estimate (median, then two trimmed RMS passes) gives numpy's."""
    from mppidock.perception import npblas, quality

    if not npblas.AVAILABLE:
        pytest.skip("numpy's OpenBLAS not found: only the numpy code runs")
    rng = np.random.default_rng(9)
    cases = [local_residuals(_ranges(rng, n)) for n in (10, 60, 61, 300, 600, 3600)]
    cases += [np.abs(rng.normal(size=n)) * 0.1 for n in (49, 50, 51, 52, 1000)]
    for e in cases:
        got = quality.sigma_from_residuals(e, 50)
        monkeypatch.setattr(npblas, "AVAILABLE", False)
        want = quality.sigma_from_residuals(e, 50)
        monkeypatch.setattr(npblas, "AVAILABLE", True)
        assert got[1] == want[1] and (got[0] == want[0] or (math.isnan(got[0])
                                                            and math.isnan(want[0])))
