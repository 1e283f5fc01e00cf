"""Configuration: one frozen dataclass per component, the paper's values as defaults.

Every physical constant carries its unit and its source. Overrides happen only at the edge
(CLI flags, a TOML file) through :func:`dataclasses.replace`; unknown keys raise
``ValueError`` naming the key.

Sources
-------
paper
    Vijayakumar, Atmanand, Somayajula, "Model Predictive Path Integral Docking of Fully
    Actuated Surface Vessel" (arXiv 2501.09668).
ref code
    The authors' published code (``QuarterRoboatDynamics``, ``dockbay.urdf``), figures as
    listed in the project's reference sheet.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np


def _check_finite(name: str, value: float) -> None:
    if not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number, got {value!r}")


def _check_positive(name: str, value: float, allow_zero: bool = False) -> None:
    _check_finite(name, value)
    if value < 0 or (value == 0 and not allow_zero):
        expected = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name} must be {expected}, got {value!r}")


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

    def __post_init__(self) -> None:
        if self.integrator not in ("rk4", "euler"):
            raise ValueError(f"integrator must be 'rk4' or 'euler', got {self.integrator!r}")
        if not isinstance(self.substeps, int) or self.substeps < 1:
            raise ValueError(f"substeps must be an integer >= 1, got {self.substeps!r}")
        _check_positive("thruster_lag_s", self.thruster_lag_s, allow_zero=True)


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


@dataclass(frozen=True)
class DockConfig:
    """U-shaped berth (paper "Physical Environment"; mppidock's default berth, dock frame:
    origin at the dock center, +x into the berth toward the back wall, open face at -x)."""

    x: float = 10.0  # m, world frame (paper)
    y: float = -5.0  # m, world frame (paper)
    yaw: float = 0.0  # rad, world frame
    width: float = 4.0  # m, between side-wall center lines (paper "Dock width")
    depth: float = 4.0  # m, open face to back-wall center line (ref code dockbay.urdf)
    wall_thickness: float = 0.1  # m (paper)
    entry_offset: float = 2.0  # m, entry point out from the center through the open face (paper)
    safety_zone: float = 3.5  # m, safety clearance zone radius from the center (paper)

    def __post_init__(self) -> None:
        for name in ("x", "y", "yaw"):
            _check_finite(name, getattr(self, name))
        for name in ("width", "depth", "wall_thickness", "safety_zone"):
            _check_positive(name, getattr(self, name))
        _check_positive("entry_offset", self.entry_offset, allow_zero=True)
        if self.wall_thickness >= self.width / 2:
            raise ValueError(
                f"wall_thickness ({self.wall_thickness}) must be below half the width "
                f"({self.width / 2})"
            )

    @property
    def pose(self) -> np.ndarray:
        """``(3,)`` world pose ``[x, y, yaw]`` of the dock center."""
        return np.array([self.x, self.y, self.yaw])


@dataclass(frozen=True)
class LidarConfig:
    """2D LiDAR at the vessel center (paper "Sensor Simulation")."""

    n_beams: int = 3600  # 0.1 deg resolution (paper)
    max_range: float = 50.0  # m (paper)
    noise_sigma: float = 0.1  # m, Gaussian range noise (paper)
    rate_hz: float = 5.0  # Hz (paper)
    mount_height: float = 0.3  # m above the water (PyBullet rays; the 2D world ignores it)

    def __post_init__(self) -> None:
        if not isinstance(self.n_beams, int) or self.n_beams < 1:
            raise ValueError(f"n_beams must be an integer >= 1, got {self.n_beams!r}")
        _check_positive("max_range", self.max_range)
        _check_positive("noise_sigma", self.noise_sigma, allow_zero=True)
        _check_positive("rate_hz", self.rate_hz)
        _check_positive("mount_height", self.mount_height, allow_zero=True)


@dataclass(frozen=True)
class SimConfig:
    """Episode timing."""

    dt: float = 0.1  # s, control period, 10 Hz (ref code)
    duration: float = 150.0  # s, episode time limit
    hold_s: float = 10.0  # s, a dock counts once held this long (VRX docking task)

    def __post_init__(self) -> None:
        for name in ("dt", "duration", "hold_s"):
            _check_positive(name, getattr(self, name))


def _fields_to_dict(obj: Any) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            out[f.name] = _fields_to_dict(value)
        elif isinstance(value, tuple):
            out[f.name] = list(value)
        else:
            out[f.name] = value
    return out


def to_dict(obj: Any) -> dict[str, Any]:
    """Nested plain dict of a (nested) configuration dataclass."""
    return _fields_to_dict(obj)


def override(obj: Any, values: dict[str, Any], where: str = "") -> Any:
    """Return a copy of dataclass ``obj`` with ``values`` applied (nested dicts recurse).

    Raises
    ------
    ValueError
        On an unknown key (named with its dotted path) or a value of the wrong kind.
    """
    names = {f.name: f for f in dataclasses.fields(obj)}
    changes: dict[str, Any] = {}
    for key, value in values.items():
        path = f"{where}.{key}" if where else key
        if key not in names:
            raise ValueError(
                f"unknown configuration key {path!r}; expected one of {sorted(names)}"
            )
        current = getattr(obj, key)
        if dataclasses.is_dataclass(current):
            if not isinstance(value, dict):
                raise ValueError(f"{path} must be a table, got {value!r}")
            changes[key] = override(current, value, path)
        elif isinstance(current, bool):
            if not isinstance(value, bool):
                raise ValueError(f"{path} must be true or false, got {value!r}")
            changes[key] = value
        elif isinstance(current, int) and not isinstance(current, bool):
            if isinstance(value, bool) or not isinstance(value, int):
                raise ValueError(f"{path} must be an integer, got {value!r}")
            changes[key] = value
        elif isinstance(current, float):
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"{path} must be a number, got {value!r}")
            changes[key] = float(value)
        elif isinstance(current, str):
            if not isinstance(value, str):
                raise ValueError(f"{path} must be a string, got {value!r}")
            changes[key] = value
        elif isinstance(current, tuple):
            if not isinstance(value, (list, tuple)):
                raise ValueError(f"{path} must be a list, got {value!r}")
            changes[key] = tuple(value)
        else:
            changes[key] = value
    try:
        return dataclasses.replace(obj, **changes)
    except ValueError as exc:
        raise ValueError(f"{where + ': ' if where else ''}{exc}") from None


def to_toml(values: dict[str, Any]) -> str:
    """Render a nested dict of scalars / lists as TOML (tables for nested dicts)."""

    def scalar(v: Any) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, (int, float)):
            if isinstance(v, float) and not math.isfinite(v):
                return "inf" if v > 0 else ("-inf" if v < 0 else "nan")
            return repr(v)
        if isinstance(v, str):
            return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(scalar(x) for x in v) + "]"
        raise TypeError(f"cannot render {v!r} as TOML")

    lines: list[str] = []

    def table(prefix: str, d: dict[str, Any]) -> None:
        plain = {k: v for k, v in d.items() if not isinstance(v, dict)}
        nested = {k: v for k, v in d.items() if isinstance(v, dict)}
        if prefix and plain:
            lines.append(f"[{prefix}]")
        for k, v in plain.items():
            lines.append(f"{k} = {scalar(v)}")
        if plain:
            lines.append("")
        for k, v in nested.items():
            table(f"{prefix}.{k}" if prefix else k, v)

    table("", values)
    return "\n".join(lines).rstrip() + "\n"


__all__ = [
    "VesselParams",
    "PlantOptions",
    "Disturbance",
    "DockConfig",
    "LidarConfig",
    "SimConfig",
    "to_dict",
    "override",
    "to_toml",
]
