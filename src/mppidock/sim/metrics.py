"""Success criteria, the 10 Hz log schema and typed episode metrics: their one home.

The criteria (``DOCK_*`` and ``STRICT_*``) are applied tick by tick by
:class:`SuccessMonitor`; :func:`log_row` builds one row of :data:`LOG_COLUMNS` (the columns of
``trajectory.csv``); :class:`EpisodeMetrics` is what ``metrics.json`` holds
(:meth:`EpisodeMetrics.to_dict`). Every column and key is described in ``docs/outputs.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import NamedTuple

import numba
import numpy as np

from mppidock.config import COST_TERM_NAMES
from mppidock.vessel.model import W_FX, W_FY, W_N

OUTCOMES = ("docked", "collided", "timeout", "error", "aborted")

# Success: every criterion holds on every logged state for SimConfig.hold_s (10 s, the VRX
# docking task's time in the bay). Thresholds of the reference implementation's
# docking_metrics.py.
DOCK_POS_M = 0.3  # m, distance of the hull origin from the dock center
DOCK_HEADING_DEG = 15.0  # deg, |heading - dock yaw|
DOCK_SPEED_MPS = 0.1  # m/s, speed over ground |(u, v)|
DOCK_YAW_RATE = 0.1  # rad/s, |r|
# Strict success: a docked episode whose last STRICT_WINDOW_S of the hold also met these
# (this project's tighter target, docs/outputs.md).
STRICT_POS_M = 0.10  # m
STRICT_HEADING_DEG = 3.0  # deg
STRICT_SPEED_MPS = 0.02  # m/s
STRICT_YAW_RATE = 0.02  # rad/s
STRICT_WINDOW_S = 5.0  # s, the last part of the hold the strict criteria must hold over
# Speed inside the safety zone: the paper's limit (Table I; CostConfig.v_max's default), and
# the limit an evaluation checks max_speed_in_zone_mps against, v_max plus 10 %.
PAPER_V_MAX_MPS = 0.3  # m/s
ZONE_SPEED_LIMIT = 0.33  # m/s

# Keys every metrics dict carries (metrics.json; eval's episodes.csv columns, in this order).
METRIC_KEYS = (
    "outcome", "success", "strict_success", "collided", "docked_at_s", "time_bound_s",
    "time_ratio", "position_error_m",
    "heading_error_deg", "final_speed_mps", "final_yaw_rate_radps", "max_speed_mps",
    "max_speed_in_zone_mps", "min_clearance_m", "path_length_m", "path_efficiency",
    "mean_jerk", "thrust_rate_mean_n", "thrust_tv_n_per_s", "thrust_hf_share", "impulse_ns",
    "left_berth", "sim_time_s", "wall_time_s", "startup_s", "scenario", "seed",
    "start", "dock", "backend", "oracle_dock", "current", "wind", "error",
    "min_obstacle_clearance_m", "search_s",
)

_BASE_COLUMNS = (
    "t", "x", "y", "psi", "u", "v", "r", "f0", "f1", "f2", "f3", "est_status", "est_x",
    "est_y", "est_theta", "est_stale", "clearance", "position_error_m", "heading_error_deg",
    "speed_mps", "temperature", "ess",
)
# The controller's disturbance estimate (its observer's world-frame force and yaw moment, the
# W_FX, W_FY, W_N entries of MPPIStep.disturbance): appended after the cost terms so that the
# earlier columns keep their positions.
DIST_EST_COLUMNS = ("dist_est_fx", "dist_est_fy", "dist_est_mz")
# 10 Hz log (trajectory.csv): state, commanded thrust, dock estimate, clearance, errors, MPPI
# temperature / effective sample size, the weight-averaged cost of every term, and the
# controller's disturbance estimate.
# The controller's phase (PHASE_CODE: search while it has no dock estimate, approach, hold
# within CostConfig.hold_radius of the estimate) and the obstacle cells in its LiDAR map.
PHASE_COLUMNS = ("phase", "obstacle_cells")
LOG_COLUMNS = (_BASE_COLUMNS + tuple(f"cost_{name}" for name in COST_TERM_NAMES)
               + DIST_EST_COLUMNS + PHASE_COLUMNS)
PHASE_CODE = {"search": 0, "approach": 1, "hold": 2}
_NO_TERMS = (math.nan,) * len(COST_TERM_NAMES)
_NO_DIST = (math.nan,) * len(DIST_EST_COLUMNS)
# est_status: the DockEstimate's status as a number.
STATUS_CODE = {"none": 0, "partial": 1, "full": 2}
_COL = {name: k for k, name in enumerate(LOG_COLUMNS)}


class DockErrors(NamedTuple):
    """How far a state is from the true dock pose (what the criteria compare)."""

    position_m: float  # distance of the hull origin from the dock center [m]
    heading_deg: float  # |heading - dock yaw| wrapped to [0, 180] [deg]
    speed_mps: float  # speed over ground |(u, v)| [m/s]
    yaw_rate_radps: float  # |r| [rad/s]


def dock_errors(state: np.ndarray, dock_pose: np.ndarray) -> DockErrors:
    """Errors of ``state`` ``(6,)`` against the world ``dock_pose`` ``(3,)``."""
    # On Python floats: the numbers of numpy's scalar operations (the same modulo and
    # degrees; the hypotenuses compiled, as np.hypot: Python's math.hypot rounds
    # differently), without their overhead on every tick.
    x, y, psi, u, v, r = np.asarray(state, dtype=float)[:6].tolist()
    dx, dy, dyaw = np.asarray(dock_pose, dtype=float)[:3].tolist()
    return dock_errors_values(x, y, psi, u, v, r, dx, dy, dyaw)


def dock_errors_values(x: float, y: float, psi: float, u: float, v: float, r: float,
                       dx: float, dy: float, dyaw: float) -> DockErrors:
    """:func:`dock_errors` of the state and dock pose given as Python floats (its one
    implementation; for a caller that has them so)."""
    pos, speed = hypot_pair(x - dx, y - dy, u, v)
    dpsi = (psi - dyaw + math.pi) % (2 * math.pi) - math.pi
    return DockErrors(pos, abs(math.degrees(dpsi)), speed, abs(r))


@numba.njit(cache=True)
def hypot_pair(a: float, b: float, c: float, d: float) -> tuple[float, float]:
    """``(hypot(a, b), hypot(c, d))``, numba's (libm's) hypot: np.hypot's numbers."""
    return math.hypot(a, b), math.hypot(c, d)


