"""Cost field: geodesic cost-to-go, its descent direction and the exact wall clearance."""

from __future__ import annotations

import numpy as np
import pytest

from mppidock.config import CostConfig, DockConfig
from mppidock.control import kernel as K
from mppidock.control.field import C_CTG, C_DIRX, C_DIRY, build_field, wall_clearance

DOCK = DockConfig()
COST = CostConfig()
H = COST.grid_resolution  # 0.1 m


@pytest.fixture(scope="module")
def field():
    return build_field(DOCK, COST)


def box_distance(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Analytic signed distance to the three wall boxes of docs/model.md's berth (dock frame).

    Returns ``(nearest, second nearest, distance to the nearest box corner)``, each ``(N,)``.
    Boxes (center, half sizes): side walls (0, -+2) x (2, 0.05), back wall (2, 0) x
    (0.05, 2.05).
    """
    hd, hw, ht = DOCK.depth / 2, DOCK.width / 2, DOCK.wall_thickness / 2
    boxes = [(0.0, -hw, hd, ht), (0.0, hw, hd, ht), (hd, 0.0, ht, hw + ht)]
    dist, corner = [], []
    for cx, cy, ax, ay in boxes:
        q = np.abs(points - [cx, cy]) - [ax, ay]
        dist.append(np.hypot(np.maximum(q[:, 0], 0), np.maximum(q[:, 1], 0))
                    + np.minimum(q.max(axis=1), 0))
        for sx in (-1, 1):
            for sy in (-1, 1):
                corner.append(np.hypot(points[:, 0] - cx - sx * ax, points[:, 1] - cy - sy * ay))
    dist = np.sort(np.array(dist), axis=0)
    return dist[0], dist[1], np.min(corner, axis=0)


# --- cost-to-go ---------------------------------------------------------------------------

def test_cost_to_go_is_zero_at_the_center(field):
    assert field.lookup(np.zeros((1, 2)))[0, C_CTG] < 0.5 * H  # 0.029 m measured


def test_cost_to_go_equals_euclidean_distance_where_the_straight_path_is_free(field):
    # In front of the open face and inside the 0.6 |x| cone: the straight line to the
    # center enters at |y| <= 0.6 * 2.35 = 1.41 m, clear of the walls inflated to 1.6 m.
    rng = np.random.default_rng(3)
    x = rng.uniform(-18.0, -3.0, 2000)
    y = rng.uniform(-0.6, 0.6, 2000) * np.abs(x)
    g = field.lookup(np.column_stack([x, y]))[:, C_CTG]
    euclid = np.hypot(x, y)
    assert np.all(g >= euclid - 1e-9)  # the builder never goes below Euclid
    assert np.max(g - euclid) < 0.06  # fast-marching error on the 0.1 m grid (0.045 measured)


def test_cost_to_go_behind_the_back_wall_goes_around(field):
    # From (4, 0) behind the back wall the way in passes the back wall's outer corner
    # (2.05, -2.05) and the open end of a side wall (-2.0, -2.05) -> (-2.0, -1.95): even
    # around the bare (non-inflated) walls that is
    # |(4,0)-(2.05,-2.05)| + 4.05 + 0.1 + |(-2,-1.95)| = 2.829 + 4.05 + 0.1 + 2.793 = 9.772 m.
    lower = (np.hypot(1.95, 2.05) + 4.05 + 0.1 + np.hypot(2.0, 1.95))
    assert lower == pytest.approx(9.772, abs=1e-3)
    g = field.lookup(np.array([[4.0, 0.0], [6.0, 0.0]]))[:, C_CTG]
    assert g[0] > lower
    assert g[0] < lower + 2.5  # inflation by 0.35 m adds a detour, not a wander
    assert g[0] > 4.0 + 5.0  # far longer than the straight-line 4 m
    assert g[1] > g[0]  # and it still grows moving further away behind the dock


def test_descent_direction_points_to_the_center_in_open_water(field):
    rng = np.random.default_rng(4)
    x = rng.uniform(-18.0, -3.0, 2000)
    y = rng.uniform(-0.6, 0.6, 2000) * np.abs(x)
    s = field.lookup(np.column_stack([x, y]))
    to_center = -np.column_stack([x, y]) / np.hypot(x, y)[:, None]
    cos = s[:, C_DIRX] * to_center[:, 0] + s[:, C_DIRY] * to_center[:, 1]
    assert cos.min() > 0.995  # within ~6 deg everywhere (0.999 measured)
    assert np.allclose(np.hypot(s[:, C_DIRX], s[:, C_DIRY]), 1.0, atol=0.01)


def test_descent_direction_behind_the_dock_leads_around_not_through(field):
    # Behind the back wall on the axis the descent must turn sideways (around a corner),
    # not point straight at the center through the wall (-x).
    s = field.lookup(np.array([[4.0, 0.3]]))[0]
    assert abs(s[C_DIRY]) > 0.2
    # Beside the port wall (0, 3): toward the open face (-x) and not into the wall.
    s = field.lookup(np.array([[0.0, 3.0]]))[0]
    assert s[C_DIRX] < -0.9


# --- wall clearance -----------------------------------------------------------------------

def test_wall_clearance_is_the_exact_box_distance():
    rng = np.random.default_rng(5)
    pts = rng.uniform(-5.0, 5.0, (20000, 2))
    nearest, _, _ = box_distance(pts)
    np.testing.assert_allclose(wall_clearance(pts, DOCK), nearest, atol=1e-12)
    # In front of a side wall's open end the box ends at x = -2.0: 0.3 m from (-2.3, -2.0)
    # (a round cap on the center line would say 0.25 m).
    assert wall_clearance(np.array([[-2.3, -2.0]]), DOCK)[0] == pytest.approx(0.3)
    # Back wall's outer corner (2.05, -2.05) seen from (2.3, -2.3): 0.25 * sqrt(2) = 0.3536.
    assert wall_clearance(np.array([[2.3, -2.3]]), DOCK)[0] == pytest.approx(0.25 * 2**0.5)
    # Inside a wall the distance is negative: (0, 2.0) is 0.05 m deep in the port wall.
    assert wall_clearance(np.array([[0.0, 2.0]]), DOCK)[0] == pytest.approx(-0.05)


def test_field_lookup_equals_the_kernels_reading_including_off_grid(field):
    rng = np.random.default_rng(7)
    # Half the points off the 20 m grid (up to 30 m out), where the clamp + extra rule holds.
    pts = rng.uniform(-30.0, 30.0, (3000, 2))
    got = field.lookup(pts)
    assert got.shape == (3000, 3)
    assert np.mean(np.abs(pts).max(axis=1) > 20.0) > 0.3
    meta = field.meta()
    kernel = np.array([K.ctg_descent(field.data, meta[0], meta[1], meta[2], px, py)
                       for px, py in pts])
    np.testing.assert_allclose(got, kernel, rtol=0, atol=1e-12)
    # On a grid node the lookup is the node's value; half a cell across, the mean of two.
    i, j = 150, 230
    node = np.array([[field.x0 + i * H, field.y0 + j * H]])
    assert field.lookup(node)[0, C_CTG] == pytest.approx(field.data[i, j], abs=1e-12)
    mid = node + [[H / 2, 0.0]]
    assert field.lookup(mid)[0, C_CTG] == pytest.approx(
        (field.data[i, j] + field.data[i + 1, j]) / 2, abs=1e-12)
    # Off the grid the cost-to-go keeps growing like the distance: at (40, 0) vs (30, 0)
    # it is 10 m more (the extra rule: value at the clamped point plus the distance to it).
    g = field.lookup(np.array([[30.0, 0.0], [40.0, 0.0]]))[:, C_CTG]
    assert g[1] - g[0] == pytest.approx(10.0, abs=1e-9)


def test_descent_direction_is_minus_the_bilinear_gradient(field):
    # The direction is the unit vector against the gradient of the bilinear cost-to-go:
    # central differences of the lookup itself (a step well inside one cell) agree with it
    # wherever the cost-to-go is smooth, and it is a unit vector (or 0 on a flat cell).
    rng = np.random.default_rng(9)
    pts = rng.uniform(-19.0, 19.0, (4000, 2))
    # keep points at least a hundredth of a cell from their cell's edges: the steps stay in it
    frac = (pts - [field.x0, field.y0]) / H % 1.0
    pts = pts[np.all((frac > 0.01) & (frac < 0.99), axis=1)]
    e = 1e-4 * H
    s = field.lookup(pts)
    gx = (field.lookup(pts + [e, 0.0])[:, C_CTG] - field.lookup(pts - [e, 0.0])[:, C_CTG]) / 2
    gy = (field.lookup(pts + [0.0, e])[:, C_CTG] - field.lookup(pts - [0.0, e])[:, C_CTG]) / 2
    norm = np.hypot(gx, gy)
    ok = norm > 1e-3 * e
    assert ok.mean() > 0.99
    np.testing.assert_allclose(s[ok, C_DIRX], -gx[ok] / norm[ok], atol=1e-6)
    np.testing.assert_allclose(s[ok, C_DIRY], -gy[ok] / norm[ok], atol=1e-6)
    np.testing.assert_allclose(np.hypot(s[:, C_DIRX], s[:, C_DIRY]), 1.0, atol=1e-12)
    # A flat cell has no direction: (0, 0), not a division by zero.
    from mppidock.control.field import CostField

    flat = CostField(data=np.full((5, 4), 2.0), x0=0.0, y0=0.0, h=0.5, walls=field.walls)
    out = flat.lookup(np.array([[0.7, 0.3], [1.9, 1.4]]))
    assert np.array_equal(out[:, 1:], np.zeros((2, 2)))
    assert np.array_equal(out[:, C_CTG], [2.0, 2.0])


def _numpy_fill(ctg, free, ii, jj, dist, floor, h):
    """The numpy expression the compiled fill_unreached replaced."""
    return np.maximum(np.where(free, ctg, ctg[ii, jj] + 2.0 * dist) + h, floor)


def test_the_compiled_fill_is_the_numpy_one():
    import skfmm
    from scipy import ndimage

    from mppidock.control.field import _grid, fill_unreached

    rng = np.random.default_rng(8)
    h, half = 0.25, 10.0
    _xs, radius, clear = _grid(DOCK.width, DOCK.depth, DOCK.wall_thickness, h, half)
    for density in (0.0, 0.02, 0.2):  # walls only; scattered obstacles; pockets cut off
        blocked = (clear < 0.3) | (rng.random(radius.shape) < density)
        blocked[radius < 2 * h] = False
        ctg = np.ma.filled(skfmm.distance(np.ma.MaskedArray(radius - h, mask=blocked), dx=h),
                           np.nan)
        free = np.isfinite(ctg)
        dist, (ii, jj) = ndimage.distance_transform_edt(~free, sampling=h, return_indices=True)
        got = fill_unreached(ctg, free, ii, jj, dist, radius, h)
        want = _numpy_fill(ctg, free, ii, jj, dist, radius, h)
        assert got.flags.c_contiguous and np.array_equal(got, want)
