"""The observation's arrays of the docking environments (docs/gym.md, "Observation"): the
LiDAR's per-sector minima and the velocity and dock pose clipped to the space's bounds."""

from __future__ import annotations

import math

import numba
import numpy as np

from mppidock.envs.options import POSE_BOUND, VELOCITY_BOUND


@numba.njit(cache=True)
def _sector_minima_kernel(ranges: np.ndarray, max_range: float, sectors: int):
    """:func:`sector_minima` where every reading is positive: ``(minima, True)``; ``(_,
    False)`` when some reading is zero or negative (numpy's clip and min then decide
    between 0.0 and -0.0: left to them)."""
    n = ranges.shape[0]
    out = np.empty(sectors, dtype=np.float32)
    for k in range(sectors):
        lo = (k * n) // sectors
        hi = ((k + 1) * n) // sectors if k + 1 < sectors else n
        best = np.inf
        for i in range(lo, max(hi, lo + 1)):
            r = ranges[i]
            if not (np.isfinite(r) and r <= max_range):
                r = max_range
            if not r > 0.0:
                return out, False
            if r < best:
                best = r
        out[k] = np.float32(best)
    return out, True


def sector_minima(ranges: np.ndarray, max_range: float, sectors: int) -> np.ndarray:
    """The observation's ``lidar``: the least range of each of ``sectors`` runs of beams
    (beam ``(k N) // sectors`` opens sector ``k``), a beam with no return (``inf`` or NaN)
    or beyond ``max_range`` read as ``max_range``, clipped to ``[0, max_range]``, float32:
    ``np.minimum.reduceat`` of ``np.clip(np.where(...))``. Compiled where every reading
    is positive (a minimum picks one of its operands: the same number); numpy's own
    expression where one is zero or negative (its choice between 0.0 and -0.0)."""
    r = np.ascontiguousarray(ranges, dtype=float)
    mr = float(max_range)
    out, ok = _sector_minima_kernel(r, mr, sectors)
    if ok:
        return out
    r = np.where(np.isfinite(r) & (r <= mr), r, mr)  # inf / NaN: no return, max range
    r = np.clip(r, 0.0, mr)
    edges = (np.arange(sectors) * r.shape[0]) // sectors
    return np.minimum.reduceat(r, edges).astype(np.float32)


def _clip_velocity(state: np.ndarray) -> np.ndarray:
    """The observation's ``velocity``: body velocities ``state[3:6]`` within the space's
    bounds, as float32 (``np.clip``'s numbers, on Python floats: no numpy call but the
    float32 array; ``min(max(v, lo), hi)`` keeps a NaN ``v`` as ``np.minimum`` and
    ``np.maximum`` do, since Python's ``max`` and ``min`` keep their first argument unless
    the second is greater / smaller)."""
    u, v, r = np.asarray(state, dtype=float)[3:6].tolist()
    b = VELOCITY_BOUND
    return np.array([min(max(u, -b), b), min(max(v, -b), b), min(max(r, -b), b)],
                    dtype=np.float32)


def _clip_pose(rel) -> np.ndarray:
    """The observation's ``dock_pose``: a vessel-frame pose ``(x, y, yaw)`` (an array or
    three floats) within the space's bounds (``+-POSE_BOUND`` m, yaw ``[-pi, pi]``), as
    float32 (on Python floats, as :func:`_clip_velocity`)."""
    x, y, a = rel.tolist() if isinstance(rel, np.ndarray) else rel
    b = POSE_BOUND
    return np.array([min(max(x, -b), b), min(max(y, -b), b),
                     min(max(min(max(a, -b), b), -math.pi), math.pi)], dtype=np.float32)
