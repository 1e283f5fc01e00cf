"""2D 360-degree LiDAR (paper "Sensor Simulation") with an embedded ray caster.

Beam ``i`` points at ``angles[i] = -pi + i * 2 pi / n_beams`` in the vessel frame (0 is the
bow, counter-clockwise positive). A beam that hits nothing within ``max_range`` reports
``inf``; so does a hit whose noisy range exceeds ``max_range``. Gaussian noise is drawn for
all beams (hit or not) so the random stream does not depend on the scene; so are the
optional failure modes (range-proportional noise, dropout, spray: :func:`add_noise`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from mppidock.config import LidarConfig
from mppidock.world.geometry import World
from mppidock.world.rays import ray_circle, ray_segment


@dataclass(frozen=True)
class Scan:
    """One LiDAR sweep.

    Attributes
    ----------
    ranges : ndarray, shape (N,)
        Measured ranges [m]; ``inf`` means no return.
    angles : ndarray, shape (N,)
        Beam angles in the vessel frame [rad].
    pose : ndarray, shape (3,)
        Sensor pose ``(x, y, psi)`` in the world frame at the time of the sweep.
    stamp : float
        Simulation time of the sweep [s].
    max_range : float
        Sensor maximum range [m].
    """

    ranges: np.ndarray
    angles: np.ndarray
    pose: np.ndarray
    stamp: float
    max_range: float

    def __post_init__(self) -> None:
        # (arrays as they are: np.asarray of an ndarray is the array itself)
        r = self.ranges if type(self.ranges) is np.ndarray else np.asarray(self.ranges)
        a = self.angles if type(self.angles) is np.ndarray else np.asarray(self.angles)
        if r.ndim != 1 or a.ndim != 1 or r.shape != a.shape:
            raise ValueError(
                f"ranges and angles must be 1-D arrays of equal length, got {r.shape} and "
                f"{a.shape}"
            )
        if (self.pose.shape if type(self.pose) is np.ndarray
                else np.asarray(self.pose).shape) != (3,):
            raise ValueError(f"pose must have shape (3,), got {np.asarray(self.pose).shape}")

    def points_vessel(self) -> np.ndarray:
        """``(M, 2)`` finite returns as points in the vessel frame."""
        ok = np.isfinite(self.ranges) & (self.ranges <= self.max_range)
        r, a = self.ranges[ok], self.angles[ok]
        return np.column_stack([r * np.cos(a), r * np.sin(a)])

    def points_world(self) -> np.ndarray:
        """``(M, 2)`` finite returns in the world frame."""
        p = self.points_vessel()
        x, y, psi = self.pose
        c, s = math.cos(psi), math.sin(psi)
        return np.column_stack([x + c * p[:, 0] - s * p[:, 1], y + s * p[:, 0] + c * p[:, 1]])


def beam_angles(n_beams: int) -> np.ndarray:
    """``(n_beams,)`` vessel-frame beam angles covering ``[-pi, pi)``."""
    return -math.pi + np.arange(n_beams) * (2.0 * math.pi / n_beams)


@numba.njit(cache=True)
def cast_rays(ox: float, oy: float, psi: float, angles: np.ndarray, segments: np.ndarray,
              circles: np.ndarray, max_range: float) -> np.ndarray:
    """Noise-free ranges ``(N,)`` from ``(ox, oy)``; ``inf`` where nothing is hit.

    ``segments`` is ``(S, 4)`` ``[x0, y0, x1, y1]``, ``circles`` ``(C, 3)`` ``[x, y, r]``.
    """
    n = angles.shape[0]
    out = np.empty(n)
    for i in range(n):
        a = psi + angles[i]
        dx, dy = math.cos(a), math.sin(a)
        best = np.inf
        for j in range(segments.shape[0]):
            t, s = ray_segment(segments, j, ox, oy, dx, dy)
            if t >= 0.0 and 0.0 <= s <= 1.0 and t < best:
                best = t
        for j in range(circles.shape[0]):
            t = ray_circle(circles, j, ox, oy, dx, dy)
            if t >= 0.0 and t < best:
                best = t
        out[i] = best if best <= max_range else np.inf
    return out


# rad: how far outside a wall's angular extent (seen from the sensor) a beam is still cast
# against it in :func:`cast_beams` (two beam spacings are added): floating-point rounding of
# the beam and wall directions is ~1e-15 rad, so a beam passed over misses the wall by far
CULL_MARGIN = 1e-6
# m: a sensor this close to a wall (or inside a circle, or seeing a wall over nearly half a
# turn) casts every beam against it, as cast_rays does
_CULL_NEAR = 1e-6


@numba.njit(cache=True)
def _mark(cand: np.ndarray, hit: np.ndarray, col: int, lo: float, width: float,
          start: float, step: float) -> None:
    """Flag, in column ``col`` of ``cand`` (n_beams, k), the beams whose world direction
    lies within ``[lo, lo + width]`` widened by :data:`CULL_MARGIN` and two beam spacings
    (beam ``i`` points at ``start + i step``), and the same beams in ``hit`` (n_beams,):
    some wall is to be tested against them."""
    n = cand.shape[0]
    two_pi = 2.0 * math.pi
    rel = (lo - CULL_MARGIN - start) % two_pi
    first = int(math.floor(rel / step)) - 2
    last = int(math.ceil((rel + width + 2.0 * CULL_MARGIN) / step)) + 2
    if last - first + 1 >= n:
        for i in range(n):
            cand[i, col] = 1
            hit[i] = 1
        return
    for k in range(first, last + 1):
        cand[k % n, col] = 1
        hit[k % n] = 1


@numba.njit(cache=True)
def cast_beams(ox: float, oy: float, psi: float, angles: np.ndarray, segments: np.ndarray,
               circles: np.ndarray, max_range: float) -> np.ndarray:
    """:func:`cast_rays` for the evenly spaced beams of :func:`beam_angles` (``angles``
    must be them): the same ranges, bit for bit, with each wall and circle tested only
    against the beams within its angular extent as seen from ``(ox, oy)`` (widened by
    :data:`CULL_MARGIN` and two beam spacings; where the sensor is within ``_CULL_NEAR``
    of a wall or inside a circle, against every beam). A beam passed over would have
    missed that wall (its crossing of the wall's line lies outside the wall or behind the
    sensor), and a beam with no wall within reach reads ``inf`` without its direction
    computed: the walls a beam is tested against, in their order, give the same least
    distance as all of them."""
    n = angles.shape[0]
    ns, nc = segments.shape[0], circles.shape[0]
    step = 2.0 * math.pi / n
    start = psi + angles[0]
    cand = np.zeros((n, ns + nc), dtype=np.uint8)
    hit = np.zeros(n, dtype=np.uint8)  # any of the beam's row of cand set
    for j in range(ns):
        x0, y0 = segments[j, 0] - ox, segments[j, 1] - oy
        x1, y1 = segments[j, 2] - ox, segments[j, 3] - oy
        ex, ey = x1 - x0, y1 - y0
        ll = ex * ex + ey * ey
        u = 0.0 if ll == 0.0 else min(1.0, max(0.0, -(x0 * ex + y0 * ey) / ll))
        near = math.hypot(x0 + u * ex, y0 + u * ey)  # the sensor's distance to the wall
        a0, a1 = math.atan2(y0, x0), math.atan2(y1, x1)
        diff = a1 - a0  # the turn from a0 to a1, within [-pi, pi]
        if diff > math.pi:
            diff -= 2.0 * math.pi
        elif diff < -math.pi:
            diff += 2.0 * math.pi
        if near <= _CULL_NEAR * (1.0 + math.sqrt(ll)) or abs(diff) >= math.pi - 1e-3:
            for i in range(n):
                cand[i, j] = 1
                hit[i] = 1
        elif diff >= 0.0:
            _mark(cand, hit, j, a0, diff, start, step)
        else:
            _mark(cand, hit, j, a1, -diff, start, step)
    for j in range(nc):
        cx, cy, rad = circles[j, 0] - ox, circles[j, 1] - oy, circles[j, 2]
        d = math.hypot(cx, cy)
        if d <= rad + _CULL_NEAR or rad >= 0.999 * d:
            for i in range(n):
                cand[i, ns + j] = 1
                hit[i] = 1
        else:
            half = math.asin(rad / d)
            _mark(cand, hit, ns + j, math.atan2(cy, cx) - half, 2.0 * half, start, step)
    out = np.empty(n)
    for i in range(n):
        if not hit[i]:
            out[i] = np.inf
            continue
        a = psi + angles[i]
        dx, dy = math.cos(a), math.sin(a)
        best = np.inf
        for j in range(ns):
            if not cand[i, j]:
                continue
            t, s = ray_segment(segments, j, ox, oy, dx, dy)
            if t >= 0.0 and 0.0 <= s <= 1.0 and t < best:
                best = t
        for j in range(nc):
            if not cand[i, ns + j]:
                continue
            t = ray_circle(circles, j, ox, oy, dx, dy)
            if t >= 0.0 and t < best:
                best = t
        out[i] = best if best <= max_range else np.inf
    return out


class Lidar:
    """Embedded 2D ray-casting LiDAR for a fixed world."""

    def __init__(self, world: World, config: LidarConfig | None = None) -> None:
        self.config = config or LidarConfig()
        self.world = world
        self.angles = beam_angles(self.config.n_beams)
        self._segments = np.ascontiguousarray(world.segment_array(), dtype=np.float64)
        self._circles = np.ascontiguousarray(world.circle_array(), dtype=np.float64)

    def cast(self, pose) -> np.ndarray:
        """Noise-free ``(N,)`` ranges from the sensor at world ``pose = (x, y, psi)``."""
        pose = _check_pose(pose)
        return cast_beams(pose[0], pose[1], pose[2], self.angles, self._segments,
                          self._circles, self.config.max_range)

    def scan(self, pose, stamp: float, rng: np.random.Generator,
             true_ranges: np.ndarray | None = None) -> Scan:
        """A noisy :class:`Scan` at ``pose``; noise comes from ``rng`` only.

        ``true_ranges`` lets another ray caster (the PyBullet backend) supply the noise-free
        ranges, so every backend shares this noise model.
        """
        pose = _check_pose(pose)
        true = self.cast(pose) if true_ranges is None else np.asarray(true_ranges, float)
        return add_noise(true, self.angles, pose, stamp, self.config, rng)


@numba.njit(cache=True)
def _noisy_ranges(true: np.ndarray, z: np.ndarray, sigma: float, per_m: float,
                  max_range: float) -> np.ndarray:
    """Step 1 of :func:`add_noise` beam by beam, the numbers of its numpy form:
    ``noise = z * sigma`` (``z * (sigma + per_m * r)`` with ``per_m > 0``, ``r`` the true
    range, 0 where it is not finite), ``np.maximum(true + noise, 0.0)`` (NaN kept; a zero
    reads +0.0, as numpy's vector loop gives it), ``inf`` where the true range is not
    finite or the noisy one exceeds ``max_range``."""
    n = true.shape[0]
    out = np.empty(n)
    for i in range(n):
        t = true[i]
        fin = math.isfinite(t)
        if per_m > 0.0:
            noise = z[i] * (sigma + per_m * (t if fin else 0.0))
        else:
            noise = z[i] * sigma
        r = t + noise
        if not (r > 0.0) and r == r:
            r = 0.0
        if not fin or r > max_range:
            r = np.inf
        out[i] = r
    return out


def add_noise(true_ranges: np.ndarray, angles: np.ndarray, pose: np.ndarray, stamp: float,
              config: LidarConfig, rng: np.random.Generator) -> Scan:
    """Apply the sensor model to noise-free ranges and wrap them in a Scan.

    1. Gaussian range noise, ``sigma = noise_sigma + noise_per_m * r`` (one standard normal
       draw per beam, hit or not); a noisy range beyond ``max_range`` reads ``inf``.
    2. ``dropout``: each beam independently has no return (``inf``) with this probability.
    3. ``spurious``: each beam independently returns from spray at a range uniform in
       ``[0, spurious_range)``, or its true return where that is nearer.

    Steps 2 and 3 draw from ``rng`` only when enabled (for every beam, whatever the scene),
    so the default sensor's random stream is the paper model's alone.
    """
    n = true_ranges.shape[0]
    # standard_normal(n): normal(0.0, 1.0, n)'s draws and numbers (0 + 1 z is z; a -0.0
    # draw, the one z it is not, reads the same once added to a range)
    z = rng.standard_normal(n)
    ranges = _noisy_ranges(np.ascontiguousarray(true_ranges, dtype=np.float64), z,
                           float(config.noise_sigma), float(config.noise_per_m),
                           float(config.max_range))
    if config.dropout > 0.0:
        ranges[rng.random(n) < config.dropout] = np.inf
    if config.spurious > 0.0:
        hit = rng.random(n) < config.spurious
        spray = rng.uniform(0.0, config.spurious_range, n)
        spray[spray > config.max_range] = np.inf
        ranges[hit] = np.minimum(ranges[hit], spray[hit])
    return Scan(ranges=ranges, angles=angles, pose=np.asarray(pose, float).copy(),
                stamp=float(stamp), max_range=config.max_range)


def _check_pose(pose) -> np.ndarray:
    p = np.asarray(pose, dtype=np.float64).reshape(-1)
    if p.shape[0] < 3:
        raise ValueError(f"pose must be (x, y, psi), got shape {p.shape}")
    p = p[:3]
    if not all(map(math.isfinite, p.tolist())):
        raise ValueError(f"pose must be finite, got {p.tolist()}")
    return p
