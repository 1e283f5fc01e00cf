"""Missions: a sequence of tasks over one docking loop (``mppidock mission FILE.toml``,
docs/procedure.md, "Missions").

The file format and its checks: :mod:`mppidock.procedure.mission_file` (re-exported here).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mppidock.procedure import codes
from mppidock.procedure.mission_file import (  # noqa: F401 - re-exported
    DOCK_TIME_LIMIT_S,
    MAX_PHASES,
    TASKS,
    UNDOCK_TIME_LIMIT_S,
    Mission,
    Phase,
    load_mission,
    parse_mission,
)

# task state -> number in trajectory.csv's task_state column
STATE_CODE = {"stage": 0, "detect": 1, "approach": 2, "hold": 3, "docked": 4, "retry": 5,
              "failed": 6, "undock": 7, "undocked": 8, "keep": 9, "kept": 10, "held": 11}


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
