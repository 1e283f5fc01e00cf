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
    listed with their sources in docs/model.md and docs/mppi.md.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from mppidock import bounds
from mppidock.control.terms import COST_TERM_NAMES


def _check_finite(name: str, value: float) -> None:
    if not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number, got {value!r}")


def _check_positive(name: str, value: float, allow_zero: bool = False) -> None:
    _check_finite(name, value)
    if value < 0 or (value == 0 and not allow_zero):
        expected = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name} must be {expected}, got {value!r}")


def _check_range(name: str, value: float, lo: float, hi: float) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{name} must be a number in [{lo:g}, {hi:g}], got {value!r}")
    _check_finite(name, value)
    if not lo <= value <= hi:
        raise ValueError(f"{name} must be in [{lo:g}, {hi:g}], got {value!r}")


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
        if max(abs(self.x), abs(self.y)) > bounds.POSE_LIMIT_M:
            raise ValueError(f"x, y ({self.x:g}, {self.y:g}) must be at most "
                             f"{bounds.POSE_LIMIT_M:g} m from the origin in each")
        if abs(self.yaw) > bounds.YAW_LIMIT_RAD:
            raise ValueError(f"yaw must be within +-{bounds.YAW_LIMIT_RAD:.4g} rad (four "
                             f"turns), got {self.yaw!r}")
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
    noise_sigma: float = 0.1  # m, Gaussian range noise at zero range (paper)
    rate_hz: float = 5.0  # Hz (paper)
    mount_height: float = 0.3  # m above the water (PyBullet rays; the 2D world ignores it)
    # --- failure modes of a real sensor on the water (docs/perception.md, "The sensor");
    # all off by default, so the paper's sensor and every default result are unchanged ---
    # m/m, range noise grows with range: sigma(r) = noise_sigma + noise_per_m * r, in
    # [0, 0.1] (a 2D time-of-flight LiDAR's datasheet accuracy is typically quoted as a
    # constant plus a fraction of range)
    noise_per_m: float = 0.0
    dropout: float = 0.0  # -, fraction of beams with no return (inf), in [0, 1]
    # -, fraction of beams returning from spray at a random range uniform in
    # [0, spurious_range) (the nearer of that and the true return), in [0, 1]
    spurious: float = 0.0
    # m, > 0: spray returns lie closer than this (those beyond max_range read no return)
    spurious_range: float = 5.0

    def __post_init__(self) -> None:
        if (not isinstance(self.n_beams, int) or self.n_beams < 1
                or self.n_beams > bounds.MAX_BEAMS):
            raise ValueError(f"n_beams must be an integer in [1, {bounds.MAX_BEAMS}], got "
                             f"{self.n_beams!r}")
        _check_positive("max_range", self.max_range)
        _check_positive("noise_sigma", self.noise_sigma, allow_zero=True)
        _check_positive("rate_hz", self.rate_hz)
        _check_positive("mount_height", self.mount_height, allow_zero=True)
        _check_range("noise_per_m", self.noise_per_m, 0.0, 0.1)
        _check_range("dropout", self.dropout, 0.0, 1.0)
        _check_range("spurious", self.spurious, 0.0, 1.0)
        _check_positive("spurious_range", self.spurious_range)


@dataclass(frozen=True)
class SimConfig:
    """Episode timing."""

    dt: float = 0.1  # s, control period, 10 Hz (ref code)
    duration: float = 150.0  # s, episode time limit
    hold_s: float = 10.0  # s, a dock counts once held this long (VRX docking task)

    def __post_init__(self) -> None:
        for name in ("dt", "duration", "hold_s"):
            _check_positive(name, getattr(self, name))
        if self.dt < bounds.MIN_SIM_DT_S:
            raise ValueError(f"dt must be at least {bounds.MIN_SIM_DT_S:g} s, got {self.dt!r}")
        bounds.check_duration("duration", self.duration, self.dt)
        if self.hold_s > bounds.MAX_DURATION_S:
            raise ValueError(f"hold_s must be at most {bounds.MAX_DURATION_S:g} s, got "
                             f"{self.hold_s!r}")


