"""Options of the Gymnasium environments (:mod:`mppidock.envs.docking`): their names, the
observation bounds, and the checks of ``gymnasium.make(...)`` keyword arguments and
``reset(options=...)`` (docs/gym.md lists every option)."""

from __future__ import annotations

import dataclasses
import math
import os
import sys

import numpy as np

from mppidock.errors import ParameterError

# Observation bounds (finite, so the spaces are bounded; values beyond them are clipped).
VELOCITY_BOUND = 10.0  # m/s for u, v and rad/s for r: ~10x the vessel's top speed
POSE_BOUND = 500.0  # m, dock position in the vessel frame
AGE_BOUND = 1000.0  # s, age of the dock estimate
DEFAULT_SECTORS = 36  # LiDAR sectors of 10 deg
SUCCESS_BONUS = 100.0  # reward when the episode docks
COLLISION_PENALTY = 100.0  # subtracted when the hull touches a wall

SCENARIOS = ("front", "side", "behind", "harbour")
# Options accepted both by gymnasium.make(..., **kwargs) and reset(options=...).
EPISODE_OPTIONS = ("scenario", "random_start", "start", "dock", "current", "wind", "lidar",
                   "duration", "obstacles")
# Options fixed at make time (they shape the spaces, the reward or the configuration).
MAKE_OPTIONS = ("config", "lidar_sectors", "reward_weights", "success_bonus",
                "collision_penalty", "action_scale", "perception")
ACTION_SCALES = ("unit", "newton")
# info["metrics"] at the end leaves out what depends on the wall clock (not reproducible).
_WALL_CLOCK_KEYS = ("wall_time_s", "real_time_factor", "startup_s", "timing_ms")


def has_display() -> bool:
    """Whether a window can be opened (``"human"`` rendering): on Linux a ``DISPLAY`` or
    ``WAYLAND_DISPLAY``; elsewhere assumed."""
    if sys.platform.startswith("linux"):
        return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    return True


def _pose3(name: str, value) -> tuple[float, float, float]:
    try:
        v = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        v = np.zeros(0)
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ParameterError(name, "{" + name + "} must be three finite numbers X Y YAW "
                             "[m, m, rad], got {got!r}", got=value)
    return (float(v[0]), float(v[1]), float(v[2]))


def _disturbance(name: str, value, unit: str) -> tuple[float, float | None]:
    """``(magnitude, direction or None)`` from a number or a pair (None: drawn)."""
    if isinstance(value, (int, float, np.floating, np.integer)) and not isinstance(value, bool):
        pair = (float(value), None)
    elif isinstance(value, (tuple, list)) and len(value) == 2:
        try:
            pair = (float(value[0]), None if value[1] is None else float(value[1]))
        except (TypeError, ValueError):
            pair = (math.nan, None)
    else:
        pair = (math.nan, None)
    mag, direction = pair
    if not (math.isfinite(mag) and mag >= 0) or (direction is not None
                                                  and not math.isfinite(direction)):
        raise ParameterError(name, "{" + name + "} must be a magnitude >= 0 [{unit}] or "
                             "(magnitude, direction [rad] or None), got {got!r}", unit=unit,
                             got=value)
    return pair


def _obstacles(value) -> tuple:
    """The ``obstacles`` option: a sequence of ``Box`` / ``Circle`` / ``Polygon`` objects,
    obstacle tables (``{"shape": "box", ...}``, as ``[[world.obstacles]]``) or ``--obstacle``
    strings (``"circle:X,Y,R"``), in any mix."""
    from mppidock.world.geometry import Box, Circle, Polygon
    from mppidock.world.obstacles import obstacle_from_table, parse_obstacle

    if isinstance(value, (str, dict)) or not hasattr(value, "__iter__"):
        raise ParameterError("obstacles", "{obstacles} must be a list of obstacles (Box, "
                             "Circle, Polygon, tables or 'SHAPE:NUMBERS' strings), got "
                             "{got!r}", got=value)
    out = []
    for i, ob in enumerate(value):
        if isinstance(ob, (Box, Circle, Polygon)):
            out.append(ob)
        elif isinstance(ob, str):
            out.append(parse_obstacle(ob, "obstacles"))
        elif isinstance(ob, dict):
            out.append(obstacle_from_table(ob, f"obstacles[{i}]", "obstacles"))
        else:
            raise ParameterError("obstacles", "{obstacles}[{i}] must be a Box, Circle, "
                                 "Polygon, a table or a 'SHAPE:NUMBERS' string, got {got!r}",
                                 i=i, got=ob)
    return tuple(out)


