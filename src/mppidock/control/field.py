"""Cost fields in the (estimated) dock frame: the geodesic cost-to-go, sampled on one grid
for the compiled kernel, and its descent direction.

The perceived dock is the nominal U (dimensions from the configuration) placed at the
estimated pose. Expressed in that estimated dock frame, the field depends only on the nominal
geometry and the cost settings, so it is computed once (fast marching, scikit-fmm) and
cached; when the estimate moves, only the world -> dock transform handed to the kernel changes.

Grid layout: ``data[i, j]`` the cost-to-go [m] (geodesic distance to the berth center, walls
inflated) at dock-frame point ``(x0 + i h, y0 + j h)``. Between the nodes it is read
bilinearly; the descent direction at a point is the unit vector against the gradient of that
bilinear reading (from the same four nodes, so a read of value and direction touches four
grid values; docs/costs.md, "Why the default differs"). The clearance to the walls is computed
exactly from the wall boxes (:func:`wall_clearance`), never read from a grid.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numba
import numpy as np

from mppidock.config import CostConfig, DockConfig
from mppidock.world.geometry import dock_wall_segments_local

# Columns of CostField.lookup's output (the grid itself holds the cost-to-go only).
C_CTG, C_DIRX, C_DIRY = range(3)
# A cell whose bilinear gradient is below this [m/m] has no descent direction (0, 0): a flat
# spot of the cost-to-go (e.g. the berth center's node), where no heading is preferred.
FLAT_GRADIENT = 1e-9


@dataclass(frozen=True)
class CostField:
    """A sampled cost-to-go: ``data`` ``(nx, ny)`` [m], origin ``(x0, y0)`` [m], cell ``h``
    [m]; ``walls`` ``(3, 4)``: the wall boxes themselves (:func:`wall_boxes`), for the exact
    hull clearance."""

    data: np.ndarray
    x0: float
    y0: float
    h: float
    walls: np.ndarray

    def meta(self) -> np.ndarray:
        """``(3,)`` ``[x0, y0, h]`` for the kernel."""
        return np.array([self.x0, self.y0, self.h])

    def lookup(self, points: np.ndarray) -> np.ndarray:
        """``(N, 3)`` at dock-frame ``points`` ``(N, 2)``: the bilinear cost-to-go
        (column :data:`C_CTG`) and the unit descent direction (:data:`C_DIRX`,
        :data:`C_DIRY`), minus the gradient of that bilinear reading over its norm (its
        cell's four nodes: ``d/dx`` mixes the two x-differences of the cell by ``ty``,
        ``d/dy`` the two y-differences by ``tx``), ``(0, 0)`` where the gradient is below
        :data:`FLAT_GRADIENT`.

        Off the grid a point is clamped onto it (cell coordinates clamped to
        ``[0, n - 1 - 1e-6]``): the cost-to-go grows by the Euclidean distance [m] from the
        point to the clamped point, the direction is the clamped point's. A NaN point reads
        NaN (from a cell on the grid). The kernel's reading
        (:func:`mppidock.control.kernel.ctg_descent`) is the same, operation for operation.
        """
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        nx, ny = self.data.shape
        fx = (pts[:, 0] - self.x0) / self.h
        fy = (pts[:, 1] - self.y0) / self.h
        cx = np.clip(fx, 0.0, nx - 1.000001)
        cy = np.clip(fy, 0.0, ny - 1.000001)
        extra = np.hypot((fx - cx) * self.h, (fy - cy) * self.h)
        i = np.minimum(np.nan_to_num(cx).astype(np.intp), nx - 2)
        j = np.minimum(np.nan_to_num(cy).astype(np.intp), ny - 2)
        tx = cx - i
        ty = cy - j
        d = self.data
        c00, c10, c01, c11 = d[i, j], d[i + 1, j], d[i, j + 1], d[i + 1, j + 1]
        out = np.empty((pts.shape[0], 3))
        out[:, C_CTG] = ((1.0 - tx) * (1.0 - ty) * c00 + tx * (1.0 - ty) * c10
                         + (1.0 - tx) * ty * c01 + tx * ty * c11) + extra
        gx = (1.0 - ty) * (c10 - c00) + ty * (c11 - c01)
        gy = (1.0 - tx) * (c01 - c00) + tx * (c11 - c10)
        norm = np.sqrt(gx * gx + gy * gy)
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = np.where(norm > FLAT_GRADIENT * self.h, -1.0 / norm, 0.0)
        out[:, C_DIRX] = gx * inv
        out[:, C_DIRY] = gy * inv
        return out


def wall_boxes(dock: DockConfig) -> np.ndarray:
    """``(3, 4)`` the wall boxes ``[center x, center y, half length x, half length y]`` [m]
    in the dock frame (each wall is axis-aligned there): starboard, port, back.

    A wall is the rectangle of its center line (no end caps) and the wall thickness.
    """
    ht = dock.wall_thickness / 2
    boxes = []
    for x0, y0, x1, y1 in dock_wall_segments_local(dock):
        if y0 == y1:  # along x
            half = (abs(x1 - x0) / 2, ht)
        elif x0 == x1:  # along y
            half = (ht, abs(y1 - y0) / 2)
        else:
            raise ValueError(f"dock wall ({x0}, {y0}) -> ({x1}, {y1}) is not axis-aligned in "
                             "the dock frame")
        boxes.append(((x0 + x1) / 2, (y0 + y1) / 2, *half))
    return np.array(boxes)


def wall_clearance(points: np.ndarray, dock: DockConfig) -> np.ndarray:
    """Signed distance ``(N,)`` [m] from dock-frame ``points`` ``(N, 2)`` to the wall boxes
    (negative inside a wall): the exact distance to an axis-aligned box of half sizes ``h``
    about ``m``, ``|max(q, 0)| + min(max(q_x, q_y), 0)`` with ``q = |p - m| - h``; the
    kernel's :func:`mppidock.control.kernel.walls_clearance` computes the same."""
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    best = np.full(p.shape[0], np.inf)
    for mx, my, hx, hy in wall_boxes(dock):
        qx = np.abs(p[:, 0] - mx) - hx
        qy = np.abs(p[:, 1] - my) - hy
        d = np.hypot(np.maximum(qx, 0.0), np.maximum(qy, 0.0)) + np.minimum(
            np.maximum(qx, qy), 0.0)
        best = np.minimum(best, d)
    return best