INTEGRATORS = ("euler", "rk4")
FORMULATIONS = ("geodesic", "paper")
SPEED_PENALTIES = ("excess", "paper")
# COST_TERM_NAMES (imported above): the cost terms in their fixed order, declared in
# mppidock.control.terms.TERMS.


@dataclass(frozen=True)
class MPPIConfig:
    """Sampling controller settings (paper section III; defaults measured, see docs/mppi.md).

    The reference code used K = 500, T = 30, lambda = 0.1, Sigma = diag(6) N^2. mppidock's
    default keeps dt, Sigma and the limits and uses K = 1024, T = 50 (5 s look-ahead, enough
    to see around the dock; the compiled kernel makes this cheap).
    """

    samples: int = 1024  # K, number of sampled sequences
    horizon: int = 50  # T, steps of dt
    dt: float = 0.1  # s, rollout step = control period (ref code)
    temperature: float = 0.1  # lambda (ref code)
    noise_variance: float = 6.0  # N^2 per thruster, Sigma = diag(noise_variance) (ref code)
    noise_knots: int = 10  # noise drawn at this many knots per sequence, linearly interpolated
    # s, low-pass exploration noise (0: off, white knots): each knot's noise is first-order
    # filtered with time constant noise_lowpass_s across the knots, unit variance kept
    # (docs/mppi.md, "Smoothing"; mppidock.control.noise.lowpass_knots).
    noise_lowpass_s: float = 0.0
    # N/s, the thrust-rate limit in the rollouts (0: off): each sampled step's thrust is
    # clamped to within thrust_rate_limit * dt of the step before, as the plant's
    # PlantOptions.thrust_rate_limit applies it (set both to the same value).
    thrust_rate_limit: float = 0.0
    control_cost: float = 1.0  # gamma of the importance-sampling term lambda*gamma*u^T S^-1 eps
    null_sample: bool = True  # sample 0 is the nominal sequence itself (no noise)
    zero_sample: bool = True  # sample 1 is all-zero thrust (drift)
    adaptive_temperature: bool = True  # adapt lambda so the effective sample size is near target
    target_ess: float = 0.05  # fraction of K
    integrator: str = "euler"  # rollout integrator (ref code: forward Euler)
    # m: exploration noise scaled by min(1, d/radius) near the goal (chosen by campaign: 15
    # starts per family, eval seed 0, with and without 0.1 m/s current + 2 N wind: 7 m
    # docked front/side/behind in a median 28/44/73 s against 33/56/95 s with 3 m, same
    # success, zone speed <= 0.317 m/s; 10 m was no faster)
    goal_noise_radius: float = 7.0
    goal_noise_min: float = 0.1  # floor of that scale
    # Chatter: the two smoothing stages below, chosen by campaign (docs/mppi.md, "Smoothing":
    # 30 starts per family, eval seed 0, calm and with 0.1 m/s current + 2 N wind): the mean
    # command change per step 0.171 -> 0.043 N (calm) and 0.179 -> 0.045 N (current and
    # wind), 180 of 180 docked in both, docking times +2 to +3 %.
    smoothing: float = 0.5  # 0..1, exponential smoothing of the applied command (0: off)
    # Savitzky-Golay filter over U* with the applied history before the action is taken
    # (Nav2's MPPI controller does the same; docs/mppi.md step 10): window in control steps
    # (odd >= 3; 0: off) and polynomial order (< window).
    sg_window: int = 15
    sg_order: int = 2
    # Adaptive temperature: lambda is kept while the ESS is within (1 +- ess_tolerance) x
    # target, else multiplied by (target / ESS) ** temperature_rate and clipped to
    # [temperature_min, temperature_max], at most temperature_iterations times per call
    # (mppidock; the rate < 1 damps the step, the ESS is not linear in 1 / lambda).
    ess_tolerance: float = 0.3  # fraction of the target
    temperature_rate: float = 0.7
    temperature_min: float = 1e-4
    temperature_max: float = 1e4
    temperature_iterations: int = 8
    # Disturbance observer (mppidock): the body force / moment that explains the velocity
    # error of the model's one-step prediction, low-passed and fed into the rollouts.
    observer_gain: float = 0.05  # per step: ~2 s time constant at 10 Hz; rejects noise
    observer_substeps: int = 4  # RK4 sub-steps of the one-step prediction
    # Sanity bounds of the estimate: the force (each world axis) to this many times half
    # the thrust range (4 x 6 N = 24 N: four thrusters at full thrust), the moment in N m.
    observer_force_limit: float = 4.0
    observer_moment_limit: float = 2.0  # N m
    # Threads of the rollout kernel's parallel loops. Results depend on it at the rounding
    # level (each thread's share of the samples is vectorised on its own), so a seed's run
    # is only reproducible at the same count; 1 also keeps campaign workers off each other.
    threads: int = 1

    def __post_init__(self) -> None:
        if isinstance(self.samples, bool) or not isinstance(self.samples, int) or self.samples < 1:
            raise ValueError(f"samples (K) must be an integer >= 1, got {self.samples!r}")
        if isinstance(self.horizon, bool) or not isinstance(self.horizon, int) or self.horizon < 1:
            raise ValueError(f"horizon (T) must be an integer >= 1, got {self.horizon!r}")
        if (isinstance(self.noise_knots, bool) or not isinstance(self.noise_knots, int)
                or self.noise_knots < 1):
            raise ValueError(f"noise_knots must be an integer >= 1, got {self.noise_knots!r}")
        _check_positive("dt", self.dt)
        _check_positive("temperature (lambda)", self.temperature)
        _check_positive("noise_variance (Sigma must be positive definite)", self.noise_variance)
        _check_positive("control_cost", self.control_cost, allow_zero=True)
        _check_positive("target_ess", self.target_ess)
        if self.target_ess > 1:
            raise ValueError(f"target_ess must be in (0, 1], got {self.target_ess!r}")
        if self.integrator not in INTEGRATORS:
            raise ValueError(f"integrator must be one of {INTEGRATORS}, got {self.integrator!r}")
        _check_positive("goal_noise_radius", self.goal_noise_radius)
        _check_positive("goal_noise_min", self.goal_noise_min)
        if self.goal_noise_min > 1:
            raise ValueError(f"goal_noise_min must be in (0, 1], got {self.goal_noise_min!r}")
        _check_positive("noise_lowpass_s", self.noise_lowpass_s, allow_zero=True)
        _check_positive("thrust_rate_limit", self.thrust_rate_limit, allow_zero=True)
        _check_positive("smoothing", self.smoothing, allow_zero=True)
        if self.smoothing >= 1:
            raise ValueError(f"smoothing must be in [0, 1), got {self.smoothing!r}")
        if isinstance(self.threads, bool) or not isinstance(self.threads, int) or self.threads < 1:
            raise ValueError(f"threads must be an integer >= 1, got {self.threads!r}")
        for name in ("sg_window", "sg_order"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise ValueError(f"{name} must be an integer >= 0, got {v!r}")
        if self.sg_window and (self.sg_window < 3 or self.sg_window % 2 == 0
                               or self.sg_window > 2 * self.horizon + 1):
            raise ValueError(f"sg_window must be 0 (off) or odd in [3, 2 * horizon + 1], "
                             f"got {self.sg_window!r}")
        if self.sg_window and self.sg_order >= self.sg_window:
            raise ValueError(f"sg_order must be < sg_window ({self.sg_window}), got "
                             f"{self.sg_order!r}")
        need = bounds.rollout_bytes(self.samples, self.horizon, self.noise_knots)
        if need > bounds.MEMORY_LIMIT_BYTES:
            raise ValueError(
                f"samples = {self.samples} x horizon = {self.horizon} needs ~{bounds.gib(need)} "
                f"for the rollouts; expected at most {bounds.gib(bounds.MEMORY_LIMIT_BYTES)} "
                "(fewer samples or a shorter horizon)")
        _check_positive("ess_tolerance", self.ess_tolerance)
        if self.ess_tolerance >= 1:
            raise ValueError(f"ess_tolerance must be in (0, 1), got {self.ess_tolerance!r}")
        _check_positive("temperature_rate", self.temperature_rate)
        _check_positive("temperature_min", self.temperature_min)
        _check_positive("temperature_max", self.temperature_max)
        if self.temperature_min >= self.temperature_max:
            raise ValueError(f"temperature_min ({self.temperature_min}) must be below "
                             f"temperature_max ({self.temperature_max})")
        for name in ("temperature_iterations", "observer_substeps"):
            value = getattr(self, name)
            low = 0 if name == "temperature_iterations" else 1
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
            if value > bounds.MAX_SUBSTEPS:
                raise ValueError(f"{name} must be at most {bounds.MAX_SUBSTEPS}, got {value!r}")
        _check_positive("observer_gain", self.observer_gain, allow_zero=True)
        if self.observer_gain > 1:
            raise ValueError(f"observer_gain must be in [0, 1], got {self.observer_gain!r}")
        _check_positive("observer_force_limit", self.observer_force_limit, allow_zero=True)
        _check_positive("observer_moment_limit", self.observer_moment_limit, allow_zero=True)


@dataclass(frozen=True)
class CostConfig:
    """Docking cost: the paper's six terms (Table I) plus mppidock's documented additions.

    ``formulation = "paper"`` evaluates the terms as printed (straight-line goal and entrance
    distances, squared angle errors with hard switches at ``d_th``, two-sided speed term);
    ``"geodesic"`` (default) replaces straight-line distances by a fast-marching cost-to-go
    around the perceived walls and the hard switches by smooth blends (docs/costs.md).
    """

    formulation: str = "geodesic"
    # --- the paper's terms, Table I ---
    # Table I: 1.0. Doubled so the pull toward the berth keeps the vessel near the speed
    # limit rather than well below it under the stiff one-sided speed penalty.
    w_dock_goal: float = 2.0  # per m
    w_back: float = 0.08  # per m/s of backward surge (Table I)
    w_rot: float = 10.0  # per (rad/s)^2 (Table I)
    w_lat: float = 1.0  # per (m/s)^2 (Table I)
    # Table I: 5.0 (ref code 100). The one-sided "excess" form below needs a stiff weight or
    # the goal term outbids it (~0.5 m/s equilibrium at 5); the "paper" preset restores 5.
    w_max_speed: float = 5000.0  # per (m/s)^2
    v_max: float = 0.3  # m/s (Table I)
    w_goal_ori: float = 1.0  # per rad^2 (Table I)
    w_dock_heading: float = 3.0  # per rad^2 (Table I)
    w_dock_clear: float = 2.0  # (Table I), times the clearance level below
    d_crit: float = 0.25  # m (Table I)
    d_warn: float = 0.5  # m (Table I)
    # The clearance levels (Table I): clear_level_crit below d_crit, clear_level_warn below
    # d_warn; the geodesic formulation ramps continuously through them (docs/costs.md).
    clear_level_warn: float = 5.0
    clear_level_crit: float = 10.0
    d_th: float = 0.5  # m, heading / orientation switch distance (Table I)
    # Table I: 3.0. Off by default: the geodesic cost-to-go already routes through the open
    # face, and the paper's switch (on while the vessel is > 0.5 m from the entry) pulls a
    # vessel that is already inside the berth back out toward the entry point.
    w_dock_entrance: float = 0.0  # per m
    entrance_radius: float = 0.5  # m, entrance term off once this close to the entry (paper)
    speed_penalty: str = "excess"  # "paper": w (|v| - v_max)^2 ; "excess": w relu(|v|-v_max)^2
    # --- mppidock additions (0 disables; the "paper" preset sets them all to 0) ---
    v_max_far: float = 0.5  # m/s, speed limit well outside the safety zone (geodesic only)
    # The geodesic speed limit is v_max out to safety_zone + speed_ramp_offset from the dock
    # center (so the vessel has slowed down when it reaches the zone), then rises smoothly
    # to v_max_far over speed_ramp_length.
    speed_ramp_offset: float = 0.5  # m
    speed_ramp_length: float = 2.0  # m
    w_collision: float = 1000.0  # per step with the hull overlapping a perceived wall
    w_arrival: float = 10.0  # per (m/s)^2, speed near the berth (smooth, within arrival_radius)
    arrival_radius: float = 1.5  # m
    w_terminal: float = 10.0  # per m of cost-to-go at the end of the horizon
    w_hold: float = 15.0  # per (m, rad)^2 of pose error at the berth (smooth, inside hold_radius)
    hold_radius: float = 1.5  # m
    # per N^2 of thrust change between consecutive steps, summed over the thrusters (the
    # first step against the command applied before the call): smooth thrust (0: off)
    w_thrust_rate: float = 0.0
    blend_radius: float = 2.0  # m, heading -> dock-orientation blend distance (geodesic)
    grid_resolution: float = 0.1  # m, cost-to-go grid cell
    grid_half_extent: float = 20.0  # m, cost-to-go grid half size around the dock center
    inflation: float = 0.35  # m, walls inflated by this for the cost-to-go (half beam + margin)
    disabled_terms: tuple[str, ...] = ()  # names from COST_TERM_NAMES switched off
    # Obstacles the LiDAR sees (AvoidConfig's map): hull points against the map's distance
    # field, the same clearance levels as the walls, times this (mppidock, docs/costs.md;
    # ten times w_dock_clear: an obstacle's map distance is all the controller has, while a
    # wall also blocks the cost-to-go).
    w_obstacle_clear: float = 20.0

    def __post_init__(self) -> None:
        for name in self.disabled_terms:
            if name not in COST_TERM_NAMES:
                raise ValueError(
                    f"disabled_terms: unknown cost term {name!r}; expected any of "
                    f"{', '.join(COST_TERM_NAMES)}")
        if self.formulation not in FORMULATIONS:
            raise ValueError(
                f"formulation must be one of {FORMULATIONS}, got {self.formulation!r}")
        if self.speed_penalty not in SPEED_PENALTIES:
            raise ValueError(
                f"speed_penalty must be one of {SPEED_PENALTIES}, got {self.speed_penalty!r}")
        for f in dataclasses.fields(self):
            if f.name in ("formulation", "speed_penalty", "disabled_terms"):
                continue
            _check_positive(f.name, getattr(self, f.name), allow_zero=True)
        for name in ("grid_resolution", "grid_half_extent", "v_max", "arrival_radius",
                     "hold_radius", "blend_radius", "speed_ramp_length", "d_crit"):
            _check_positive(name, getattr(self, name))
        if self.d_crit >= self.d_warn:
            raise ValueError(f"d_crit ({self.d_crit}) must be below d_warn ({self.d_warn})")
        need = bounds.grid_bytes(self.grid_half_extent, self.grid_resolution)
        if need > bounds.MEMORY_LIMIT_BYTES:
            cells = bounds.grid_cells(self.grid_half_extent, self.grid_resolution)
            raise ValueError(
                f"grid_half_extent = {self.grid_half_extent:g} m at grid_resolution = "
                f"{self.grid_resolution:g} m is {cells:.3g} cells, ~{bounds.gib(need)} to "
                f"build; expected at most {bounds.gib(bounds.MEMORY_LIMIT_BYTES)} (a coarser "
                "grid_resolution or a smaller grid_half_extent)")
        if self.clear_level_warn > self.clear_level_crit:
            raise ValueError(f"clear_level_warn ({self.clear_level_warn}) must not exceed "
                             f"clear_level_crit ({self.clear_level_crit})")


def _default_perception():
    from mppidock.perception import PerceptionConfig

    return PerceptionConfig()


def _default_navigation():
    from mppidock.navigation.config import NavigationConfig

    return NavigationConfig()


def _default_faults():
    from mppidock.faults.config import FaultsConfig

    return FaultsConfig()


@dataclass(frozen=True)
class AvoidConfig:
    """Obstacle avoidance and search from the LiDAR (mppidock, docs/costs.md "Obstacles").

    LiDAR returns the dock estimate does not explain become evidence in a world-frame grid
    around the vessel's first scan; evidence decays; the rollouts pay ``w_obstacle_clear``
    against its distance field, and the cost-to-go is recomputed around it. With no dock
    estimate the vessel searches. Values are this project's choices (no source).
    """

    enabled: bool = True  # False: the controller ignores unexplained returns (and never searches)
    cell: float = 0.25  # m, evidence grid cell
    half_extent: float = 45.0  # m, the grid's half size about the vessel's first scan
    explain_tol: float = 0.4  # m, a return this close to the estimated walls is the dock's
    # A return is obstacle evidence only with at least this many other returns of the same
    # scan within neighbor_radius: a surface gives dense returns (beams 0.1 deg apart), spray
    # isolated ones (docs/costs.md, "Obstacles").
    min_neighbors: int = 2
    neighbor_radius: float = 0.5  # m
    hit_gain: float = 1.0  # evidence per scan that hits a cell
    max_level: float = 5.0  # evidence cap
    occupied_level: float = 1.5  # a cell is an obstacle at this evidence (two scans' hits)
    free_factor: float = 0.7  # evidence kept per scan whose ray passes through the cell
    free_margin: float = 0.5  # m, a ray frees cells up to this short of its return
    free_every: int = 3  # every n-th beam frees cells (3600 beams: 0.3 deg apart)
    half_life_s: float = 30.0  # s, evidence not seen again halves over this
    field_cap: float = 3.0  # m, the obstacle distance field is capped here
    inflation: float = 0.6  # m, obstacles inflated by this for the cost-to-go
    grid_resolution: float = 0.25  # m, cell of the cost-to-go computed around obstacles
    grid_half_extent: float = 28.0  # m, its half size about the estimated dock center
    replan_period_s: float = 2.0  # s, least time between two cost-to-go recomputations
    replan_cells: int = 8  # obstacle cells that must change to recompute the cost-to-go
    replan_shift_m: float = 0.3  # m, or the dock estimate moving this far (or 5 deg)
    search: bool = True  # explore while no dock estimate exists (else hold zero thrust)
    search_step: float = 8.0  # m, how far ahead a search waypoint is placed
    search_margin: float = 2.0  # m, a waypoint stays this far short of a return
    search_reached: float = 2.5  # m, a waypoint this close is done: the next is chosen
    search_timeout_s: float = 25.0  # s, a waypoint not reached in this long is given up

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool):
                continue
            if isinstance(v, int):
                if v < 1:
                    raise ValueError(f"{f.name} must be an integer >= 1, got {v!r}")
                continue
            _check_positive(f.name, v)
        if self.free_factor > 1:
            raise ValueError(f"free_factor must be in (0, 1], got {self.free_factor!r}")
        if self.occupied_level > self.max_level:
            raise ValueError(f"occupied_level ({self.occupied_level}) must not exceed "
                             f"max_level ({self.max_level})")