def is_docked(e: DockErrors) -> bool:
    """All four success criteria hold for ``e``."""
    return (e[0] <= DOCK_POS_M and e[1] <= DOCK_HEADING_DEG and e[2] <= DOCK_SPEED_MPS
            and e[3] <= DOCK_YAW_RATE)


def is_strict(e: DockErrors) -> bool:
    """All four strict criteria hold for ``e``."""
    return (e[0] <= STRICT_POS_M and e[1] <= STRICT_HEADING_DEG and e[2] <= STRICT_SPEED_MPS
            and e[3] <= STRICT_YAW_RATE)


def log_row(obs, thrust: np.ndarray, estimate, errors: DockErrors, mppi=None,
            phase: str | None = None) -> list:
    """One row of :data:`LOG_COLUMNS`.

    Parameters
    ----------
    obs : Observation
        The simulator observation logged (its ``t``, ``state`` and ``clearance``).
    thrust : ndarray, shape (4,)
        Commanded thrust [N].
    estimate : DockEstimate
        The dock estimate at that tick.
    errors : DockErrors
        ``dock_errors(obs.state, dock_pose)``.
    mppi : MPPIStep or None
        The controller's latest solve (temperature, ESS, per-term costs, disturbance
        estimate); ``None`` gives NaN.
    phase : str or None
        The controller's phase (a :data:`PHASE_CODE` key); ``None`` (a caller's thrust, or a
        controller without phases) gives NaN.
    """
    seen = estimate.status != "none"
    # Arrays unpacked through tolist(): the same float64 values, as Python floats (the
    # row becomes one array row; numpy scalars would cost more to unpack and convert).
    return [
        obs.t, *obs.state.tolist(), *np.asarray(thrust, dtype=float).tolist(),
        STATUS_CODE[estimate.status], *(estimate.center if seen else (np.nan, np.nan)),
        estimate.theta if seen else np.nan, float(estimate.stale),
        obs.clearance, errors[0], errors[1], errors[2],
        mppi.temperature if mppi is not None else np.nan,
        mppi.ess if mppi is not None else np.nan,
        *(mppi.terms.tolist() if mppi is not None else _NO_TERMS),
        *(mppi.disturbance[[W_FX, W_FY, W_N]].tolist() if mppi is not None else _NO_DIST),
        PHASE_CODE.get(phase, np.nan) if phase is not None else np.nan,
        getattr(mppi, "obstacle_cells", np.nan) if mppi is not None else np.nan,
    ]


