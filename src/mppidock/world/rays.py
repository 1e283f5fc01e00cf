"""The one ray-segment and ray-circle intersection, for the compiled LiDAR casters
(:func:`mppidock.sensors.lidar.cast_rays`, :func:`~mppidock.sensors.lidar.cast_beams`) and
the U fit's scoring (:mod:`mppidock.perception.uscore`), which casts the same beams against
a hypothesis."""

from __future__ import annotations

import math

import numba


@numba.njit(cache=True, inline="always")
def ray_segment(segs, j: int, ox: float, oy: float, dx: float, dy: float):
    """Where the ray from ``(ox, oy)`` along the unit direction ``(dx, dy)`` crosses the
    line of segment ``segs[j] = [x0, y0, x1, y1]``: ``(t, s)``, ``t`` the distance along the
    ray [m] and ``s`` the position along the segment (0 at its start, 1 at its end). It hits
    the segment when ``t >= 0`` and ``0 <= s <= 1``; parallel lines give ``(-1, -1)``."""
    px, py = segs[j, 0] - ox, segs[j, 1] - oy
    ex, ey = segs[j, 2] - segs[j, 0], segs[j, 3] - segs[j, 1]
    den = dx * ey - dy * ex
    if den == 0.0:
        return -1.0, -1.0
    return (px * ey - py * ex) / den, (px * dy - py * dx) / den


@numba.njit(cache=True, inline="always")
def ray_circle(circles, j: int, ox: float, oy: float, dx: float, dy: float) -> float:
    """Distance [m] along the ray from ``(ox, oy)`` along the unit direction ``(dx, dy)`` to
    where it first meets circle ``circles[j] = [x, y, r]`` at or after its start (the far
    crossing from inside the circle); ``-1`` where it misses."""
    cx, cy, rad = circles[j, 0] - ox, circles[j, 1] - oy, circles[j, 2]
    b = cx * dx + cy * dy
    disc = b * b - (cx * cx + cy * cy - rad * rad)
    if disc < 0.0:
        return -1.0
    sq = math.sqrt(disc)
    t = b - sq
    if t < 0.0:
        t = b + sq
    return t
