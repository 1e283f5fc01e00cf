"""What one MPPI controller call returns besides the thrust (:class:`MPPIStep`) and how it
reads its target (:func:`dock_pose`); split from :mod:`mppidock.control.mppi`, which still
exports both names."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass
class MPPIStep:
    """Diagnostics of the last controller call (for plots and logs)."""

    action: np.ndarray  # (4,) applied command [N]
    nominal: np.ndarray  # (T, 4) U* before the shift
    costs: np.ndarray  # (K,)
    weights: np.ndarray  # (K,)
    terms: np.ndarray  # (N_TERMS,) weight-averaged per-term cost
    temperature: float
    ess: float
    sigma: float  # N, exploration std used
    rollouts: np.ndarray | None  # (n, T + 1, 3) sampled rollout poses, lowest cost first
    disturbance: np.ndarray  # (5,) disturbance estimate used in the rollouts
    obstacle_cells: int = 0  # obstacle cells in the controller's map (0: none seen)


def dock_pose(dock) -> np.ndarray | None:
    """``(3,)`` dock pose from a DockEstimate-like object, a (3,) array, or None (no dock).

    Raises
    ------
    ValueError
        An estimate whose status is not one of ``none``, ``partial``, ``full``; an estimate
        that claims a dock (``partial`` / ``full``) with a non-finite center or heading; a
        pose that is not three finite numbers. Such a target is a bug upstream (perception
        promises a finite pose with every dock it reports), so it is refused rather than
        taken as "no dock": holding zero thrust would hide the bug as a drifting vessel,
        while the error ends the episode as outcome ``error`` with this message.
    TypeError
        Anything else (``dock`` must be a DockEstimate, a pose or None).
    """
    from mppidock.perception.estimate import STATUSES

    if dock is None:
        return None
    if hasattr(dock, "status"):
        if dock.status not in STATUSES:
            raise ValueError(f"dock estimate status must be one of {STATUSES}, got "
                             f"{dock.status!r}")
        if dock.status == "none":
            return None
        c = np.asarray(dock.center, dtype=float).reshape(-1)
        pose = np.array([c[0], c[1], float(dock.theta)]) if c.shape == (2,) else c
        if pose.shape != (3,) or not all(map(math.isfinite, pose.tolist())):
            raise ValueError(f"a {dock.status!r} dock estimate needs a finite center (2,) and "
                             f"theta, got center {c.tolist()} theta {dock.theta!r}")
        return pose
    if isinstance(dock, (str, bytes)) or not hasattr(dock, "__len__"):
        raise TypeError(f"dock must be a DockEstimate, a world pose (x, y, yaw) or None, got "
                        f"{type(dock).__name__} {dock!r}")
    arr = np.asarray(dock, dtype=float).reshape(-1)
    if arr.shape != (3,) or not all(map(math.isfinite, arr.tolist())):
        raise ValueError(f"dock must be a DockEstimate or three finite numbers (x, y, yaw), "
                         f"got {arr.tolist()}")
    return arr