class SuccessMonitor:
    """Hold, strict-window and left-berth bookkeeping over the logged states of an episode.

    Parameters
    ----------
    dt : float
        Control period [s] (one :meth:`update` per period).
    hold_s : float
        How long the criteria must hold without a break [s].
    hold_after_s : float
        After a successful hold, keep watching this long [s] for the vessel leaving the
        berth (position error above :data:`DOCK_POS_M`, or a collision).

    Attributes
    ----------
    holding : int
        Consecutive states meeting the criteria so far (0 once docked: not updated).
    docked_at_s : float or None
        Time the successful hold began [s] (its first state).
    docked_index : int or None
        Tick index at which the hold completed.
    left_berth : bool or None
        ``None`` without a watch after the hold (``hold_after_s == 0`` or not docked).
    """

    def __init__(self, dt: float, hold_s: float, hold_after_s: float = 0.0) -> None:
        self.hold_s = hold_s
        self.hold_steps = int(round(hold_s / dt))
        self.strict_steps = int(round(STRICT_WINDOW_S / dt))
        self.after_steps = int(round(hold_after_s / dt))
        self.reset()

    def reset(self) -> None:
        """Forget everything (a new episode)."""
        self.holding = 0
        self._strict: list[bool] = []
        self.docked_at_s: float | None = None
        self.docked_index: int | None = None
        self.left_berth: bool | None = None

    @property
    def docked(self) -> bool:
        """The hold has completed (the episode counts as docked unless it errs)."""
        return self.docked_index is not None

    @property
    def strict(self) -> bool:
        """The strict criteria held over the last :data:`STRICT_WINDOW_S` of the hold."""
        n = self.strict_steps
        return bool(self.docked and len(self._strict) >= n and all(self._strict[-n:]))

    def update(self, index: int, t: float, e: DockErrors) -> bool:
        """Judge the state logged at tick ``index`` (time ``t`` [s], errors ``e``).

        Returns
        -------
        bool
            True when the episode is over by the criteria: the hold completed (and, with
            ``hold_after_s``, the watch after it ran out).
        """
        if self.docked_index is None:
            ok = is_docked(e)
            self.holding = self.holding + 1 if ok else 0
            if ok:
                self._strict.append(is_strict(e))
            else:
                self._strict = []
            if self.holding > self.hold_steps:  # held continuously for hold_s
                self.docked_at_s = t - self.hold_s
                self.docked_index = index
                if self.after_steps == 0:
                    return True
                self.left_berth = False
            return False
        if e[0] > DOCK_POS_M:
            self.left_berth = True
        return index - self.docked_index >= self.after_steps

    def collided(self) -> None:
        """Record a collision: after the hold, the vessel left the berth."""
        if self.docked:
            self.left_berth = True


@dataclass(frozen=True)
class LoopTiming:
    """Mean wall time of the loop's parts [ms]."""

    perception_per_scan: float  # DockPerception.update per LiDAR scan
    control_per_step: float  # controller per logged row
    plant_lidar_per_step: float  # Simulator.step (plant, collision check, LiDAR) per row


def _jerk(pos: np.ndarray, dt: float) -> float | None:
    if pos.shape[0] < 4:
        return None
    j = np.diff(pos, n=3, axis=0) / dt ** 3
    return float(np.mean(np.linalg.norm(j, axis=1)))


HF_CUTOFF_HZ = 1.0  # Hz, thrust_hf_share: the share of the command's energy above this


class Smoothness(NamedTuple):
    """How smooth the commanded thrust is (docs/outputs.md, "Smoothness")."""

    thrust_rate_mean_n: float | None  # mean |f_k - f_(k-1)| over rows and thrusters [N]
    thrust_tv_n_per_s: float | None  # total variation of all four commands per second [N/s]
    thrust_hf_share: float | None  # share of the (mean-removed) energy above HF_CUTOFF_HZ
    impulse_ns: float | None  # sum over thrusters of the integral of |f| dt [N s]


