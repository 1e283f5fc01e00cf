"""The one ray-segment intersection, for the compiled LiDAR caster
(:func:`mppidock.sensors.lidar.cast_rays`) and the U fit's scoring
(:mod:`mppidock.perception.uscore`), which casts the same beams against a hypothesis."""

from __future__ import annotations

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
