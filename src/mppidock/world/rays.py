"""The one ray-segment and ray-circle intersection, for the compiled LiDAR casters
(:func:`mppidock.sensors.lidar.cast_rays`, :func:`~mppidock.sensors.lidar.cast_beams`) and
the U fit's scoring (:mod:`mppidock.perception.uscore`), which casts the same beams against
a hypothesis."""

from __future__ import annotations

import math

import numba
import numpy as np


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


@numba.njit(cache=True)
def segment_terms(segs, ox: float, oy: float):
    """The parts of :func:`ray_segment` that do not depend on the ray's direction, for
    casting many rays from one origin ``(ox, oy)`` against few segments: per segment
    ``[px, py, ex, ey, px ey - py ex]`` (start relative to the origin, the edge vector, the
    distance's numerator), ``(S, 5)``, computed as :func:`ray_segment` computes them."""
    out = np.empty((segs.shape[0], 5))
    for j in range(segs.shape[0]):
        px, py = segs[j, 0] - ox, segs[j, 1] - oy
        ex, ey = segs[j, 2] - segs[j, 0], segs[j, 3] - segs[j, 1]
        out[j, 0], out[j, 1], out[j, 2], out[j, 3] = px, py, ex, ey
        out[j, 4] = px * ey - py * ex
    return out


@numba.njit(cache=True, inline="always")
def nearest_segment_from(terms, dx: float, dy: float):
    """The nearest hit of the ray along ``(dx, dy)`` on the segments of
    :func:`segment_terms`' ``terms``: ``(t, j, s)`` of the first ``j`` of least ``t`` among
    the segments :func:`ray_segment` hits (``t >= 0``, ``0 <= s <= 1``, the same operations
    with the direction-free ones made once); ``(inf, -1, 0)`` where it hits none. ``s`` is
    divided out only for a ``t`` that would be the nearest yet (the conditions are all
    tested, in another order)."""
    best = np.inf
    bj = -1
    bs = 0.0
    for j in range(terms.shape[0]):
        px, py, ex, ey, num = terms[j, 0], terms[j, 1], terms[j, 2], terms[j, 3], terms[j, 4]
        den = dx * ey - dy * ex
        if den == 0.0:
            continue  # parallel: ray_segment's (-1, -1), no hit
        t = num / den
        if not (t >= 0.0 and t < best):
            continue
        s = (px * dy - py * dx) / den
        if 0.0 <= s <= 1.0:
            best = t
            bj = j
            bs = s
    return best, bj, bs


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