def check_options(options: dict, allowed: tuple[str, ...], where: str) -> dict:
    """``options`` validated (unknown names and bad values raise ``ParameterError``)."""
    if options is None:
        return {}
    if not isinstance(options, dict):
        raise ParameterError("options", "{options} must be a dict, got {got!r}", got=options)
    out = {}
    for key, value in options.items():
        if key not in allowed:
            extra = (f" ({key!r} can only be given to gymnasium.make)" if key in MAKE_OPTIONS
                     else "")
            raise ParameterError(str(key), "unknown option {key!r} for {where}{extra}; "
                                 "expected one of {expected}", key=key, where=where,
                                 extra=extra, expected=", ".join(allowed))
        if value is None:
            out[key] = None
        elif key == "scenario":
            if value not in SCENARIOS:
                raise ParameterError(key, "{scenario} must be one of {expected}, got {got!r}",
                                     expected=", ".join(SCENARIOS), got=value)
            out[key] = value
        elif key == "random_start":
            if not isinstance(value, (bool, np.bool_)):
                raise ParameterError(key, "{random_start} must be True or False, got {got!r}",
                                     got=value)
            out[key] = bool(value)
        elif key in ("start", "dock"):
            out[key] = _pose3(key, value)
        elif key == "current":
            out[key] = _disturbance(key, value, "m/s")
        elif key == "wind":
            out[key] = _disturbance(key, value, "N")
        elif key == "lidar":
            if not isinstance(value, dict):
                raise ParameterError(key, "{lidar} must be a dict of LidarConfig fields, got "
                                     "{got!r}", got=value)
            out[key] = dict(value)
        elif key == "obstacles":
            out[key] = _obstacles(value)
        elif key == "duration":
            d = float(value) if isinstance(value, (int, float)) and not isinstance(
                value, bool) else math.nan
            if not (math.isfinite(d) and d > 0):
                raise ParameterError(key, "{duration} must be a number of seconds > 0, got "
                                     "{got!r}", got=value)
            out[key] = d
        else:
            out[key] = value
    return out


def episode_spec(config, seed: int, opts: dict, max_range_bound: float):
    """The :class:`~mppidock.sim.spec.EpisodeSpec` of one environment episode from its seed and
    checked options, drawn as ``mppidock run`` draws it (``--scenario harbour --seed``, a random
    start of a family, a disturbance from its speed); ``max_range_bound`` is the observation
    space's range bound a ``lidar`` option may not exceed."""
    from mppidock.evaluation.families import StartSampler
    from mppidock.evaluation.params import draw_disturbance
    from mppidock.sim.scenarios import scenario_start
    from mppidock.sim.seeding import episode_streams
    from mppidock.sim.spec import EpisodeSpec
    from mppidock.world.frames import compose

    cfg = config
    if opts.get("lidar"):
        try:
            cfg = dataclasses.replace(cfg, lidar=dataclasses.replace(cfg.lidar,
                                                                     **opts["lidar"]))
        except TypeError as exc:
            known = ", ".join(f.name for f in dataclasses.fields(cfg.lidar))
            raise ParameterError("lidar", "{lidar}: {why}; expected fields of "
                                 "LidarConfig: {known}", why=str(exc), known=known) from exc
        except ValueError as exc:
            raise ParameterError("lidar", "{lidar}: {why}", why=str(exc)) from exc
        if cfg.lidar.max_range > max_range_bound:
            raise ParameterError("lidar", "{lidar} max_range {got} exceeds the observation "
                                 "space's {bound} m (set it through config)",
                                 got=cfg.lidar.max_range, bound=max_range_bound)
    dock = opts.get("dock") or tuple(float(v) for v in cfg.dock.pose)
    streams = episode_streams(seed)
    scenario = opts.get("scenario") or "front"
    harbour: tuple = ()
    if opts.get("start") is not None:
        start, scenario = opts["start"], "custom"
    elif scenario == "harbour":  # as mppidock run --scenario harbour --seed
        from mppidock.evaluation.harbour import draw_harbour

        dock_cfg = dataclasses.replace(cfg.dock, x=dock[0], y=dock[1], yaw=dock[2])
        h = draw_harbour(streams.start, dock_cfg, cfg.vessel)
        start, harbour = h.start, h.obstacles
    elif opts.get("random_start"):
        local = StartSampler(cfg.dock, cfg.vessel).sample(scenario, streams.start)
        start = tuple(float(v) for v in compose(dock, local))
    else:
        start = tuple(float(v) for v in scenario_start(scenario, dock))
    # As mppidock run: no --current is (0, 0); --current SPEED draws the direction.
    cur = opts.get("current") or (0.0, 0.0)
    wind = opts.get("wind") or (0.0, 0.0)
    dist = draw_disturbance(streams.disturbance, cur[0], wind[0], cur[1], wind[1])
    spec = EpisodeSpec(config=cfg, start=start, dock=dock, seed=seed, scenario=scenario,
                       duration=opts.get("duration"), disturbance=dist,
                       obstacles=tuple(opts.get("obstacles") or ()) + harbour)
    if spec.obstacles:
        from mppidock.sim.spec import validate_spec

        validate_spec(spec)  # an obstacle over the berth's opening or the start
    return spec