@dataclass(frozen=True)
class WorldConfig:
    """Obstacles besides the berth (world frame), as TOML ``[[world.obstacles]]`` tables:
    ``shape = "box"`` with ``x, y, yaw, length, width``; ``"circle"`` with ``x, y, radius``;
    ``"polygon"`` with ``vertices = [[x, y], ...]`` (convex, >= 3); an optional ``name``
    (docs/model.md, "Obstacles"). Stored as canonical tables (numbers as floats)."""

    obstacles: tuple = ()  # of dicts, see mppidock.world.obstacles

    def __post_init__(self) -> None:
        from mppidock.world.obstacles import obstacle_to_table, obstacles_from_tables

        tables = tuple(obstacle_to_table(ob) for ob in obstacles_from_tables(self.obstacles))
        object.__setattr__(self, "obstacles", tables)

    def shapes(self) -> tuple:
        """The obstacles as :mod:`mppidock.world.geometry` shapes (Box, Circle, Polygon)."""
        from mppidock.world.obstacles import obstacles_from_tables

        return obstacles_from_tables(self.obstacles)


@dataclass(frozen=True)
class Config:
    """Everything an episode needs; ``dock`` gives the nominal berth dimensions (perception
    and the world share them) and the default dock pose."""

    name: str = "default"
    vessel: VesselParams = dataclasses.field(default_factory=VesselParams)
    plant: PlantOptions = dataclasses.field(default_factory=PlantOptions)
    dock: DockConfig = dataclasses.field(default_factory=DockConfig)
    lidar: LidarConfig = dataclasses.field(default_factory=LidarConfig)
    sim: SimConfig = dataclasses.field(default_factory=SimConfig)
    perception: Any = dataclasses.field(default_factory=_default_perception)
    mppi: MPPIConfig = dataclasses.field(default_factory=MPPIConfig)
    cost: CostConfig = dataclasses.field(default_factory=CostConfig)
    world: WorldConfig = dataclasses.field(default_factory=WorldConfig)
    avoid: AvoidConfig = dataclasses.field(default_factory=AvoidConfig)
    # own-ship navigation from sensors (docs/navigation.md; off: the true state is read)
    navigation: Any = dataclasses.field(default_factory=_default_navigation)
    # injected faults and their handling (docs/faults.md; none by default)
    faults: Any = dataclasses.field(default_factory=_default_faults)

    def __post_init__(self) -> None:
        need = self.faults.needs_navigation
        if need and not self.navigation.enabled:
            raise ValueError(f"faults.names: {need[0]} acts on the navigation sensors; "
                             "expected navigation.enabled = true (e.g. --config realistic)")
        # The fields' relations (each field checked itself): the controller and the LiDAR
        # run on whole control periods of sim.dt.
        dt = self.sim.dt
        for key, period in (("mppi.dt", self.mppi.dt), ("lidar.rate_hz", 1 / self.lidar.rate_hz)):
            ratio = period / dt
            if round(ratio) < 1 or abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio):
                what = (f"mppi.dt = {period:g} s" if key == "mppi.dt" else
                        f"the LiDAR period 1 / lidar.rate_hz = {period:g} s")
                raise ValueError(f"{what} must be a whole multiple of sim.dt = {dt:g} s")


