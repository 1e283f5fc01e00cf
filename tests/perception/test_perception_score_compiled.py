"""A reading's score in one compiled call (``uscore._score_counts``, with the beams cast by
``world.rays.ray_segment_from``) gives every field the numpy path gives."""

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
