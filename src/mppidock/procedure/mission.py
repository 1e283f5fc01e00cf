"""Missions: a sequence of tasks over one docking loop (``mppidock mission FILE.toml``,
docs/procedure.md, "Missions").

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
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mppidock.errors import ParameterError
from mppidock.procedure import codes

TASKS = ("dock", "hold", "undock", "station_keep")
_PHASE_KEYS = {"dock": ("task", "dock_id", "time_limit"), "hold": ("task", "duration"),
               "undock": ("task", "time_limit"),
               "station_keep": ("task", "duration", "pose")}
_TOP_KEYS = ("docks", "start", "seed", "config", "current", "wind", "phases")
DOCK_TIME_LIMIT_S = 900.0  # s, a docking phase's own limit (staging and every retry)
UNDOCK_TIME_LIMIT_S = 120.0  # s
MAX_PHASES = 100
# task state -> number in trajectory.csv's task_state column
STATE_CODE = {"stage": 0, "detect": 1, "approach": 2, "hold": 3, "docked": 4, "retry": 5,
              "failed": 6, "undock": 7, "undocked": 8, "keep": 9, "kept": 10, "held": 11}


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


@dataclass
class MissionResult:
    metrics: dict
    events: list
    log: dict = field(default_factory=dict)
    phase: np.ndarray | None = None
    state: list = field(default_factory=list)
    world: object = None


def _disturbance(mission):
    from mppidock.config import Disturbance

    return Disturbance(mission.current[0], mission.current[1], mission.wind[0], mission.wind[1])


def mission_spec(mission, first_id: str, duration: float):
    from mppidock.procedure.driver import procedure_spec

    return procedure_spec(mission.config, mission.database, first_id, mission.start,
                          seed=mission.seed, disturbance=_disturbance(mission),
                          duration=duration, scenario="mission")


def _time_budget(mission) -> float:
    total = 0.0
    for ph in mission.phases:
        total += ph.time_limit or (DOCK_TIME_LIMIT_S if ph.task == "dock" else
                                   UNDOCK_TIME_LIMIT_S if ph.task == "undock" else
                                   (ph.duration or 0.0) + 30.0)
    return min(total, 86_000.0)


def run_mission(mission: Mission, *, notice=None, progress=None, params=None,
                perturbation=None, on_event=None) -> MissionResult:
    """Run ``mission``'s phases one after the other over one loop; stops at the first
    failed phase. Returns the whole-mission metrics (docs/outputs.md, "Missions")."""
    import time

    from threadpoolctl import threadpool_limits

    from mppidock.procedure.driver import ProcedureRun, docking_truth
    from mppidock.procedure.request import dock_not_valid
    from mppidock.procedure.tasks import (
        DockingParams,
        DockingTask,
        Event,
        HoldTask,
        StationKeepingTask,
        UndockingTask,
    )

    params = params or DockingParams()
    db, cfg = mission.database, mission.config
    dock_ids = [ph.dock_id for ph in mission.phases if ph.task == "dock"]
    first_id = next((i for i in dock_ids if db.get(i) is not None), db.berths[0].id)
    budget = _time_budget(mission)
    spec = mission_spec(mission, first_id, budget)
    t_begin = time.perf_counter()
    phase_metrics: list[dict] = []
    events: list[Event] = []
    observers = []
    if progress is not None:
        observers.append(lambda tick: progress(tick.t, tick.state)
                         if tick.index % 10 == 0 else None)
    with ProcedureRun(spec, db, first_id, notice=notice, observers=observers,
                      perturbation=perturbation, on_event=on_event) as pr:
        pr.reset()
        current_berth = None
        last_target = None
        failed = False
        with threadpool_limits(limits=1):
            for i, ph in enumerate(mission.phases):
                base = {"index": i, "task": ph.task, "label": ph.label(),
                        "dock_id": ph.dock_id if ph.task == "dock" else (
                            current_berth.id if current_berth is not None
                            and ph.task in ("hold", "undock") else None)}
                if failed:
                    phase_metrics.append({**base, "state": "skipped", "success": False,
                                          "error_code": None, "error_name": None,
                                          "num_retries": 0})
                    continue
                t_now = float(pr.loop.observation.t)
                if ph.task == "dock":
                    berth = db.get(ph.dock_id)
                    why, code = None, codes.NONE
                    if berth is None:
                        why, code = (f"dock id {ph.dock_id!r} is not in the database (ids: "
                                     f"{', '.join(db.ids)})"), codes.DOCK_NOT_IN_DB
                    elif dock_not_valid(berth, cfg.vessel, params) is not None:
                        why, code = dock_not_valid(berth, cfg.vessel, params), codes.DOCK_NOT_VALID
                    if why is not None:
                        ev = Event(t_now, "dock", "failed", why, code, 0)
                        events.append(ev)
                        if on_event is not None:
                            on_event(ev)
                        phase_metrics.append({**base, "state": "failed", "success": False,
                                              "collided": False, "error_code": code,
                                              "error_name": codes.error_name(code),
                                              "num_retries": 0, "start_s": t_now,
                                              "end_s": t_now, "reason": why})
                        failed = True
                        continue
                    pr.use_berth(berth, params)
                    task = DockingTask(berth, params, vessel_length=cfg.vessel.length,
                                       vessel_beam=cfg.vessel.beam,
                                       wall_thickness=cfg.dock.wall_thickness)
                    limit = ph.time_limit or DOCK_TIME_LIMIT_S
                elif ph.task == "hold":
                    task = HoldTask(current_berth, ph.duration)
                    if last_target is not None:
                        task.target = last_target
                    limit = ph.duration + 30.0
                elif ph.task == "undock":
                    task = UndockingTask(current_berth)
                    limit = ph.time_limit or UNDOCK_TIME_LIMIT_S
                else:
                    task = StationKeepingTask(ph.pose, ph.duration)
                    limit = ph.duration + 30.0
                rec = pr.run_task(task, ph.task, limit,
                                  base["dock_id"] if ph.task != "station_keep" else None)
                events.extend(task.events)
                if ph.task == "dock" and task.success:
                    current_berth = task.berth
                    last_target = task.target
                phase_metrics.append({**base, "_rec": rec})
                if not task.success:
                    failed = True
        pr.finish()
        loop = pr.loop
        log = loop.log()
        phase_col, state_col = pr.rows()
        whole = loop.metrics().to_dict()
        true_poses = pr.true_poses
        world = loop.world
    # per-phase metrics from the log (truth for the verdicts, never for the decisions)
    dt = cfg.sim.dt
    out_phases = []
    for i, pm in enumerate(phase_metrics):
        rec = pm.pop("_rec", None)
        if rec is None:
            out_phases.append(pm)
            continue
        task = rec.task
        rows = np.flatnonzero(phase_col == i)
        sl = slice(int(rows[0]), int(rows[-1]) + 1) if rows.size else slice(0, 0)
        t = log["t"][sl]
        clearance = log["clearance"][sl]
        m = {**pm, "state": task.state, "start_s": float(t[0]) if len(t) else None,
             "end_s": float(t[-1]) if len(t) else None,
             "duration_s": float(t[-1] - t[0]) if len(t) else 0.0,
             "collided": bool(rec.collided),
             "min_clearance_m": float(np.nanmin(clearance)) if len(t) else None,
             "num_retries": int(task.num_retries),
             "reason": task.events[-1].reason if task.events else None}
        ok = task.success and not rec.collided
        if rec.task.name == "dock":
            truth = docking_truth(log, sl, true_poses[task.berth.id], params.hold_s, dt)
            m.update(truth)
            ok = ok and truth["true_docked"]
        elif rec.task.name == "hold":
            from mppidock.sim.metrics import DOCK_POS_M

            true = true_poses[rec.berth_id]
            d = np.hypot(log["x"][sl] - true[0], log["y"][sl] - true[1])
            m["max_position_error_m"] = float(d.max()) if len(d) else None
            ok = ok and (len(d) == 0 or float(d.max()) <= DOCK_POS_M)
        elif rec.task.name == "undock":
            m["max_lateral_m"] = task.max_lateral_m
            if len(t):
                sp = task.staging
                m["position_error_m"] = float(math.hypot(log["x"][sl][-1] - sp[0],
                                                         log["y"][sl][-1] - sp[1]))
                m["heading_error_deg"] = float(abs(math.degrees(math.remainder(
                    log["psi"][sl][-1] - sp[2], 2 * math.pi))))
        else:
            m.update(task.scores())
        code = codes.NONE if ok else (task.error_code or codes.UNKNOWN)
        m.update(success=bool(ok), error_code=int(code), error_name=codes.error_name(code))
        out_phases.append(m)
    first_fail = next((p for p in out_phases if p.get("success") is False
                       and p.get("state") != "skipped"), None)
    code = first_fail["error_code"] if first_fail is not None else codes.NONE
    metrics = {
        "success": first_fail is None,
        "collided": any(p.get("collided") for p in out_phases),
        "error_code": int(code), "error_name": codes.error_name(code),
        "failed_phase": first_fail["index"] if first_fail is not None else None,
        "num_retries": int(sum(p.get("num_retries") or 0 for p in out_phases)),
        "phases": out_phases,
        "start": list(mission.start), "seed": mission.seed,
        "docks": mission.database.to_dict()["docks"],
        "current": list(mission.current), "wind": list(mission.wind),
        "sim_time_s": whole.get("sim_time_s"), "wall_time_s": time.perf_counter() - t_begin,
        "path_length_m": whole.get("path_length_m"),
        "min_clearance_m": whole.get("min_clearance_m"),
    }
    return MissionResult(metrics, events, log, phase_col, state_col, world)


def trajectory_csv(result: MissionResult) -> str:
    """The loop's log (:data:`~mppidock.sim.metrics.LOG_COLUMNS`) with two more columns:
    ``phase`` (the phase's index in the mission) and ``task_state``
    (:data:`STATE_CODE`)."""
    import io

    from mppidock.sim.metrics import LOG_COLUMNS

    log = result.log
    n = len(log["t"])
    cols = [log[c] for c in LOG_COLUMNS]
    cols.append(result.phase[:n].astype(float))
    cols.append(np.array([STATE_CODE.get(s, -1) for s in result.state[:n]], dtype=float))
    buf = io.StringIO()
    table = np.column_stack(cols) if n else np.zeros((0, len(cols)))
    np.savetxt(buf, table, delimiter=",", header=",".join(LOG_COLUMNS + ("phase", "task_state")),
               comments="", fmt="%.6g")
    return buf.getvalue()


def plot_mission(result: MissionResult):
    """Top view: every berth, the path coloured by phase, the staging poses and where each
    phase ended; returns the figure."""
    from mppidock.plots import plt

    log, phases = result.log, result.metrics["phases"]
    fig, ax = plt.subplots(figsize=(8, 7))
    world = result.world
    for b in world.boxes:
        c = b.corners()
        ax.fill(c[:, 0], c[:, 1], color="0.35", lw=0)
    for c in world.circles:
        ax.add_patch(plt.Circle((c.x, c.y), c.radius, color="0.35"))
    for b in result.metrics["docks"]:
        x, y, yaw = b["pose"]
        ax.annotate(b["id"], (x, y), ha="center", va="center", fontsize=12, weight="bold")
    cmap = plt.get_cmap("tab10")
    x, y = log["x"], log["y"]
    for i, ph in enumerate(phases):
        rows = np.flatnonzero(result.phase[:len(x)] == i)
        if rows.size == 0:
            continue
        r = np.append(rows, rows[-1] + 1) if rows[-1] + 1 < len(x) else rows
        ok = "ok" if ph.get("success") else ph.get("error_name") or "failed"
        ax.plot(x[r], y[r], color=cmap(i % 10), lw=2, label=f"{i + 1}. {ph['label']} ({ok})")
    ax.plot(x[:1], y[:1], "ko", ms=6, label="start")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    m = result.metrics
    ax.set_title(f"mission: {'success' if m['success'] else 'failed: ' + m['error_name']}, "
                 f"{m['num_retries']} retries, {m['sim_time_s'] or 0:.0f} s")
    ax.legend(loc="best", fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


MISSION_OUTPUTS = ("metrics.json", "events.jsonl", "trajectory.csv", "mission.png")


def write_mission(result: MissionResult, out: Path, argv=None, mission=None) -> list[str]:
    """Write :data:`MISSION_OUTPUTS` into ``out``, each atomically."""
    from mppidock.io import save_figure, write_json, write_text
    from mppidock.plots import plt
    from mppidock.procedure.request import events_jsonl
    from mppidock.provenance import provenance

    out.mkdir(parents=True, exist_ok=True)
    metrics = dict(result.metrics)
    if mission is not None:
        metrics["provenance"] = provenance(argv, "embedded", mission.config, mission.preset)
    write_json(out / "metrics.json", metrics)
    write_text(out / "events.jsonl", events_jsonl(result.events))
    written = ["metrics.json", "events.jsonl"]
    if len(result.log.get("t", ())):
        write_text(out / "trajectory.csv", trajectory_csv(result))
        fig = plot_mission(result)
        try:
            save_figure(fig, out / "mission.png", dpi=100)
        finally:
            plt.close(fig)
        written += ["trajectory.csv", "mission.png"]
    return written


__all__ = ["Mission", "MissionResult", "Phase", "STATE_CODE", "load_mission",
           "parse_mission", "plot_mission", "run_mission", "trajectory_csv", "write_mission"]