def paper_config() -> Config:
    """The paper as published: Table I weights, its formulas, the ref code's MPPI settings."""
    cost = CostConfig(
        formulation="paper", speed_penalty="paper", w_dock_goal=1.0, w_max_speed=5.0,
        w_dock_entrance=3.0, w_collision=0.0, w_arrival=0.0, w_terminal=0.0, w_hold=0.0,
    )
    mppi = MPPIConfig(
        samples=500, horizon=30, noise_knots=30, control_cost=0.0, null_sample=False,
        zero_sample=False, adaptive_temperature=False, goal_noise_min=1.0, smoothing=0.0,
        sg_window=0,
    )
    return Config(name="paper", cost=cost, mppi=mppi)


def realistic_config() -> Config:
    """The default controller with navigation from sensors (docs/navigation.md): GNSS
    (1 m noise, 1 m Gauss-Markov bias), compass (1 deg), gyro and speed log, fused by the
    EKF; the dock-relative final approach."""
    from mppidock.navigation.config import NavigationConfig

    # m/sqrt(s): the dock track follows its readings faster than with the true state (0.01),
    # since the navigation estimate the scans are posed with drifts by ~0.1 m/sqrt(s) (a
    # 1 m Gauss-Markov bias over 300 s): docs/navigation.md, "Perception"
    # Keyframes (earlier scans a late reading is checked against) are posed with the
    # estimate of their time: keep the last 3 (~3 m of path), over which it drifts little
    # (with 15, a behind start's right reading was refuted by old views and the vessel
    # steered for a wrong-way berth into a side wall)
    perception = dataclasses.replace(_default_perception(), track_q_pos=0.1,
                                     track_keyframes=3)
    return Config(name="realistic", navigation=NavigationConfig(enabled=True),
                  perception=perception)