def build_field(dock: DockConfig, cost: CostConfig) -> CostField:
    """Compute the fields for the nominal berth ``dock`` (its pose is ignored)."""
    return _build_field_cached(dock.width, dock.depth, dock.wall_thickness,
                               cost.grid_resolution, cost.grid_half_extent, cost.inflation)


@functools.lru_cache(maxsize=8)
def _build_field_cached(width: float, depth: float, thickness: float, h: float,
                        half_extent: float, inflation: float) -> CostField:
    dock = DockConfig(x=0.0, y=0.0, yaw=0.0, width=width, depth=depth,
                      wall_thickness=thickness)
    return _compute_field(dock, h, half_extent, inflation, None)


def build_field_blocked(dock: DockConfig, cost: CostConfig, h: float, half_extent: float,
                        extra: np.ndarray) -> CostField:
    """:func:`build_field` on a grid of cell ``h`` [m] and ``half_extent`` [m] with the
    cells of ``extra`` ``(n, n)`` bool (``n = round(2 half_extent / h) + 1``, indexed as
    ``data``) blocked as well as the inflated walls (obstacles the controller has seen,
    :func:`mppidock.control.obstacle_costs.obstacle_cost_field`). Not cached."""
    local = DockConfig(x=0.0, y=0.0, yaw=0.0, width=dock.width, depth=dock.depth,
                       wall_thickness=dock.wall_thickness)
    return _compute_field(local, h, half_extent, cost.inflation, extra)


