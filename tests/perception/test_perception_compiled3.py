"""The compiled paths of the third speed round give the numpy paths' results exactly: a
reading's score in one call (``uscore._score_counts``, the beams cast by
``world.rays.ray_segment_from``) and the scan's returns (``segmentation.scan_points``)."""

from types import SimpleNamespace

import numpy as np
import pytest
from _perception_helpers import view

from mppidock.config import DockConfig
from mppidock.perception import PerceptionConfig, npblas
from mppidock.perception.detector import prepare_scan
from mppidock.perception.uscore import Hypothesis, score_hypothesis

FIELDS = ("n_pred", "support", "contra", "intruders", "blocked", "score", "seen_through")


def _scored(ctx, dock, cfg, center, theta, stride, dropout, trig):
    h = Hypothesis(center=np.asarray(center, float), theta=float(theta), roles=(),
                   kind="pose", covariance=np.zeros((3, 3)))
    score_hypothesis(h, ctx.pts.origin, ctx.pts.psi, ctx.angles[::stride],
                     ctx.ranges[::stride], ctx.returns[::stride], dock, cfg, ctx.max_range,
                     stride, dropout, trig)
    return h


def test_compiled_score_matches_numpy(monkeypatch):
    if not npblas.AVAILABLE:
        pytest.skip("numpy's OpenBLAS not found: only the numpy code runs")
    dock = DockConfig()
    rng = np.random.default_rng(4)
    # a weight of 2.5 puts halves into the blocked returns' round (to even)
    configs = (PerceptionConfig(), PerceptionConfig(score_block_weight=2.5))
    n = 0
    for local in ((-9.0, 0.5), (-4.0, 3.0), (1.0, 0.2), (6.0, -7.0)):
        ctx = prepare_scan(view(dock, local, sigma=0.1, seed=n), configs[0])
        for _ in range(30):
            center = dock.pose[:2] + rng.normal(0.0, 0.6, 2)
            theta = dock.yaw + rng.choice([0.0, np.pi / 2, np.pi]) + rng.normal(0.0, 0.1)
            stride = int(rng.integers(1, 3))
            dropout = float(rng.choice([0.0, 0.3]))
            cfg = configs[n % 2]
            trig_a = np.full((3, ctx.angles[::stride].shape[0]), np.nan) if n % 3 else None
            trig_b = None if trig_a is None else trig_a.copy()
            got = _scored(ctx, dock, cfg, center, theta, stride, dropout, trig_a)
            monkeypatch.setattr(npblas, "AVAILABLE", False)
            want = _scored(ctx, dock, cfg, center, theta, stride, dropout, trig_b)
            monkeypatch.setattr(npblas, "AVAILABLE", True)
            for f in FIELDS:
                assert getattr(got, f) == getattr(want, f) and \
                    type(getattr(got, f)) is type(getattr(want, f)), f
            for f in ("wall_support", "wall_through"):
                a, b = getattr(got, f), getattr(want, f)
                assert a.dtype == b.dtype and np.array_equal(a, b), f
            if trig_a is not None:
                assert np.array_equal(trig_a, trig_b, equal_nan=True)
            n += 1


def test_compiled_scan_points_match_numpy(monkeypatch):
    from mppidock.perception import segmentation

    rng = np.random.default_rng(5)
    cfg = PerceptionConfig()
    for n in (0, 1, 7, 360, 3600):
        r = rng.uniform(-1.0, 70.0, n)
        for bad, p in ((np.inf, 0.2), (np.nan, 0.1), (-np.inf, 0.02), (0.0, 0.02)):
            r[rng.random(n) < p] = bad
        a = np.sort(rng.uniform(-np.pi, np.pi, n))
        a[rng.random(n) < 0.02] = np.nan
        a[rng.random(n) < 0.01] = np.inf
        for max_range in (np.inf, 30.0):
            scan = SimpleNamespace(ranges=r, angles=a, pose=np.array([3.0, -2.0, 0.7]),
                                   stamp=0.0, max_range=max_range)
            got = segmentation.scan_points(scan, cfg)
            monkeypatch.setattr(segmentation, "_COMPILED", False)
            want = segmentation.scan_points(scan, cfg)
            monkeypatch.setattr(segmentation, "_COMPILED", True)
            for f in ("world", "vessel", "beam", "ranges", "origin"):
                x, y = getattr(got, f), getattr(want, f)
                assert x.dtype == y.dtype and x.shape == y.shape, f
                assert np.array_equal(x, y, equal_nan=True), f
            assert got.psi == want.psi


def _sanitize_np(cov):
    """The tracker's covariance clean-up as numpy arrays (its former code)."""
    from mppidock.perception import modes

    c = np.array(cov, dtype=float)
    if not np.all(np.isfinite(c)):
        c = np.where(np.isfinite(c), c, 0.0)
        bad = ~np.isfinite(np.diag(np.asarray(cov, float)))
        c[np.diag_indices(3)] = np.where(bad, modes._VAR_CAP, np.diag(c))
    c = 0.5 * (c + c.T)
    c[np.diag_indices(3)] = np.clip(np.diag(c), modes._VAR_FLOOR, modes._VAR_CAP)
    if modes._clearly_positive(c):
        return c
    w, v = np.linalg.eigh(c)
    if w.min() <= 0:
        c = (v * np.maximum(w, 1e-12)) @ v.T
    return c


def test_sanitize_on_python_floats_matches_numpy():
    from mppidock.perception.modes import sanitize

    rng = np.random.default_rng(6)
    for _ in range(3000):
        c = rng.normal(size=(3, 3)) * 10.0 ** rng.uniform(-6, 5, (3, 3))
        if rng.random() < 0.5:
            c = c @ c.T
        for bad in (np.inf, -np.inf, np.nan, 1e308):
            if rng.random() < 0.05:
                c[rng.integers(3), rng.integers(3)] = bad
        with np.errstate(over="ignore"):  # (the numpy code warned of an overflow to inf)
            got, want = sanitize(c), _sanitize_np(c)
        assert got.shape == want.shape and np.array_equal(got, want, equal_nan=True)
