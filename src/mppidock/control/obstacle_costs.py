"""Cost-to-go around the mapped obstacles: the berth's geodesic field with the obstacle map's
cells (inflated) blocked, and the search's field toward a waypoint (docs/costs.md,
"Obstacles"). The map itself: :mod:`mppidock.control.obstacles`.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from mppidock.config import AvoidConfig, CostConfig, DockConfig


def _inflated(hit: np.ndarray, h: float, radius: float) -> np.ndarray:
    """``(n, m)`` bool: the cells nearer than ``radius`` [m] to a ``hit`` cell (cells ``h``
    [m] apart), that is ``ndimage.distance_transform_edt(~hit, sampling=h) < radius``
    (the distance of the nearest hit, ``sqrt((di h)^2 + (dj h)^2)``, computed as scipy
    computes it), by stamping the offsets nearer than ``radius`` about each hit."""
    reach = int(math.ceil(radius / h))
    off = np.arange(-reach, reach + 1)
    di, dj = np.meshgrid(off, off, indexing="ij")
    d = np.sqrt(np.add.reduce(np.stack([(di.astype(np.float64) * h) ** 2,
                                        (dj.astype(np.float64) * h) ** 2]), axis=0))
    si, sj = np.nonzero(d < radius)
    ii, jj = np.nonzero(hit)
    out = np.zeros(hit.shape, dtype=bool)
    _stamp(out, ii.astype(np.int64), jj.astype(np.int64), (si - reach).astype(np.int64),
           (sj - reach).astype(np.int64))
    return out


@numba.njit(cache=True)
def _stamp(out, ii, jj, si, sj):  # pragma: no cover - compiled
    nx, ny = out.shape
    for q in range(ii.shape[0]):
        for k in range(si.shape[0]):
            a = ii[q] + si[k]
            b = jj[q] + sj[k]
            if 0 <= a < nx and 0 <= b < ny:
                out[a, b] = True


def obstacle_cost_field(dock: DockConfig, cost: CostConfig, avoid: AvoidConfig, dock_pose,
                        cells: np.ndarray):
    """The cost-to-go fields (:class:`~mppidock.control.field.CostField`) of the nominal
    berth ``dock`` placed at the estimated world ``dock_pose`` with the obstacle cells
    ``cells`` ``(M, 2)`` (world centers) inflated by ``avoid.inflation`` blocked too, on the
    ``avoid.grid_resolution`` grid of ``avoid.grid_half_extent`` about the dock center."""
    from mppidock.control.field import build_field_blocked

    h = avoid.grid_resolution
    n = int(round(2 * avoid.grid_half_extent / h)) + 1
    c, s = math.cos(dock_pose[2]), math.sin(dock_pose[2])
    dx, dy = cells[:, 0] - dock_pose[0], cells[:, 1] - dock_pose[1]
    lx, ly = c * dx + s * dy, -s * dx + c * dy
    i = np.rint((lx + avoid.grid_half_extent) / h).astype(np.intp)
    j = np.rint((ly + avoid.grid_half_extent) / h).astype(np.intp)
    ok = (i >= 0) & (i < n) & (j >= 0) & (j < n)
    hit = np.zeros((n, n), dtype=bool)
    hit[i[ok], j[ok]] = True
    if hit.any():
        # the map's cells are avoid.cell wide: a cell's center stands for its whole square
        blocked = _inflated(hit, h, avoid.inflation + avoid.cell / 2)
    else:
        blocked = hit
    return build_field_blocked(dock, cost, h, avoid.grid_half_extent, blocked)


def search_cost_field(avoid: AvoidConfig, goal, cells: np.ndarray):
    """A :class:`~mppidock.control.field.CostField` for steering to a search waypoint: the
    frame is ``goal`` (world ``(x, y, yaw)``), the cost-to-go is the geodesic distance to
    it around the obstacle cells ``cells`` (inflated as in :func:`obstacle_cost_field`), and
    there are no walls (the wall boxes sit far off)."""

    from mppidock.control.field import CostField, march_cost_to_go

    h = avoid.grid_resolution
    half = avoid.grid_half_extent
    n = int(round(2 * half / h)) + 1
    xs = -half + h * np.arange(n)
    gx, gy = np.meshgrid(xs, xs, indexing="ij")
    euclid = np.hypot(gx, gy)
    blocked = np.zeros((n, n), dtype=bool)
    if cells.shape[0]:
        c, s = math.cos(goal[2]), math.sin(goal[2])
        dx, dy = cells[:, 0] - goal[0], cells[:, 1] - goal[1]
        i = np.rint((c * dx + s * dy + half) / h).astype(np.intp)
        j = np.rint((-s * dx + c * dy + half) / h).astype(np.intp)
        ok = (i >= 0) & (i < n) & (j >= 0) & (j < n)
        hit = np.zeros((n, n), dtype=bool)
        hit[i[ok], j[ok]] = True
        if hit.any():
            blocked = _inflated(hit, h, avoid.inflation + avoid.cell / 2)
        blocked[euclid < 2 * h] = False
    if blocked.any():
        ctg = march_cost_to_go(euclid, blocked, h)
    else:
        ctg = euclid
    walls = np.array([[1e6, 0.0, 1.0, 1.0], [1e6, 10.0, 1.0, 1.0], [1e6, 20.0, 1.0, 1.0]])
    return CostField(data=ctg, x0=float(xs[0]), y0=float(xs[0]), h=float(h), walls=walls)


__all__ = ["obstacle_cost_field", "search_cost_field"]
