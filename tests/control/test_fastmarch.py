"""The compiled fast march and nearest-reached transform give scikit-fmm's and scipy's
numbers bit for bit (mppidock.control.fastmarch)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import skfmm
from scipy import ndimage

from mppidock.config import AvoidConfig, CostConfig, DockConfig
from mppidock.control.fastmarch import fast_march, nearest_reached
from mppidock.control.obstacle_costs import obstacle_cost_field, search_cost_field


def _skfmm(phi, blocked, h):
    return np.ma.filled(skfmm.distance(np.ma.MaskedArray(phi, mask=blocked), dx=h), np.nan)


def _phi(rng, kind, n, m, h):
    if kind == 0:  # sign changes everywhere
        return rng.normal(size=(n, m))
    if kind == 1:  # a disc about a random center (the cost-to-go's seed)
        xs = np.arange(n)[:, None] * h
        ys = np.arange(m)[None, :] * h
        cx, cy = rng.uniform(0, n * h), rng.uniform(0, m * h)
        return np.hypot(xs - cx, ys - cy) - rng.choice([h, 0.5 * h, 2 * h])
    return rng.integers(-2, 3, size=(n, m)).astype(float)  # many exact zeros and ties


def test_fast_march_matches_skfmm_on_random_grids():
    rng = np.random.default_rng(0)
    checked = 0
    for t in range(240):
        n, m = (int(v) for v in rng.integers(3, 40, 2))
        h = float(rng.choice([0.25, 0.1, 1.0, 0.3]))
        phi = _phi(rng, t % 3, n, m, h)
        blocked = rng.random((n, m)) < rng.choice([0.0, 0.05, 0.3])
        try:
            ref = _skfmm(phi, blocked, h)
        except ValueError:
            with pytest.raises(ValueError, match="no zero contour"):
                fast_march(phi, blocked, h)
            continue
        got = fast_march(phi, blocked, h)
        assert np.array_equal(got, ref, equal_nan=True), (t, n, m, h)
        checked += 1
    assert checked > 200


def _harbour_blocked(rng, n, h):
    """A cost-to-go grid like the harbour's: the seed at the center, the walls and a few
    obstacles (boxes, discs) blocked."""
    xs = -(n // 2) * h + h * np.arange(n)
    gx, gy = np.meshgrid(xs, xs, indexing="ij")
    radius = np.hypot(gx, gy)
    blocked = np.zeros((n, n), dtype=bool)
    blocked |= (np.abs(gx - 2.0) < 0.6) & (np.abs(gy) < 3.0)  # a back wall
    blocked |= (np.abs(gy - 1.7) < 0.6) & (gx > -2.0) & (gx < 2.0)
    blocked |= (np.abs(gy + 1.7) < 0.6) & (gx > -2.0) & (gx < 2.0)
    for _ in range(6):
        cx, cy = rng.uniform(-10, 10, 2)
        if rng.random() < 0.5:
            blocked |= (np.abs(gx - cx) < rng.uniform(0.5, 2.5)) & (np.abs(gy - cy) < 1.0)
        else:
            blocked |= np.hypot(gx - cx, gy - cy) < rng.uniform(0.5, 1.2)
    ring = np.hypot(gx + 6.0, gy - 6.0)
    blocked |= (ring > 1.5) & (ring < 2.0)  # water enclosed: never reached
    blocked[radius < 2 * h] = False
    return radius, blocked


def test_fast_march_and_nearest_match_on_a_harbour_grid():
    rng = np.random.default_rng(3)
    h = 0.25
    for _ in range(2):
        radius, blocked = _harbour_blocked(rng, 121, h)
        ctg = fast_march(radius - h, blocked, h)
        assert np.array_equal(ctg, _skfmm(radius - h, blocked, h), equal_nan=True)
        free = np.isfinite(ctg)
        assert (~free).sum() > blocked.sum() > 0  # enclosed water is unreached too
        d, (i, j) = ndimage.distance_transform_edt(~free, sampling=h, return_indices=True)
        gi, gj, gd = nearest_reached(free, h)
        assert np.array_equal(gi, i) and np.array_equal(gj, j) and np.array_equal(gd, d)


def test_nearest_reached_matches_scipy_on_random_grids():
    rng = np.random.default_rng(1)
    for t in range(300):
        n, m = (int(v) for v in rng.integers(1, 40, 2))
        h = float(rng.choice([0.25, 0.1, 1.0, 0.3, 0.7]))
        free = rng.random((n, m)) < rng.choice([0.02, 0.1, 0.5, 0.9, 0.99])
        if not free.any():
            free[rng.integers(0, n), rng.integers(0, m)] = True
        d, (i, j) = ndimage.distance_transform_edt(~free, sampling=h, return_indices=True)
        gi, gj, gd = nearest_reached(free, h)
        assert np.array_equal(gi, i) and np.array_equal(gj, j), t
        assert np.array_equal(gd, d), t


def _reference_march(radius, blocked, h):
    """march_cost_to_go as written with the library calls."""
    from mppidock.control.field import fill_unreached

    ctg = _skfmm(radius - h, blocked, h)
    free = np.isfinite(ctg)
    dist, (ii, jj) = ndimage.distance_transform_edt(~free, sampling=h, return_indices=True)
    return fill_unreached(ctg, free, ii, jj, dist, radius, h)


def test_obstacle_and_search_fields_match_the_library_march(monkeypatch):
    import mppidock.control.field as field

    dock, cost = DockConfig(), CostConfig()
    avoid = AvoidConfig(grid_half_extent=12.0)
    rng = np.random.default_rng(7)
    cells = np.column_stack([dock.x + rng.uniform(-9, 9, 60), dock.y + rng.uniform(-9, 9, 60)])
    pose = np.array([dock.x + 0.013, dock.y - 0.021, dock.yaw + 0.004])
    goal = np.array([dock.x - 6.0, dock.y + 2.0, 0.3])
    fast_o = obstacle_cost_field(dock, cost, avoid, pose, cells).data
    fast_s = search_cost_field(avoid, goal, cells).data
    monkeypatch.setattr(field, "march_cost_to_go", _reference_march)
    assert np.array_equal(fast_o, obstacle_cost_field(dock, cost, avoid, pose, cells).data)
    assert np.array_equal(fast_s, search_cost_field(avoid, goal, cells).data)
    assert math.isfinite(float(fast_o[..., 0].max()))
