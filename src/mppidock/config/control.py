"""The MPPI controller, its cost terms and the obstacle avoidance and search.

Part of :mod:`mppidock.config` (import from there)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from mppidock import bounds
from mppidock.config.checks import _check_positive
from mppidock.control.terms import COST_TERM_NAMES

INTEGRATORS = ("euler", "rk4")
PRECISIONS = ("float64", "float32")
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
    # The type the rollouts are computed in: "float64" (the default; seeded runs repeat
    # exactly) or "float32": the rollouts and their costs in 32-bit floats (the kernel
    # mppidock.control.kernel32 derives from kernel.py), the sampled thrust (4 x T x K) and
    # the cost and obstacle grids kept as 32-bit floats; the weighting and the command stay
    # 64-bit. Costs and commands then agree with float64's to the tolerance docs/mppi.md
    # states ("Precision"), not bit for bit.
    precision: str = "float64"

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
        if self.precision not in PRECISIONS:
            raise ValueError(f"precision must be one of {PRECISIONS}, got {self.precision!r}")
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