def smoothness(t: np.ndarray, thrust: np.ndarray) -> Smoothness:
    """Smoothness figures of commands ``thrust`` ``(n, 4)`` [N] logged at times ``t`` ``(n,)``
    [s], each held until the next row (zero-order hold, as the plant applies it).

    ``None`` where a figure does not exist: fewer than 2 rows (all four), fewer than 8 rows or
    a constant command (``thrust_hf_share``: no energy to share).
    """
    n = thrust.shape[0]
    if n < 2:
        return Smoothness(None, None, None, None)
    dt = np.diff(t)
    span = float(t[-1] - t[0])
    step = np.abs(np.diff(thrust, axis=0))
    rate = float(step.mean())
    tv = float(step.sum() / span) if span > 0 else None
    impulse = float(np.sum(np.abs(thrust[:-1]) * dt[:, None]))
    hf = None
    if n >= 8:
        spec = np.abs(np.fft.rfft(thrust - thrust.mean(axis=0), axis=0)) ** 2
        freq = np.fft.rfftfreq(n, d=float(np.median(dt)))
        total = float(spec[1:].sum())
        if total > 0:
            hf = float(spec[freq > HF_CUTOFF_HZ].sum() / total)
    return Smoothness(rate, tv, hf, impulse)


@dataclass(frozen=True)
class EpisodeMetrics:
    """What ``metrics.json`` holds (provenance aside); ``None`` where a value does not exist.

    Fields are in ``metrics.json``'s order; units are in the names (``_m``, ``_deg``,
    ``_mps``, ``_radps``, ``_s``) and in ``docs/outputs.md``, which describes each one.
    """

    outcome: str  # one of OUTCOMES
    success: bool  # outcome == "docked"
    strict_success: bool
    collided: bool  # the hull touched a wall (also after a successful hold)
    docked_at_s: float | None  # start of the successful hold [s]
    time_bound_s: float | None  # lower bound on docked_at_s (sim.bound.time_bound) [s]
    time_ratio: float | None  # docked_at_s / time_bound_s (docked episodes)
    position_error_m: float | None  # at the last logged state
    heading_error_deg: float | None
    final_speed_mps: float | None
    final_yaw_rate_radps: float | None
    max_speed_mps: float | None
    max_speed_in_zone_mps: float | None  # within DockConfig.safety_zone of the dock center
    min_clearance_m: float | None  # least hull-to-wall/obstacle distance (<= 0: collision)
    path_length_m: float | None
    path_efficiency: float | None  # straight start -> end distance / path length
    mean_jerk: float | None  # mean |d^3 (x, y) / dt^3| over the log [m/s^3]
    thrust_rate_mean_n: float | None  # Smoothness (smoothness()): mean |f_k - f_(k-1)| [N]
    thrust_tv_n_per_s: float | None  # total variation of the commands per second [N/s]
    thrust_hf_share: float | None  # share of the command energy above 1 Hz
    impulse_ns: float | None  # sum over thrusters of the integral of |f| dt [N s]
    sim_time_s: float  # time of the last logged state [s]
    perception_full_fraction: float | None  # share of rows with est_status 2
    perception_none_fraction: float | None  # share of rows with est_status 0
    left_berth: bool | None
    wall_time_s: float  # loop wall time, first tick to the end [s]
    real_time_factor: float | None  # sim_time_s / wall_time_s
    startup_s: float | None  # set by run_episode: validation, set-up, warm-up [s]
    scenario: str
    seed: int
    start: list  # [x, y, psi] [m, m, rad]
    dock: list  # [x, y, yaw] [m, m, rad]
    backend: str
    oracle_dock: bool
    current: list  # [speed m/s, direction rad]
    wind: list  # [force N, direction rad]
    hold_after_s: float
    config_name: str
    error: str | None  # "ExceptionType: message" for outcome error
    timing_ms: LoopTiming
    # Obstacles besides the berth (the world's, config.world's first) as TOML tables, and the
    # least hull-to-obstacle distance over the logged states (None without obstacles).
    obstacles: list = None
    min_obstacle_clearance_m: float | None = None
    search_s: float | None = None  # time the controller spent in its search phase [s]
    # Navigation error (docs/navigation.md) and faults (docs/faults.md): tables present only
    # when navigation / faults are on (absent from metrics.json otherwise)
    navigation: dict | None = None
    faults: dict | None = None

    def to_dict(self) -> dict:
        """The ``metrics.json`` dict (without ``provenance``), in field order
        (``navigation`` and ``faults`` only when set)."""
        out = {f.name: getattr(self, f.name) for f in fields(self)
               if f.name not in _OPTIONAL_TABLES or getattr(self, f.name) is not None}
        out["timing_ms"] = {f.name: getattr(self.timing_ms, f.name)
                            for f in fields(self.timing_ms)}
        return out

    @classmethod
    def from_log(cls, log: np.ndarray, spec, monitor: SuccessMonitor, *, outcome: str,
                 collided: bool, error: str | None, wall_time_s: float,
                 timing_ms: LoopTiming,
                 min_obstacle_clearance_m: float | None = None) -> EpisodeMetrics:
        """Metrics of an episode from its log ``(n, len(LOG_COLUMNS))`` (``n`` may be 0),
        its :class:`~mppidock.sim.spec.EpisodeSpec` and its monitor."""
        success = outcome == "docked"
        n = log.shape[0]
        cfg = spec.config
        if n:
            final = log[-1]
            pos = log[:, [_COL["x"], _COL["y"]]]
            speed = log[:, _COL["speed_mps"]]
            seg = np.linalg.norm(np.diff(pos, axis=0), axis=1)
            path_length = float(seg.sum())
            straight = float(np.linalg.norm(pos[-1] - pos[0]))
            in_zone = log[:, _COL["position_error_m"]] <= cfg.dock.safety_zone
            status = log[:, _COL["est_status"]]
            state = dict(
                position_error_m=float(final[_COL["position_error_m"]]),
                heading_error_deg=float(final[_COL["heading_error_deg"]]),
                final_speed_mps=float(final[_COL["speed_mps"]]),
                final_yaw_rate_radps=float(abs(final[_COL["r"]])),
                max_speed_mps=float(speed.max()),
                max_speed_in_zone_mps=float(speed[in_zone].max()) if in_zone.any() else None,
                min_clearance_m=float(np.min(log[:, _COL["clearance"]])),
                path_length_m=path_length,
                path_efficiency=straight / path_length if path_length > 0 else None,
                mean_jerk=_jerk(pos, cfg.sim.dt),
                **smoothness(log[:, _COL["t"]], log[:, [_COL[f"f{i}"] for i in range(4)]])
                ._asdict(),
                sim_time_s=float(final[_COL["t"]]),
                perception_full_fraction=float(np.mean(status == STATUS_CODE["full"])),
                perception_none_fraction=float(np.mean(status == STATUS_CODE["none"])),
                search_s=float(np.sum(log[:, _COL["phase"]] == PHASE_CODE["search"])
                               * cfg.sim.dt),
            )
        else:
            state = dict.fromkeys((
                "position_error_m", "heading_error_deg", "final_speed_mps",
                "final_yaw_rate_radps", "max_speed_mps", "max_speed_in_zone_mps",
                "min_clearance_m", "path_length_m", "path_efficiency", "mean_jerk",
                *Smoothness._fields, "perception_full_fraction", "perception_none_fraction",
                "search_s"))
            state["sim_time_s"] = 0.0
        from mppidock.sim.bound import time_bound

        bound = time_bound(cfg, spec.start, spec.dock)
        ratio = (monitor.docked_at_s / bound if success and bound and monitor.docked_at_s
                 is not None else None)
        d = spec.disturbance
        return cls(
            outcome=outcome, success=success, strict_success=success and monitor.strict,
            collided=bool(collided), docked_at_s=monitor.docked_at_s, time_bound_s=bound,
            time_ratio=ratio, **state,
            left_berth=monitor.left_berth, wall_time_s=wall_time_s,
            real_time_factor=(state["sim_time_s"] / wall_time_s) if wall_time_s > 0 else None,
            startup_s=None, scenario=spec.scenario, seed=int(spec.seed),
            start=[float(v) for v in spec.start], dock=[float(v) for v in spec.dock],
            backend=spec.backend, oracle_dock=bool(spec.oracle_dock),
            current=[d.current_speed, d.current_dir], wind=[d.wind_force, d.wind_dir],
            hold_after_s=spec.hold_after, config_name=cfg.name, error=error,
            timing_ms=timing_ms, obstacles=_obstacle_tables(spec),
            min_obstacle_clearance_m=min_obstacle_clearance_m)


_OPTIONAL_TABLES = ("navigation", "faults")


def _obstacle_tables(spec) -> list:
    from mppidock.world.obstacles import obstacle_to_table

    return [obstacle_to_table(ob) for ob in spec.all_obstacles()]
