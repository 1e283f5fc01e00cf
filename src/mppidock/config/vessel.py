"""The vessel: its parameters, the plant's options and the disturbances.

Part of :mod:`mppidock.config` (import from there)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mppidock import bounds
from mppidock.config.checks import _check_finite, _check_positive


@dataclass(frozen=True)
class VesselParams:
    """Fossen 3-DOF model of the paper's quarter-scale fully actuated vessel.

    ``M nu_dot + C(nu) nu + D(nu) nu = B f + tau_d`` with ``M`` rigid body plus added mass.
    """

    m11: float = 12.0  # kg, surge mass incl. added mass (ref code)
    m22: float = 24.0  # kg, sway mass incl. added mass (ref code)
    m33: float = 1.5  # kg m^2, yaw inertia incl. added inertia (ref code)
    d11: float = 6.0  # N s/m, linear surge damping (ref code; the paper's N)
    d22: float = 8.0  # N s/m, linear sway damping (ref code)
    d33: float = 1.35  # N m s, linear yaw damping (ref code)
    # Quadratic damping D_q = diag(d11q |u|, d22q |v|, d33q |r|); off by default (the ref code
    # has none). Typical values for a 1 m hull if enabled: ~5 N s^2/m^2.
    d11q: float = 0.0  # N s^2/m^2
    d22q: float = 0.0  # N s^2/m^2
    d33q: float = 0.0  # N m s^2
    thruster_arm_a: float = 0.45  # m, spacing of the two surge thrusters (ref code B matrix)
    thruster_arm_b: float = 0.90  # m, spacing of the two sway thrusters (ref code B matrix)
    thrust_min: float = -6.0  # N, per thruster (ref code)
    thrust_max: float = 6.0  # N, per thruster (ref code)
    length: float = 1.0  # m, hull length (paper)
    beam: float = 0.5  # m, hull width (paper)

    def __post_init__(self) -> None:
        for name in ("m11", "m22", "m33", "length", "beam"):
            _check_positive(name, getattr(self, name))
        for name in ("d11", "d22", "d33", "d11q", "d22q", "d33q", "thruster_arm_a",
                     "thruster_arm_b"):
            _check_positive(name, getattr(self, name), allow_zero=True)
        _check_finite("thrust_min", self.thrust_min)
        _check_finite("thrust_max", self.thrust_max)
        if self.thrust_min >= self.thrust_max:
            raise ValueError(
                f"thrust_min ({self.thrust_min}) must be below thrust_max ({self.thrust_max})"
            )


@dataclass(frozen=True)
class PlantOptions:
    """How the simulator's plant differs from the controller's model (all off by default)."""

    integrator: str = "rk4"  # "rk4" or "euler"
    substeps: int = 4  # integrator sub-steps per control step
    thruster_lag_s: float = 0.0  # s, first-order thruster time constant (Fossen's Otter: ~0.1)
    # N/s, largest change of each thruster's applied thrust per second (0: off). A real
    # thruster cannot step its thrust: an electric motor's propeller spins up over ~0.1-0.3 s
    # (docs/model.md, "Thrust-rate limit"); for this 6 N thruster ~20-60 N/s.
    thrust_rate_limit: float = 0.0

    def __post_init__(self) -> None:
        if self.integrator not in ("rk4", "euler"):
            raise ValueError(f"integrator must be 'rk4' or 'euler', got {self.integrator!r}")
        if (not isinstance(self.substeps, int) or self.substeps < 1
                or self.substeps > bounds.MAX_SUBSTEPS):
            raise ValueError(f"substeps must be an integer in [1, {bounds.MAX_SUBSTEPS}], "
                             f"got {self.substeps!r}")
        _check_positive("thruster_lag_s", self.thruster_lag_s, allow_zero=True)
        _check_positive("thrust_rate_limit", self.thrust_rate_limit, allow_zero=True)


@dataclass(frozen=True)
class Disturbance:
    """Constant current and steady wind force, world frame (directions in radians, the
    direction the current flows / the wind force pushes toward, CCW from +x)."""

    current_speed: float = 0.0  # m/s
    current_dir: float = 0.0  # rad
    wind_force: float = 0.0  # N
    wind_dir: float = 0.0  # rad

    def __post_init__(self) -> None:
        _check_positive("current_speed", self.current_speed, allow_zero=True)
        _check_positive("wind_force", self.wind_force, allow_zero=True)
        _check_finite("current_dir", self.current_dir)
        _check_finite("wind_dir", self.wind_dir)

    def vector(self) -> np.ndarray:
        """``(5,)`` = current (vx, vy) [m/s], wind force (Fx, Fy) [N], moment [N m], world."""
        return np.array([
            self.current_speed * math.cos(self.current_dir),
            self.current_speed * math.sin(self.current_dir),
            self.wind_force * math.cos(self.wind_dir),
            self.wind_force * math.sin(self.wind_dir),
            0.0,
        ])
