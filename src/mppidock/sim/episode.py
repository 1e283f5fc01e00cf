"""One docking episode: world -> LiDAR -> perception -> MPPI -> plant, with metrics.

Public API (used by ``mppidock run`` and ``mppidock eval``)::

    spec = EpisodeSpec(config=load_config("default"), start=(0.0, -5.0, 0.0),
                       dock=(10.0, -5.0, 0.0), seed=0, scenario="front")
    result = run_episode(spec)          # EpisodeResult; result.metrics is metrics.json's dict
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mppidock.config import COST_TERM_NAMES, Config, Disturbance

OUTCOMES = ("docked", "collided", "timeout", "error")

# Keys every metrics dict carries (metrics.json; eval's episodes.csv columns).
METRIC_KEYS = (
    "outcome", "success", "strict_success", "collided", "docked_at_s", "position_error_m",
    "heading_error_deg", "final_speed_mps", "final_yaw_rate_radps", "max_speed_mps",
    "max_speed_in_zone_mps", "min_clearance_m", "path_length_m", "path_efficiency",
    "mean_jerk", "left_berth", "sim_time_s", "wall_time_s", "startup_s", "scenario", "seed",
    "start", "dock", "backend", "oracle_dock", "current", "wind", "error",
)


@dataclass(frozen=True)
class EpisodeSpec:
    """Everything that defines an episode (picklable, for worker processes).

    Attributes
    ----------
    config : Config
        Effective configuration.
    start : tuple of float, (3,)
        World start pose ``(x, y, psi)`` [m, m, rad].
    dock : tuple of float, (3,)
        World dock pose ``(x, y, yaw)``; replaces ``config.dock``'s pose.
    seed : int
        Episode seed: spawns the LiDAR-noise and MPPI-sampling streams.
    scenario : str
        Label recorded in the metrics (``front``, ``side``, ``behind`` or ``custom``).
    duration : float or None
        Time limit [s]; ``None`` uses ``config.sim.duration``.
    oracle_dock : bool
        Ablation: the controller gets the true dock instead of the perceived one.
    backend : str
        ``embedded`` or ``pybullet``.
    hold_after : float
        Keep simulating this long [s] after a successful hold and report ``left_berth``.
    disturbance : Disturbance
        Current and wind acting on the plant.
    """

    config: Config
    start: tuple[float, float, float]
    dock: tuple[float, float, float]
    seed: int = 0
    scenario: str = "custom"
    duration: float | None = None
    oracle_dock: bool = False
    backend: str = "embedded"
    hold_after: float = 0.0
    disturbance: Disturbance = field(default_factory=Disturbance)


@dataclass
class EpisodeResult:
    """Metrics plus the 10 Hz log of an episode."""

    metrics: dict
    log: dict[str, np.ndarray] = field(default_factory=dict)


# Success criteria (reference code docking_metrics.py) and the strict ones (issue: Done when).
DOCK_POS_M = 0.3  # m
DOCK_HEADING_DEG = 15.0  # deg
DOCK_SPEED_MPS = 0.1  # m/s
DOCK_YAW_RATE = 0.1  # rad/s
STRICT_POS_M = 0.10
STRICT_HEADING_DEG = 3.0
STRICT_SPEED_MPS = 0.02
STRICT_YAW_RATE = 0.02
STRICT_WINDOW_S = 5.0  # s, the last part of the hold the strict criteria must hold over

_BASE_COLUMNS = (
    "t", "x", "y", "psi", "u", "v", "r", "f0", "f1", "f2", "f3", "est_status", "est_x",
    "est_y", "est_theta", "est_stale", "clearance", "position_error_m", "heading_error_deg",
    "speed_mps", "temperature", "ess",
)
# 10 Hz log (trajectory.csv): state, commanded thrust, dock estimate, clearance, errors, MPPI
# temperature / effective sample size, and the weight-averaged cost of every term.
LOG_COLUMNS = _BASE_COLUMNS + tuple(f"cost_{name}" for name in COST_TERM_NAMES)
_NO_TERMS = np.full(len(COST_TERM_NAMES), np.nan)
STATUS_CODE = {"none": 0, "partial": 1, "full": 2}


def _errors(state: np.ndarray, dock_pose: np.ndarray) -> tuple[float, float, float, float]:
    """Position error [m], heading error [deg], speed over ground [m/s], |yaw rate|."""
    pos = float(np.hypot(state[0] - dock_pose[0], state[1] - dock_pose[1]))
    dpsi = (state[2] - dock_pose[2] + np.pi) % (2 * np.pi) - np.pi
    return pos, float(abs(np.degrees(dpsi))), float(np.hypot(state[3], state[4])), \
        float(abs(state[5]))


def _docked(e: tuple[float, float, float, float]) -> bool:
    return (e[0] <= DOCK_POS_M and e[1] <= DOCK_HEADING_DEG and e[2] <= DOCK_SPEED_MPS
            and e[3] <= DOCK_YAW_RATE)


def _strict(e: tuple[float, float, float, float]) -> bool:
    return (e[0] <= STRICT_POS_M and e[1] <= STRICT_HEADING_DEG and e[2] <= STRICT_SPEED_MPS
            and e[3] <= STRICT_YAW_RATE)


def validate_spec(spec: EpisodeSpec) -> None:
    """Raise ``ValueError`` for anything that would make the episode invalid (non-finite
    poses, a start whose hull overlaps a wall, bad seed / duration / backend)."""
    import dataclasses

    from mppidock.world.collision import CollisionChecker
    from mppidock.world.geometry import World

    _validate(spec)
    d = spec.dock
    world = World(dock=dataclasses.replace(spec.config.dock, x=float(d[0]), y=float(d[1]),
                                           yaw=float(d[2])))
    clearance = CollisionChecker(world, spec.config.vessel).clearance(spec.start)
    if clearance <= 0.0:
        s = spec.start
        raise ValueError(
            f"start pose ({s[0]:g}, {s[1]:g}, {s[2]:g}) overlaps an obstacle (clearance "
            f"{clearance:.3f} m); expected a pose clear of every wall")


def _validate(spec: EpisodeSpec) -> None:
    for name in ("start", "dock"):
        v = np.asarray(getattr(spec, name), dtype=float)
        if v.shape != (3,) or not np.all(np.isfinite(v)):
            raise ValueError(f"{name} must be three finite numbers X Y YAW, got "
                             f"{np.asarray(getattr(spec, name)).tolist()}")
    from mppidock.sim.seeding import check_seed

    check_seed(spec.seed)
    duration = spec.config.sim.duration if spec.duration is None else spec.duration
    if not (np.isfinite(duration) and duration > 0):
        raise ValueError(f"duration must be a finite number of seconds > 0, got {duration!r}")
    if not (np.isfinite(spec.hold_after) and spec.hold_after >= 0):
        raise ValueError(f"hold_after must be >= 0 s, got {spec.hold_after!r}")
    from mppidock.sim.backends import BACKENDS

    if spec.backend not in BACKENDS:
        raise ValueError(f"unknown backend {spec.backend!r}; expected one of "
                         f"{', '.join(BACKENDS)}")


def _jerk(pos: np.ndarray, dt: float) -> float | None:
    if pos.shape[0] < 4:
        return None
    j = np.diff(pos, n=3, axis=0) / dt ** 3
    return float(np.mean(np.linalg.norm(j, axis=1)))


class _Snapshots:
    """Rollouts and LiDAR points kept at a few instants for the trajectory figure."""

    def __init__(self, every_s: float) -> None:
        self.every = every_s
        self.next_t = 0.0
        self.items: list[dict] = []

    def maybe(self, t: float, controller, scan) -> None:
        if t + 1e-9 < self.next_t or controller.last is None:
            return
        self.next_t = t + self.every
        item = {"t": t, "rollouts": controller.last.rollouts}
        if scan is not None:
            item["points"] = scan.points_world()
        self.items.append(item)


def run_episode(spec: EpisodeSpec, *, keep_rollouts: bool = False, progress=None,
                video=None, gui: bool = False) -> EpisodeResult:
    """Run one episode.

    Parameters
    ----------
    spec : EpisodeSpec
        What to run.
    keep_rollouts : bool
        Keep MPPI rollouts and LiDAR points at a few instants (for ``trajectory.png``).
    progress : callable, optional
        ``progress(t, state)`` called every simulated second.
    video : str or Path, optional
        PyBullet recording (``.gif`` / ``.mp4``); needs ``backend == "pybullet"``.
    gui : bool
        Open the PyBullet GUI (``backend == "pybullet"`` and a display).

    Returns
    -------
    EpisodeResult
        ``metrics`` (the ``metrics.json`` dict, provenance not included) and ``log``
        (10 Hz columns :data:`LOG_COLUMNS`, plus ``snapshots`` when kept).

    Raises
    ------
    ValueError
        Bad input (non-finite poses, a start overlapping a wall, bad durations, an unknown
        backend) before anything runs. Failures during the episode become outcome ``error``.
    """
    import dataclasses
    import time

    from threadpoolctl import threadpool_limits

    from mppidock.control.mppi import MPPIController
    from mppidock.perception import DockPerception
    from mppidock.sim.seeding import episode_streams
    from mppidock.sim.simulator import Simulator
    from mppidock.world.geometry import World

    t_begin = time.perf_counter()
    _validate(spec)
    cfg = spec.config
    dock_pose = np.asarray(spec.dock, dtype=float)
    dock_cfg = dataclasses.replace(cfg.dock, x=float(dock_pose[0]), y=float(dock_pose[1]),
                                   yaw=float(dock_pose[2]))
    dock_pose = dock_cfg.pose
    world = World(dock=dock_cfg)
    duration = cfg.sim.duration if spec.duration is None else float(spec.duration)
    streams = episode_streams(spec.seed)
    backend_options = {"gui": True} if gui else None
    if video is not None and spec.backend != "pybullet":
        raise ValueError("--video needs --backend pybullet (the 2D GIF is --animate)")
    sim = Simulator(world, cfg.vessel, cfg.lidar, streams.lidar, plant=cfg.plant,
                    disturbance=spec.disturbance, dt=cfg.sim.dt, backend=spec.backend,
                    backend_options=backend_options)
    recorder = None
    try:
        obs = sim.reset(spec.start)  # raises ValueError on a start overlapping a wall
        if video is not None:
            from mppidock.sim.video import VideoRecorder

            recorder = VideoRecorder.from_backend(sim.backend, video, camera="both")
        perception = DockPerception(cfg.dock, cfg.perception)
        controller = MPPIController(cfg.vessel, cfg.mppi, cfg.cost, cfg.dock, streams.mppi,
                                    n_rollouts_kept=20 if keep_rollouts else 0)
        _warm_up(cfg, obs)
        startup = time.perf_counter() - t_begin
        # One thread for the per-scan numerics (DBSCAN, BLAS): the work per call is small,
        # and thread pools only add hand-off latency (and oversubscribe eval's workers).
        with threadpool_limits(limits=1):
            result = _loop(spec, cfg, sim, perception, controller, obs, dock_pose, duration,
                           keep_rollouts, progress, recorder)
        if recorder is not None:
            recorder.close()
            recorder = None
    finally:
        sim.close()
    result.metrics["startup_s"] = startup
    return result


_WARM = set()


def _warm_up(cfg: Config, obs) -> None:
    """Compile the numba kernels and import lazy modules once per process, outside the
    timed loop, without touching any episode stream."""
    key = (cfg.mppi.samples, cfg.mppi.horizon, cfg.mppi.noise_knots)
    if key in _WARM:
        return
    from mppidock.control.mppi import MPPIController
    from mppidock.perception import DockPerception

    rng = np.random.default_rng(0)
    ctl = MPPIController(cfg.vessel, cfg.mppi, cfg.cost, cfg.dock, rng)
    ctl.command(obs.state, (obs.state[0] + 5.0, obs.state[1], 0.0))
    ctl.command(obs.state, (obs.state[0] + 5.0, obs.state[1], 0.0))
    DockPerception(cfg.dock, cfg.perception).update(obs.scan)
    _WARM.add(key)


def _loop(spec, cfg, sim, perception, controller, obs, dock_pose, duration, keep_rollouts,
          progress, recorder) -> EpisodeResult:
    import time

    dt = cfg.sim.dt
    n_max = int(round(duration / dt))
    hold_steps = int(round(cfg.sim.hold_s / dt))
    strict_steps = int(round(STRICT_WINDOW_S / dt))
    after_steps = int(round(spec.hold_after / dt))
    zone = cfg.dock.safety_zone
    rows: list[list[float]] = []
    snaps = _Snapshots(every_s=15.0) if keep_rollouts else None
    estimate = None
    outcome, error = "timeout", None
    collided = False
    hold_count = 0
    strict_flags: list[bool] = []
    docked_at = None
    done_at_step = None  # step index at which the successful hold completed
    left_berth = None
    last_scan = obs.scan
    clock = time.perf_counter
    t_perc = t_ctrl = t_sim = 0.0
    n_scans = 0
    t0 = clock()
    try:
        for step in range(n_max + after_steps + 1):
            ta = clock()
            if obs.scan is not None:
                last_scan = obs.scan
                estimate = perception.update(obs.scan)
                n_scans += 1
            else:
                estimate = perception.predict(obs.t)
            tb = clock()
            target = dock_pose if spec.oracle_dock else estimate
            thrust = controller.command(obs.state, target)
            t_perc += tb - ta
            t_ctrl += clock() - tb
            e = _errors(obs.state, dock_pose)
            last = controller.last
            rows.append([
                obs.t, *obs.state, *thrust, STATUS_CODE[estimate.status],
                *(estimate.center if estimate.status != "none" else (np.nan, np.nan)),
                estimate.theta if estimate.status != "none" else np.nan, float(estimate.stale),
                obs.clearance, e[0], e[1], e[2],
                last.temperature if last else np.nan, last.ess if last else np.nan,
                *(last.terms if last else _NO_TERMS),
            ])
            if snaps is not None:
                snaps.maybe(obs.t, controller, last_scan)
            if recorder is not None:
                recorder.add_frame(obs.state, t=obs.t)
            if progress is not None and step % 10 == 0:
                progress(obs.t, obs.state)
            # Success bookkeeping on the state just logged.
            if done_at_step is None:
                ok = _docked(e)
                hold_count = hold_count + 1 if ok else 0
                strict_flags = strict_flags + [_strict(e)] if ok else []
                if hold_count > hold_steps:  # held continuously for hold_s
                    docked_at = obs.t - cfg.sim.hold_s
                    done_at_step = step
                    outcome = "docked"
                    if after_steps == 0:
                        break
                    left_berth = False
            else:
                if e[0] > DOCK_POS_M:
                    left_berth = True
                if step - done_at_step >= after_steps:
                    break
            if step >= n_max and done_at_step is None:
                break
            tc = clock()
            obs = sim.step(thrust)
            t_sim += clock() - tc
            if obs.collided:
                collided = True
                e = _errors(obs.state, dock_pose)
                rows.append([obs.t, *obs.state, *thrust, STATUS_CODE[estimate.status],
                             *(estimate.center if estimate.status != "none" else (np.nan,) * 2),
                             estimate.theta if estimate.status != "none" else np.nan,
                             float(estimate.stale), obs.clearance, e[0], e[1], e[2],
                             np.nan, np.nan, *_NO_TERMS])
                if done_at_step is None:
                    outcome = "collided"
                else:
                    left_berth = True
                break
    except Exception as exc:  # noqa: BLE001 - recorded as the episode's outcome
        outcome, error = "error", f"{type(exc).__name__}: {exc}"
    wall = time.perf_counter() - t0
    log = np.array(rows, dtype=float).reshape(-1, len(LOG_COLUMNS))
    metrics = _metrics(spec, cfg, log, outcome, collided, docked_at, done_at_step, strict_flags,
                       strict_steps, left_berth, zone, dock_pose, wall, error)
    steps = max(1, log.shape[0])
    metrics["timing_ms"] = {
        "perception_per_scan": 1000 * t_perc / max(1, n_scans),
        "control_per_step": 1000 * t_ctrl / steps,
        "plant_lidar_per_step": 1000 * t_sim / steps,
    }
    cols = {name: log[:, i] for i, name in enumerate(LOG_COLUMNS)}
    if snaps is not None:
        cols["snapshots"] = snaps.items  # type: ignore[assignment]
        cols["last_points"] = last_scan.points_world() if last_scan is not None else None
    return EpisodeResult(metrics=metrics, log=cols)


def _metrics(spec, cfg, log, outcome, collided, docked_at, done_at_step, strict_flags,
             strict_steps, left_berth, zone, dock_pose, wall, error) -> dict:
    i = {name: k for k, name in enumerate(LOG_COLUMNS)}
    n = log.shape[0]
    success = outcome == "docked"
    strict = bool(success and len(strict_flags) >= strict_steps
                  and all(strict_flags[-strict_steps:]))
    if n:
        final = log[-1]
        pos = log[:, [i["x"], i["y"]]]
        speed = log[:, i["speed_mps"]]
        seg = np.linalg.norm(np.diff(pos, axis=0), axis=1)
        path_length = float(seg.sum())
        straight = float(np.linalg.norm(pos[-1] - pos[0]))
        in_zone = log[:, i["position_error_m"]] <= zone
        metrics_state = {
            "position_error_m": float(final[i["position_error_m"]]),
            "heading_error_deg": float(final[i["heading_error_deg"]]),
            "final_speed_mps": float(final[i["speed_mps"]]),
            "final_yaw_rate_radps": float(abs(final[i["r"]])),
            "max_speed_mps": float(speed.max()),
            "max_speed_in_zone_mps": float(speed[in_zone].max()) if in_zone.any() else None,
            "min_clearance_m": float(np.min(log[:, i["clearance"]])),
            "path_length_m": path_length,
            "path_efficiency": straight / path_length if path_length > 0 else None,
            "mean_jerk": _jerk(pos, cfg.sim.dt),
            "sim_time_s": float(final[i["t"]]),
            "perception_full_fraction": float(np.mean(log[:, i["est_status"]] == 2)),
            "perception_none_fraction": float(np.mean(log[:, i["est_status"]] == 0)),
        }
    else:
        metrics_state = {k: None for k in (
            "position_error_m", "heading_error_deg", "final_speed_mps", "final_yaw_rate_radps",
            "max_speed_mps", "max_speed_in_zone_mps", "min_clearance_m", "path_length_m",
            "path_efficiency", "mean_jerk", "perception_full_fraction",
            "perception_none_fraction")}
        metrics_state["sim_time_s"] = 0.0
    d = spec.disturbance
    return {
        "outcome": outcome,
        "success": success,
        "strict_success": strict,
        "collided": bool(collided),
        "docked_at_s": docked_at,
        **metrics_state,
        "left_berth": left_berth,
        "wall_time_s": wall,
        "real_time_factor": (metrics_state["sim_time_s"] / wall) if wall > 0 else None,
        "startup_s": None,
        "scenario": spec.scenario,
        "seed": int(spec.seed),
        "start": [float(v) for v in spec.start],
        "dock": [float(v) for v in dock_pose],
        "backend": spec.backend,
        "oracle_dock": bool(spec.oracle_dock),
        "current": [d.current_speed, d.current_dir],
        "wind": [d.wind_force, d.wind_dir],
        "hold_after_s": spec.hold_after,
        "config_name": cfg.name,
        "error": error,
    }
