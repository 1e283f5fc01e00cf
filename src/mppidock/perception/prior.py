"""A rough expected berth pose given by the caller (``DockPerception(prior=...)``, issue
11's two-berth case): the gate that tells the berth wanted from other berths in view
(docs/perception.md, "Quays, moored boats and several berths"); and the pose the caller
already holds (``detect_dock(prefer=...)``) as the one reason a reading of too few walls is
still reported (``enough_walls``; docs/perception.md, "Single-wall readings")."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mppidock.perception.estimate import same_reading, wrap_angle


@dataclass(frozen=True)
class Prior:
    """A rough expected berth pose (e.g. from a chart): ``pose (3,)`` world ``(x, y, theta)``
    [m, m, rad], ``sigma_pos`` [m] and ``sigma_theta`` [rad] its uncertainty. A reading is
    this berth when its Mahalanobis distance squared is within ``gate`` (chi2, 3 dof)."""

    pose: np.ndarray
    sigma_pos: float
    sigma_theta: float
    gate: float = 16.27  # chi2(3 dof) at 0.999, as track_gate_chi2

    def __post_init__(self) -> None:
        p = np.asarray(self.pose, dtype=float).reshape(-1)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ValueError(f"prior must be a finite (x, y, theta), got {self.pose!r}")
        object.__setattr__(self, "pose", p)
        for name in ("sigma_pos", "sigma_theta", "gate"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
                    or v <= 0:
                raise ValueError(f"prior_sigma: {name} must be a finite number > 0, got {v!r}")

    def d2(self, center, theta: float) -> float:
        dx, dy = float(center[0]) - self.pose[0], float(center[1]) - self.pose[1]
        dt = float(wrap_angle(theta - self.pose[2]))
        return (dx * dx + dy * dy) / self.sigma_pos ** 2 + dt * dt / self.sigma_theta ** 2

    def admits(self, center, theta: float) -> bool:
        return self.d2(center, theta) <= self.gate


def enough_walls(scored: list, least: int, prefer=None) -> list:
    """``scored`` (``detect_dock``'s ``(hypothesis, ...)`` tuples) without the readings fitted
    to fewer than ``least`` walls (``PerceptionConfig.report_min_walls``), unless one of
    those matches ``prefer`` (the pose the caller holds, ``same_reading``): then all are
    kept, so that the reading is reported with the alternatives the scan leaves it, as
    without the option."""
    few = [hl[0] for hl in scored if hl[0].n_walls < least]
    if not few:
        return scored
    if prefer is not None and any(
            same_reading(h.center, h.theta, prefer[:2], float(prefer[2])) for h in few):
        return scored
    return [hl for hl in scored if hl[0].n_walls >= least]
