"""Campaign parameters and planning: which episodes a campaign holds, and each one's spec.

:class:`CampaignParams` defines the episodes (everything but the configurations),
:class:`ConfigEntry` one configuration, :func:`plan_campaign` turns both into
:class:`Task` s (one per episode, with its seed, start, dock and disturbance) and
:func:`campaign_header` into what ``campaign.json`` records. Bad parameters raise
:class:`~mppidock.errors.ParameterError` naming the field (``episodes``, ``seed``, ...);
the ``eval`` command words them as its flags.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mppidock.bounds import MAX_EPISODES, check_pose
from mppidock.config import PRESETS, Config, Disturbance, load_config_and_preset, to_dict
from mppidock.errors import ParameterError
from mppidock.evaluation.families import (
    FAMILY_NAMES,
    SCENARIO_NAMES,
    StartSampler,
    sample_dock_pose,
)
from mppidock.evaluation.seeds import episode_seed
from mppidock.io import plain
from mppidock.sim.backends import BACKENDS
from mppidock.sim.episode import EpisodeSpec
from mppidock.sim.seeding import check_seed, episode_streams
from mppidock.world.frames import compose

FORMAT = "mppidock-eval/1"
DEFAULT_EPISODES = 20  # per configuration and scenario


def canonical(value: Any) -> Any:
    """``plain(value)`` through a JSON round trip (what a stored copy compares equal to)."""
    return json.loads(json.dumps(plain(value), sort_keys=True, default=str))


@dataclass(frozen=True)
class ConfigEntry:
    """One configuration of a campaign.

    Attributes
    ----------
    name : str
        ``config.name``; unique within a campaign (the results are keyed by it).
    source : str
        Preset name, or the TOML file's absolute path (for ``--resume`` and re-run commands).
    config : Config
    preset : str or None
        The preset the configuration started from (a TOML file's ``preset`` key), for the
        provenance; ``None`` when unknown (an in-memory configuration not named after one).
    """

    name: str
    source: str
    config: Config
    preset: str | None = None

    @classmethod
    def load(cls, spec: str) -> ConfigEntry:
        """Load a preset name or TOML path (``ValueError`` when unreadable or invalid)."""
        cfg, preset = load_config_and_preset(spec)
        source = spec if spec in PRESETS else str(Path(spec).resolve())
        return cls(cfg.name, source, cfg, preset)

    @classmethod
    def of(cls, config: Config, source: str | None = None) -> ConfigEntry:
        """Wrap an in-memory configuration (``source`` defaults to its name)."""
        preset = config.name if config.name in PRESETS else None
        return cls(config.name, source or config.name, config, preset)


def _number(value: Any) -> bool:
    return (isinstance(value, (int, float, np.integer, np.floating))
            and not isinstance(value, (bool, np.bool_)) and math.isfinite(value))


@dataclass(frozen=True)
class CampaignParams:
    """What defines a campaign's episodes (everything but the configurations).

    Attributes
    ----------
    scenarios : tuple of str
        Families, from :data:`~mppidock.evaluation.families.SCENARIO_NAMES` (default
        :data:`~mppidock.evaluation.families.FAMILY_NAMES`, the empty-water ones).
    episodes : int
        Episodes per configuration and scenario (>= 1).
    seed : int
        Campaign seed (>= 0).
    dock : tuple of float (3,) or None
        World dock pose ``(x, y, yaw)`` [m, m, rad]; ``None`` uses each config's dock pose.
    random_dock : bool
        Draw the dock pose per episode from its start stream (excludes ``dock``).
    duration : float or None
        Episode time limit [s]; ``None`` uses the configuration's.
    oracle_dock : bool
        Controller gets the true dock (ablation).
    backend : str
        One of :data:`~mppidock.sim.backends.BACKENDS`.
    current : float
        Current speed [m/s], >= 0.
    current_dir : float or None
        Direction the current flows toward [rad, world frame]; ``None``: drawn per episode.
    wind : float
        Wind force [N], >= 0.
    wind_dir : float or None
        Direction the wind pushes toward [rad, world frame]; ``None``: drawn per episode.
    hold_after : float
        Keep simulating this long [s] after a successful hold (``left_berth``).
    obstacles : tuple of dict
        Obstacles in every episode (world frame), as ``[[world.obstacles]]`` tables
        (:mod:`mppidock.world.obstacles`); the harbour family adds its own.

    Raises
    ------
    ParameterError
        A bad value; ``.field`` names the attribute.
    """

    scenarios: tuple[str, ...] = FAMILY_NAMES
    episodes: int = DEFAULT_EPISODES
    seed: int = 0
    dock: tuple[float, float, float] | None = None
    random_dock: bool = False
    duration: float | None = None
    oracle_dock: bool = False
    backend: str = "embedded"
    current: float = 0.0
    current_dir: float | None = None
    wind: float = 0.0
    wind_dir: float | None = None
    hold_after: float = 0.0
    obstacles: tuple = ()

    def __post_init__(self) -> None:
        scen = self.scenarios
        if isinstance(scen, str):
            scen = tuple(s.strip() for s in scen.split(","))
        scen = tuple(dict.fromkeys(str(s) for s in scen))  # dedupe, keep order
        if not scen or any(not s for s in scen):
            raise ParameterError("scenarios", "{scenarios} needs at least one name from "
                                 "{names}", names=", ".join(SCENARIO_NAMES))
        unknown = [s for s in scen if s not in SCENARIO_NAMES]
        if unknown:
            raise ParameterError("scenarios", "unknown scenario {bad!r} in {scenarios}; "
                                 "choose from {names}", bad=unknown[0],
                                 names=", ".join(SCENARIO_NAMES))
        object.__setattr__(self, "scenarios", scen)
        if (isinstance(self.episodes, bool) or not isinstance(self.episodes, (int, np.integer))
                or self.episodes < 1):
            raise ParameterError("episodes", "{episodes} must be an integer >= 1, got {got!r}",
                                 got=self.episodes)
        if self.episodes > MAX_EPISODES:
            raise ParameterError("episodes", "{episodes} must be at most {limit}, got {got!r}",
                                 limit=MAX_EPISODES, got=self.episodes)
        try:
            check_seed(self.seed)
        except ValueError:
            raise ParameterError("seed", "{seed} must be a non-negative integer, got {got!r}",
                                 got=self.seed) from None
        if self.dock is not None:
            dock = check_pose("dock", self.dock, "dock")
            object.__setattr__(self, "dock", dock)
            if self.random_dock:
                raise ParameterError("dock", "{dock} and {random_dock} exclude each other")
        if self.duration is not None and not (_number(self.duration) and self.duration > 0):
            raise ParameterError("duration", "{duration} must be a number > 0, got {got!r}",
                                 got=self.duration)
        if self.backend not in BACKENDS:
            raise ParameterError("backend", "{backend} must be one of {names}, got {got!r}",
                                 names=", ".join(BACKENDS), got=self.backend)
        for name in ("current", "wind", "hold_after"):
            value = getattr(self, name)
            if not (_number(value) and value >= 0):
                raise ParameterError(name, f"{{{name}}} must be a number >= 0, got {{got!r}}",
                                     got=value)
        for name in ("current_dir", "wind_dir"):
            value = getattr(self, name)
            if value is not None and not _number(value):
                raise ParameterError(name, f"{{{name}}} must be a finite number [rad] or None "
                                     "(drawn per episode), got {got!r}", got=value)
        from mppidock.world.obstacles import obstacle_to_table, obstacles_from_tables

        tables = tuple(obstacle_to_table(ob) for ob in obstacles_from_tables(
            self.obstacles, "obstacles", field="obstacles"))
        object.__setattr__(self, "obstacles", tables)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready dict (tuples as lists)."""
        return plain(asdict(self))

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> CampaignParams:
        """Inverse of :meth:`to_dict` (``ValueError`` on unknown keys); keys a campaign
        recorded before they existed take their defaults."""
        names = {f for f in cls.__dataclass_fields__}
        unknown = set(values) - names
        if unknown:
            raise ValueError(f"unknown campaign parameter(s) {sorted(unknown)}")
        v = dict(values)
        if "scenarios" in v:
            v["scenarios"] = tuple(v["scenarios"])
        if v.get("dock") is not None:
            v["dock"] = tuple(v["dock"])
        if "obstacles" in v:
            v["obstacles"] = tuple(v["obstacles"])
        return cls(**v)


@dataclass(frozen=True)
class Task:
    """One planned episode (picklable; ``spec`` goes to the worker)."""

    config: str
    scenario: str
    index: int
    seed: int
    start: tuple[float, float, float]  # world
    dock: tuple[float, float, float]  # world
    start_dock: tuple[float, float, float]  # dock frame
    disturbance: Disturbance
    spec: EpisodeSpec

    @property
    def key(self) -> tuple[str, str, int]:
        return (self.config, self.scenario, self.index)


def check_entries(configs: Sequence[ConfigEntry]) -> tuple[ConfigEntry, ...]:
    """``configs`` as a tuple, checked: at least one, all ConfigEntry, names unique."""
    configs = tuple(configs)
    if not configs:
        raise ParameterError("configs", "a campaign needs at least one configuration "
                             "({configs})")
    seen: dict[str, str] = {}
    for entry in configs:
        if not isinstance(entry, ConfigEntry):
            raise ParameterError("configs", "{configs} must be ConfigEntry, got {got}",
                                 got=type(entry).__name__)
        if entry.name in seen:
            raise ParameterError(
                "configs", "two configurations are named {name!r} ({a} and {b}); give each "
                "TOML file its own top-level name = \"...\"", name=entry.name,
                a=seen[entry.name], b=entry.source)
        seen[entry.name] = entry.source
    return configs


def draw_disturbance(stream: np.random.Generator, current: float = 0.0,
                     wind: float = 0.0, current_dir: float | None = None,
                     wind_dir: float | None = None) -> Disturbance:
    """An episode's disturbance; missing directions drawn from its ``disturbance`` stream.

    The stream always draws the current direction, then the wind direction (uniform in
    ``[-pi, pi)``), whether or not they are used, so a given direction never shifts the
    other's draw. A drawn direction with a zero magnitude is 0; a given one is kept.

    Parameters
    ----------
    stream : numpy.random.Generator
        ``episode_streams(seed).disturbance`` of the episode.
    current, wind : float
        Current speed [m/s] and wind force [N].
    current_dir, wind_dir : float or None
        Directions [rad, world frame]; ``None`` draws one.
    """
    cdir = float(stream.uniform(-math.pi, math.pi))
    wdir = float(stream.uniform(-math.pi, math.pi))
    if current_dir is None:
        current_dir = cdir if current > 0 else 0.0
    if wind_dir is None:
        wind_dir = wdir if wind > 0 else 0.0
    return Disturbance(float(current), float(current_dir), float(wind), float(wind_dir))


def plan_campaign(params: CampaignParams, configs: Sequence[ConfigEntry]) -> list[Task]:
    """Every episode of the campaign, index-major (then scenario, then configuration), so a
    partial campaign is balanced across groups.

    Per (family, index) the seed is :func:`episode_seed`; from ``episode_streams(seed)``:
    the ``start`` stream draws the dock pose first (``random_dock`` only), then the start
    (:class:`~mppidock.evaluation.families.StartSampler`, against the configuration's berth
    dimensions and hull; for ``harbour`` the harbour and the start,
    :func:`~mppidock.evaluation.harbour.draw_harbour`); the ``disturbance`` stream the
    directions
    (:func:`draw_disturbance`). A ``mission`` episode's harbour, start and mission come from
    its seed alone (:func:`mppidock.evaluation.missions.plan_mission_task`), its disturbance
    as every family's.
    """
    from dataclasses import replace

    from mppidock.evaluation.harbour import HARBOUR, draw_harbour
    from mppidock.evaluation.missions import MISSION, check_mission_params, plan_mission_task
    from mppidock.world.obstacles import obstacles_from_tables

    configs = check_entries(configs)
    if MISSION in params.scenarios:
        check_mission_params(params)
    fixed = obstacles_from_tables(params.obstacles, "obstacles", field="obstacles")
    samplers: dict[tuple, StartSampler] = {}
    tasks: list[Task] = []
    for index in range(params.episodes):
        for scenario in params.scenarios:
            seed = episode_seed(params.seed, scenario, index)
            for entry in configs:
                if scenario == MISSION:
                    dist = draw_disturbance(episode_streams(seed).disturbance,
                                            params.current, params.wind, params.current_dir,
                                            params.wind_dir)
                    tasks.append(plan_mission_task(params, entry, index, seed, dist))
                    continue
                cfg = entry.config
                geom = (cfg.dock.width, cfg.dock.depth, cfg.dock.wall_thickness,
                        cfg.vessel.length, cfg.vessel.beam)
                if geom not in samplers:
                    samplers[geom] = StartSampler(cfg.dock, cfg.vessel)
                streams = episode_streams(seed)
                if params.random_dock:
                    dock = sample_dock_pose(streams.start)
                elif params.dock is not None:
                    dock = np.array(params.dock, dtype=float)
                else:
                    dock = cfg.dock.pose
                obstacles = fixed
                if scenario == HARBOUR:
                    h = draw_harbour(streams.start, replace(cfg.dock, x=float(dock[0]),
                                                            y=float(dock[1]),
                                                            yaw=float(dock[2])), cfg.vessel)
                    local, start = np.array(h.local_start), np.array(h.start)
                    obstacles = fixed + h.obstacles
                else:
                    local = samplers[geom].sample(scenario, streams.start)
                    start = compose(dock, local)
                dist = draw_disturbance(streams.disturbance, params.current, params.wind,
                                        params.current_dir, params.wind_dir)
                start_t = tuple(float(v) for v in start)
                dock_t = tuple(float(v) for v in dock)
                spec = EpisodeSpec(config=cfg, start=start_t, dock=dock_t, seed=seed,
                                   scenario=scenario, duration=params.duration,
                                   oracle_dock=params.oracle_dock, backend=params.backend,
                                   hold_after=params.hold_after, disturbance=dist,
                                   obstacles=obstacles)
                tasks.append(Task(entry.name, scenario, index, seed, start_t, dock_t,
                                  tuple(float(v) for v in local), dist, spec))
    return tasks


def campaign_header(params: CampaignParams, configs: Sequence[ConfigEntry]) -> dict[str, Any]:
    """What ``campaign.json`` records about the campaign (and ``--resume`` compares)."""
    configs = check_entries(configs)
    return {
        "format": FORMAT,
        "params": params.to_dict(),
        "configs": [{"name": e.name, "source": e.source, "config": plain(to_dict(e.config))}
                    for e in configs],
    }


__all__ = [
    "DEFAULT_EPISODES", "FORMAT", "CampaignParams", "ConfigEntry", "Task", "campaign_header",
    "canonical", "check_entries", "draw_disturbance", "plain", "plan_campaign",
]