@functools.lru_cache(maxsize=8)
def _grid(width: float, depth: float, thickness: float, h: float, half_extent: float):
    """The field grid of a berth of these dimensions at the origin (read-only, made once
    per grid: the obstacle cost-to-go is recomputed on the same one): ``xs (n,)``, and per
    node ``(n, n)`` its distance from the center and the walls' clearance."""
    dock = DockConfig(x=0.0, y=0.0, yaw=0.0, width=width, depth=depth,
                      wall_thickness=thickness)
    n = int(round(2 * half_extent / h)) + 1
    xs = -half_extent + h * np.arange(n)
    gx, gy = np.meshgrid(xs, xs, indexing="ij")
    pts = np.column_stack([gx.ravel(), gy.ravel()])
    clear = wall_clearance(pts, dock).reshape(n, n)
    out = (xs, np.hypot(gx, gy), clear)
    for a in out:
        a.flags.writeable = False
    return out


def _compute_field(dock: DockConfig, h: float, half_extent: float, inflation: float,
                   extra: np.ndarray | None) -> CostField:
    xs, radius, clear = _grid(dock.width, dock.depth, dock.wall_thickness, h, half_extent)
    blocked = clear < inflation
    if extra is not None:
        blocked = blocked | extra
        # the berth center is the seed: never block it (an obstacle cell there is an error
        # of the map, which the clearance term still sees)
        blocked[radius < 2 * h] = False
    data = march_cost_to_go(radius, blocked, h)
    return CostField(data=data, x0=float(xs[0]), y0=float(xs[0]), h=float(h),
                     walls=wall_boxes(dock))


def march_cost_to_go(radius: np.ndarray, blocked: np.ndarray, h: float) -> np.ndarray:
    """The geodesic cost-to-go [m] on a grid of cells ``h`` [m] apart to the seed where
    ``radius`` (the Euclidean distance to it) is below ``h``, around the ``blocked`` cells:
    the fast march of ``radius - h`` with the blocked cells masked, then
    :func:`fill_unreached`. Blocked (and unreached) cells take the nearest reached value
    plus twice the distance to it, so rollouts that graze the inflation are ranked, not
    flat.

    The march and the nearest reached cells are :mod:`mppidock.control.fastmarch`'s
    compiled versions of scikit-fmm's ``skfmm.distance(phi, dx=h)`` and scipy's
    ``ndimage.distance_transform_edt(~free, sampling=h, return_indices=True)``: the same
    numbers, bit for bit (tests/control/test_fastmarch.py), 18 -> 8.5 ms on the harbour's
    225 x 225 grid."""
    from mppidock.control.fastmarch import fast_march, nearest_reached

    ctg = fast_march(np.ascontiguousarray(radius - h), np.ascontiguousarray(blocked), float(h))
    free = np.isfinite(ctg)
    ii, jj, dist = nearest_reached(free, float(h))
    return fill_unreached(ctg, free, ii, jj, dist, radius, h)


@numba.njit(cache=True)
def fill_unreached(ctg, free, ii, jj, dist, floor, h):
    """The cost-to-go ``(n, m)`` from the fast march's ``ctg`` (seeded at ``h`` inside the
    center; not finite where it did not reach, ``free`` False): a cell not reached takes
    the value of the nearest reached one (``ii, jj``, at ``dist`` [m], from
    ``ndimage.distance_transform_edt``) plus ``2 dist``; then ``h`` is added back and the
    value held at least ``floor`` (the Euclidean distance to the center). The same numbers
    as ``np.maximum(np.where(free, ctg, ctg[ii, jj] + 2.0 * dist) + h, floor)``."""
    n, m = ctg.shape
    g = np.empty((n, m))
    for i in range(n):
        for j in range(m):
            v = ctg[i, j] if free[i, j] else ctg[ii[i, j], jj[i, j]] + 2.0 * dist[i, j]
            v = v + h
            f = floor[i, j]
            # np.maximum: the larger, NaN if either is NaN
            g[i, j] = f if (f != f or not (v >= f or v != v)) else v
    return g