PRESETS = {"default": Config, "paper": paper_config, "realistic": realistic_config}


def load_config(spec: str | None = None) -> Config:
    """A built-in preset name (``default``, ``paper``) or a TOML file of overrides.

    A TOML file may set ``preset = "paper"`` at its top level to start from that preset
    (default: ``default``); every other key must name a field, e.g. ``[cost] w_back = 0.2``.

    Raises
    ------
    ValueError
        Unknown preset, unreadable or invalid TOML, unknown key, invalid value.
    """
    return load_config_and_preset(spec)[0]


def load_config_and_preset(spec: str | None = None) -> tuple[Config, str]:
    """:func:`load_config`, and the name of the preset the configuration started from (for
    the provenance: a TOML file's ``preset`` key, ``default`` when it has none)."""
    import tomllib
    from pathlib import Path

    if spec is None or spec in PRESETS:
        return PRESETS[spec or "default"](), spec or "default"
    path = Path(spec)
    if not path.is_file():
        raise ValueError(
            f"config {spec!r} is neither a preset ({', '.join(PRESETS)}) nor a readable file")
    try:
        data = tomllib.loads(path.read_text())
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"cannot read config {spec!r}: {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"invalid TOML in {spec!r}: {exc}") from None
    preset = data.pop("preset", "default")
    if preset not in PRESETS:
        raise ValueError(f"{spec}: unknown preset {preset!r}; expected one of {list(PRESETS)}")
    base = PRESETS[preset]()
    data.setdefault("name", path.stem)
    try:
        return override(base, data), preset
    except ValueError as exc:
        raise ValueError(f"{spec}: {exc}") from None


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

    def tables(v: Any) -> bool:  # a non-empty list of tables: [[array of tables]]
        return isinstance(v, (list, tuple)) and bool(v) and all(isinstance(x, dict) for x in v)

    def table(prefix: str, d: dict[str, Any]) -> None:
        plain = {k: v for k, v in d.items() if not isinstance(v, dict) and not tables(v)}
        nested = {k: v for k, v in d.items() if isinstance(v, dict)}
        arrays = {k: v for k, v in d.items() if tables(v)}
        if prefix and plain:
            lines.append(f"[{prefix}]")
        for k, v in plain.items():
            lines.append(f"{k} = {scalar(v)}")
        if plain:
            lines.append("")
        for k, items in arrays.items():
            for item in items:
                lines.append(f"[[{prefix}.{k}]]" if prefix else f"[[{k}]]")
                for ik, iv in item.items():
                    lines.append(f"{ik} = {scalar(iv)}")
                lines.append("")
        for k, v in nested.items():
            table(f"{prefix}.{k}" if prefix else k, v)

    table("", values)
    return "\n".join(lines).rstrip() + "\n"


__all__ = [
    "Config",
    "MPPIConfig",
    "CostConfig",
    "load_config",
    "load_config_and_preset",
    "paper_config",
    "realistic_config",
    "PRESETS",
    "VesselParams",
    "PlantOptions",
    "Disturbance",
    "DockConfig",
    "LidarConfig",
    "SimConfig",
    "WorldConfig",
    "AvoidConfig",
    "to_dict",
    "override",
    "to_toml",
]
