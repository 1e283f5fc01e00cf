"""The mission file (``mppidock mission FILE.toml``, docs/procedure.md, "Missions"): its
tables, checked, as a :class:`Mission` (a list of :class:`Phase`); :mod:`mppidock.procedure.mission`
runs it.

A mission file::

    docks = "docks.toml"          # the dock database, relative to this file
    start = [-2.0, -5.0, 0.0]     # world start pose [m, m, rad]
    seed = 0                      # optional (LiDAR noise, MPPI sampling)
    config = "default"            # optional: a preset or a TOML file (relative)
    current = [0.1, 1.57]         # optional: speed [m/s], direction [rad]
    wind = [2.0, 0.0]             # optional: force [N], direction [rad]

    [[phases]]
    task = "dock"                 # dock | hold | undock | station_keep
    dock_id = "A"
    [[phases]]
    task = "hold"
    duration = 30.0               # s
    [[phases]]
    task = "undock"
    [[phases]]
    task = "station_keep"
    duration = 60.0               # s; optional pose = [x, y, yaw] (default: where it is)
    [[phases]]
    task = "dock"
    dock_id = "B"

``hold`` and ``undock`` refer to the berth of the latest ``dock`` phase. The mission stops at
the first phase that fails; the phases after it are ``skipped``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from mppidock.errors import ParameterError

TASKS = ("dock", "hold", "undock", "station_keep")
_PHASE_KEYS = {"dock": ("task", "dock_id", "time_limit"), "hold": ("task", "duration"),
               "undock": ("task", "time_limit"),
               "station_keep": ("task", "duration", "pose")}
_TOP_KEYS = ("docks", "start", "seed", "config", "current", "wind", "phases")
DOCK_TIME_LIMIT_S = 900.0  # s, a docking phase's own limit (staging and every retry)
UNDOCK_TIME_LIMIT_S = 120.0  # s
MAX_PHASES = 100


@dataclass(frozen=True)
class Phase:
    task: str
    dock_id: str | None = None
    duration: float | None = None
    pose: tuple | None = None
    time_limit: float | None = None

    def label(self) -> str:
        if self.task == "dock":
            return f"dock {self.dock_id}"
        if self.duration is not None:
            return f"{self.task} {self.duration:g} s"
        return self.task


@dataclass(frozen=True)
class Mission:
    database: object
    start: tuple
    phases: tuple
    seed: int = 0
    config: object = None
    preset: str = "default"
    current: tuple = (0.0, 0.0)
    wind: tuple = (0.0, 0.0)
    source: str = "mission"


def _bad(where: str, message: str, **values) -> ParameterError:
    where = where.replace("{", "{{").replace("}", "}}")
    return ParameterError("mission", "{mission} " + where + ": " + message, **values)


def _num(v, where, key, lo=None, hi=None) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
        raise _bad(where, f"{key} must be a finite number, got {{got!r}}", got=v)
    v = float(v)
    if (lo is not None and v <= lo) or (hi is not None and v > hi):
        raise _bad(where, f"{key} must be in ({lo:g}, {hi:g}], got {{got!r}}", got=v)
    return v


def _pair(v, where, key) -> tuple:
    if not isinstance(v, list) or len(v) != 2:
        raise _bad(where, f"{key} must be [magnitude, direction], got {{got!r}}", got=v)
    mag = _num(v[0], where, key + " magnitude")
    if mag < 0:
        raise _bad(where, f"{key} magnitude must be >= 0, got {{got!r}}", got=v[0])
    return mag, _num(v[1], where, key + " direction")


def parse_mission(data: dict, source: str = "mission", base_dir: Path | None = None) -> Mission:
    """A checked :class:`Mission` from parsed TOML ``data`` (``ParameterError`` on the
    parameter ``mission``, naming the file and key)."""
    from mppidock import bounds
    from mppidock.config import load_config_and_preset
    from mppidock.procedure.database import load_docks, parse_docks
    from mppidock.sim.seeding import check_seed

    base_dir = base_dir or Path(".")
    if not isinstance(data, dict):
        raise _bad(source, "expected a table")
    extra = sorted(set(data) - set(_TOP_KEYS) - {"docks"})
    if extra:
        raise _bad(source, "unknown key {key!r}; expected {keys}", key=extra[0],
                   keys=", ".join(_TOP_KEYS))
    cfg_name = data.get("config")
    if cfg_name is not None and not isinstance(cfg_name, str):
        raise _bad(source, "config must be a preset name or a file, got {got!r}", got=cfg_name)
    if cfg_name is not None and not cfg_name.endswith(".toml"):
        spec = cfg_name
    elif cfg_name is not None:
        spec = str(base_dir / cfg_name)
    else:
        spec = None
    try:
        cfg, preset = load_config_and_preset(spec)
    except ParameterError:
        raise
    except ValueError as exc:
        raise _bad(source, "config: {why}", why=str(exc)) from None
    docks = data.get("docks")
    if isinstance(docks, str):
        db = load_docks(base_dir / docks, cfg.dock)
    elif isinstance(docks, list):
        db = parse_docks({"docks": docks}, f"{source} [[docks]]", cfg.dock)
    else:
        raise _bad(source, "docks must be a dock database file or [[docks]] tables, got "
                   "{got!r}", got=docks)
    if "start" not in data:
        raise _bad(source, "missing start = [x, y, yaw]")
    try:
        start = bounds.check_pose("start", data["start"], "start")
    except ParameterError as exc:
        raise _bad(source, "{why}", why=exc.worded({"start": "start"})) from None
    seed = data.get("seed", 0)
    try:
        check_seed(seed)
    except (ValueError, TypeError):
        raise _bad(source, "seed must be a non-negative integer, got {got!r}",
                   got=seed) from None
    current = _pair(data["current"], source, "current") if "current" in data else (0.0, 0.0)
    wind = _pair(data["wind"], source, "wind") if "wind" in data else (0.0, 0.0)
    bounds.check_current("current_speed", current[0], cfg.vessel)
    bounds.check_wind("wind_force", wind[0], cfg.vessel)
    tables = data.get("phases")
    if not isinstance(tables, list) or not tables:
        raise _bad(source, "expected at least one [[phases]] table")
    if len(tables) > MAX_PHASES:
        raise _bad(source, "{n} phases; expected at most {m}", n=len(tables), m=MAX_PHASES)
    phases = []
    docked = False
    for i, t in enumerate(tables):
        where = f"{source} [[phases]] #{i + 1}"
        if not isinstance(t, dict) or t.get("task") not in TASKS:
            got = t.get("task") if isinstance(t, dict) else t
            raise _bad(where, "task must be one of {names}, got {got!r}",
                       names=", ".join(TASKS), got=got)
        task = t["task"]
        unknown = sorted(set(t) - set(_PHASE_KEYS[task]))
        if unknown:
            raise _bad(where, "unknown key {key!r} for task {task!r}; expected {keys}",
                       key=unknown[0], task=task, keys=", ".join(_PHASE_KEYS[task]))
        kw = {}
        if task == "dock":
            if not isinstance(t.get("dock_id"), str) or not t["dock_id"]:
                raise _bad(where, "a dock phase needs dock_id = \"...\" (an id of the "
                           "database), got {got!r}", got=t.get("dock_id"))
            kw["dock_id"] = t["dock_id"]
            docked = True
        elif task in ("hold", "undock") and not docked:
            raise _bad(where, "task {task!r} needs a dock phase before it", task=task)
        if task == "undock":
            docked = False
        if task in ("hold", "station_keep"):
            kw["duration"] = _num(t.get("duration", 30.0 if task == "hold" else 60.0), where,
                                  "duration", 0.0, bounds.MAX_DURATION_S)
        if "time_limit" in t:
            kw["time_limit"] = _num(t["time_limit"], where, "time_limit", 0.0,
                                    bounds.MAX_DURATION_S)
        if "pose" in t:
            try:
                kw["pose"] = bounds.check_pose("pose", t["pose"], "pose")
            except ParameterError as exc:
                raise _bad(where, "{why}", why=exc.worded({"pose": "pose"})) from None
        phases.append(Phase(task, **kw))
    return Mission(db, tuple(start), tuple(phases), int(seed), cfg, preset, current, wind,
                   source)


def load_mission(path) -> Mission:
    """Read and check a mission TOML file (``ParameterError`` on ``mission``)."""
    from mppidock.procedure.database import read_toml_file

    return parse_mission(read_toml_file(path, _bad), str(path), Path(path).parent)
