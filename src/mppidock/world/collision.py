"""Exact collision and clearance between the hull rectangle and the world's boxes and circles.

Distances are signed: positive is the gap [m] between the hull polygon and an obstacle;
zero is contact; negative is the penetration depth (the minimum translation distance of the
separating-axis test). A pose *collides* when its clearance is ``<= 0`` (touching counts).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from mppidock.config import VesselParams
from mppidock.world.geometry import World


def hull_polygon(pose, params: VesselParams | None = None) -> np.ndarray:
    """``(4, 2)`` world corners of the hull rectangle at ``pose = (x, y, psi)``, CCW."""
    params = params or VesselParams()
    x, y, psi = (float(v) for v in np.asarray(pose, dtype=float)[:3])
    return _hull_corners(x, y, psi, params.length / 2, params.beam / 2)


@numba.njit(cache=True)
def _hull_corners(x: float, y: float, psi: float, hl: float, hw: float) -> np.ndarray:
    c, s = math.cos(psi), math.sin(psi)
    out = np.empty((4, 2))
    lx = (hl, -hl, -hl, hl)
    ly = (hw, hw, -hw, -hw)
    for i in range(4):
        out[i, 0] = x + c * lx[i] - s * ly[i]
        out[i, 1] = y + s * lx[i] + c * ly[i]
    return out


@numba.njit(cache=True)
def point_segment_distance(px: float, py: float, ax: float, ay: float, bx: float,
                           by: float) -> float:
    """Euclidean distance from point p to segment ab."""
    ex, ey = bx - ax, by - ay
    ll = ex * ex + ey * ey
    t = 0.0
    if ll > 0.0:
        t = ((px - ax) * ex + (py - ay) * ey) / ll
        t = min(1.0, max(0.0, t))
    dx, dy = px - (ax + t * ex), py - (ay + t * ey)
    return math.sqrt(dx * dx + dy * dy)


@numba.njit(cache=True)
def _sat_overlap(a: np.ndarray, b: np.ndarray) -> float:
    """Smallest overlap along the edge normals of convex polygons a, b (<= 0: separated)."""
    best = np.inf
    for poly in (a, b):
        n = poly.shape[0]
        for i in range(n):
            j = (i + 1) % n
            nx = poly[j, 1] - poly[i, 1]
            ny = -(poly[j, 0] - poly[i, 0])
            norm = math.sqrt(nx * nx + ny * ny)
            if norm == 0.0:
                continue
            nx /= norm
            ny /= norm
            amin, amax = np.inf, -np.inf
            for k in range(a.shape[0]):
                p = a[k, 0] * nx + a[k, 1] * ny
                amin = min(amin, p)
                amax = max(amax, p)
            bmin, bmax = np.inf, -np.inf
            for k in range(b.shape[0]):
                p = b[k, 0] * nx + b[k, 1] * ny
                bmin = min(bmin, p)
                bmax = max(bmax, p)
            # Distance to push a out of b either way along this axis (also right when one
            # projection contains the other, where the length of the intersection is not).
            overlap = min(amax - bmin, bmax - amin)
            best = min(best, overlap)
    return best


@numba.njit(cache=True)
def polygon_distance(a: np.ndarray, b: np.ndarray) -> float:
    """Signed distance between convex polygons ``(Na, 2)`` and ``(Nb, 2)``."""
    overlap = _sat_overlap(a, b)
    if overlap >= 0.0:
        return -overlap
    best = np.inf
    for p, q in ((a, b), (b, a)):
        n = q.shape[0]
        for k in range(p.shape[0]):
            for i in range(n):
                j = (i + 1) % n
                d = point_segment_distance(p[k, 0], p[k, 1], q[i, 0], q[i, 1], q[j, 0], q[j, 1])
                best = min(best, d)
    return best


@numba.njit(cache=True)
def circle_polygon_distance(cx: float, cy: float, radius: float, poly: np.ndarray) -> float:
    """Signed distance between a circle and a convex CCW polygon ``(N, 2)``."""
    n = poly.shape[0]
    inside = True
    edge = np.inf
    for i in range(n):
        j = (i + 1) % n
        ex, ey = poly[j, 0] - poly[i, 0], poly[j, 1] - poly[i, 1]
        if ex * (cy - poly[i, 1]) - ey * (cx - poly[i, 0]) < 0.0:
            inside = False
        edge = min(edge, point_segment_distance(cx, cy, poly[i, 0], poly[i, 1], poly[j, 0],
                                                poly[j, 1]))
    if inside:
        return -(edge + radius)
    return edge - radius


@numba.njit(cache=True)
def _hull_clearance(hull: np.ndarray, polys: np.ndarray, circles: np.ndarray) -> float:
    best = np.inf
    for i in range(polys.shape[0]):
        best = min(best, polygon_distance(hull, polys[i]))
    for i in range(circles.shape[0]):
        best = min(best, circle_polygon_distance(circles[i, 0], circles[i, 1], circles[i, 2],
                                                 hull))
    return best


@numba.njit(cache=True)
def _pose_clearance(x: float, y: float, psi: float, hl: float, hw: float, polys: np.ndarray,
                    circles: np.ndarray) -> float:
    """:func:`_hull_clearance` of the hull at ``(x, y, psi)``: one compiled call a step."""
    return _hull_clearance(_hull_corners(x, y, psi, hl, hw), polys, circles)


class CollisionChecker:
    """Exact hull-vs-world clearance for a fixed world (geometry cached once);
    ``obstacles_only``: to the obstacles, not the berth's walls."""

    def __init__(self, world: World, params: VesselParams | None = None, *,
                 obstacles_only: bool = False) -> None:
        self.world = world
        self.params = params or VesselParams()
        polys = world.polygon_array()
        if obstacles_only:  # leave out the berth's walls (the first rows)
            polys = polys[len(world.walls):]
        self._polys = np.ascontiguousarray(polys, dtype=np.float64)
        self._circles = np.ascontiguousarray(world.circle_array(), dtype=np.float64)

    def clearance(self, pose) -> float:
        """Least signed distance [m] between the hull at ``pose`` and any obstacle
        (``inf`` in an empty world)."""
        pose = np.asarray(pose, dtype=float)
        if pose.shape[-1] < 3:
            raise ValueError(f"pose must be finite (x, y, psi), got {pose!r}")
        x, y, psi = float(pose[0]), float(pose[1]), float(pose[2])
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(psi)):
            raise ValueError(f"pose must be finite (x, y, psi), got {pose!r}")
        return float(_pose_clearance(x, y, psi, self.params.length / 2, self.params.beam / 2,
                                     self._polys, self._circles))

    def collides(self, pose) -> bool:
        """True when the hull touches or overlaps any obstacle."""
        return self.clearance(pose) <= 0.0
