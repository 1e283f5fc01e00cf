"""The compiled paths of the third speed round give the numpy paths' results exactly: a
reading's score in one call (``uscore._score_counts``, the beams cast by
``world.rays.nearest_segment_from`` since round 4), the scan's returns
(``segmentation.scan_points``) and the joins / refits of two groups' lines tried only across
them (the tracker's covariance clean-up on Python floats is checked in
``test_tracker_parts.py``)."""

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


def test_pairs_across_two_groups_as_all_pairs_filtered():
    """``join_collinear`` / ``refit_near_parallel`` with ``across`` give what the pairs of a
    line of each group gave among all pairs (each pair's result is its own)."""
    from mppidock.perception.linejoin import join_collinear, refit_near_parallel
    from mppidock.perception.lines import extract_lines, seeded_rng

    cfg, origin = PerceptionConfig(), np.array([0.0, -12.0])
    rng = np.random.default_rng(8)
    n_cross = 0
    for _ in range(12):
        groups = []
        for _g in range(2):
            segs = []
            for _s in range(int(rng.integers(2, 5))):
                a = rng.uniform(-4.0, 4.0, 2)
                # walls of one straight line split between the groups, and parallel ones
                d = np.array([1.0, rng.normal(0.0, 0.02)]) if rng.random() < 0.6 else \
                    rng.normal(size=2)
                t = np.linspace(0.0, rng.uniform(1.0, 4.0), int(rng.integers(20, 60)))
                segs.append(a + t[:, None] * d / np.linalg.norm(d)
                            + rng.normal(0.0, 0.03, (t.size, 2)))
            groups.append(np.vstack(segs))
        lines = [extract_lines(q, origin, cfg, seeded_rng(k)) for k, q in enumerate(groups)]
        la, lb = lines
        if not la or not lb:
            continue
        na = groups[0].shape[0]
        qab = np.vstack(groups)
        lab = la + [ln.reindexed(na) for ln in lb]
        full = [ln for ln in join_collinear(qab, lab, 6.0, origin, cfg)[len(lab):]
                if ln.index.min() < na <= ln.index.max()]
        part = join_collinear(qab, lab, 6.0, origin, cfg, across=len(la))[len(lab):]
        assert len(full) == len(part)
        for a, b in zip(full, part, strict=True):
            assert np.array_equal(a.ends, b.ends) and np.array_equal(a.index, b.index)
            assert np.array_equal(a.normal, b.normal) and a.offset == b.offset
        n_cross += len(part)
        k = len(la)
        want = [(i, j) for i, j, _, _ in refit_near_parallel(qab, lab, 3.0, 0.3, 6.0, origin,
                                                              cfg) if (i < k) != (j < k)]
        got = [(i, j) for i, j, _, _ in refit_near_parallel(qab, lab, 3.0, 0.3, 6.0, origin,
                                                             cfg, across=len(la))]
        assert got == want
    assert n_cross > 0
