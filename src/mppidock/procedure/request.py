"""One DockRobot-like request: dock in the berth ``dock_id`` of a dock database
(``mppidock run --docks FILE --dock-id ID``, docs/procedure.md).

:func:`run_dock_request` answers a request whose id is not in the database with error 901
and a berth this vessel cannot enter with 902, without simulating; otherwise it runs a
:class:`~mppidock.procedure.tasks.DockingTask` over a
:class:`~mppidock.procedure.driver.ProcedureRun` and returns the episode's metrics with the
task's result: ``success`` (the task docked and the true berth's success criteria held over
the hold), ``error_code``, ``error_name``, ``num_retries`` and the events.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from mppidock.procedure import codes
from mppidock.procedure.tasks import DockingParams, DockingTask, Event


@dataclass
class RequestResult:
    """What :func:`run_dock_request` returns."""

    metrics: dict
    events: list[Event]
    log: dict = field(default_factory=dict)
    scene: object = None
    simulated: bool = True


def dock_not_valid(berth, vessel, params: DockingParams) -> str | None:
    """Why this vessel cannot dock in ``berth`` (error 902), else ``None``: the berth must
    be wider than the beam plus the critical clearance and the funnel margin either side,
    and deeper than the hull is long."""
    need = vessel.beam + 2 * (params.clearance_critical_m + params.funnel_margin_m)
    if berth.width - 0.1 < need:  # 0.1: the default wall thickness (center lines)
        return (f"berth {berth.id!r} is {berth.width:g} m wide; the vessel needs at least "
                f"{need + 0.1:g} m (beam {vessel.beam:g} m plus clearance either side)")
    if berth.depth < vessel.length:
        return (f"berth {berth.id!r} is {berth.depth:g} m deep; the hull is "
                f"{vessel.length:g} m long")
    return None


def result_fields(task, success: bool, collided: bool) -> dict:
    code = task.error_code if not success and task.error_code else (
        codes.NONE if success else codes.UNKNOWN)
    return {"success": bool(success), "collided": bool(collided), "error_code": int(code),
            "error_name": codes.error_name(code), "num_retries": int(task.num_retries)}


def _unsimulated(config, database, dock_id, start, seed, code, reason) -> RequestResult:
    ev = Event(0.0, "dock", "failed", reason, code, 0)
    metrics = {"outcome": "failed", "success": False, "collided": False,
               "error_code": code, "error_name": codes.error_name(code), "num_retries": 0,
               "dock_id": dock_id, "docks": database.ids, "task_state": "failed",
               "start": [float(v) for v in start], "seed": seed, "sim_time_s": 0.0,
               "reason": reason}
    return RequestResult(metrics, [ev], simulated=False)


def run_dock_request(config, database, dock_id: str, start, *, seed: int = 0,
                     true_pose=None, disturbance=None, duration: float = 600.0,
                     obstacles: tuple = (), params: DockingParams | None = None,
                     perturbation=None, keep_scene: bool = False, notice=None,
                     progress=None, on_event=None) -> RequestResult:
    """Run one docking request (see the module docstring). ``true_pose``: where the berth
    really is when the database is wrong about it (default: where the database says)."""
    import time
    from dataclasses import replace

    from mppidock.procedure.driver import ProcedureRun, procedure_spec

    params = params or DockingParams()
    berth = database.get(dock_id)
    if berth is None:
        return _unsimulated(config, database, dock_id, start, seed, codes.DOCK_NOT_IN_DB,
                            f"dock id {dock_id!r} is not in the database (ids: "
                            f"{', '.join(database.ids)})")
    why = dock_not_valid(berth, config.vessel, params)
    if why is not None:
        return _unsimulated(config, database, dock_id, start, seed, codes.DOCK_NOT_VALID, why)
    spec = procedure_spec(config, database, dock_id, start, seed=seed, true_pose=true_pose,
                          disturbance=disturbance, duration=duration, obstacles=obstacles,
                          scenario="dock_request")
    from mppidock.sim.spec import validate_spec

    validate_spec(spec)
    t_begin = time.perf_counter()
    snaps = None
    observers = []
    if keep_scene:
        from mppidock.logs.rundir import SceneRecorder

        snaps = SceneRecorder()
        observers.append(snaps)
    if progress is not None:
        observers.append(lambda tick: progress(tick.t, tick.state)
                         if tick.index % 10 == 0 else None)
    from threadpoolctl import threadpool_limits

    with ProcedureRun(spec, database, dock_id, rollouts_kept=20 if keep_scene else 0,
                      perturbation=perturbation, notice=notice, observers=observers,
                      on_event=on_event) as pr:
        pr.reset()
        startup = time.perf_counter() - t_begin
        task = DockingTask(berth, params, vessel_length=config.vessel.length,
                           vessel_beam=config.vessel.beam,
                           wall_thickness=config.dock.wall_thickness)
        with threadpool_limits(limits=1):
            rec = pr.run_task(task, "dock", duration, dock_id)
        pr.finish()
        loop = pr.loop
        metrics = replace(loop.metrics(), startup_s=startup).to_dict()
        log = loop.log()
        scene = snaps.scene(loop.last_scan) if snaps is not None else None
    success = task.state == "docked" and loop.monitor.docked
    collided = rec.collided or bool(metrics.get("collided"))
    fields = result_fields(task, success, collided)
    if task.state == "docked" and not loop.monitor.docked:
        fields["error_code"], fields["error_name"] = codes.UNKNOWN, codes.error_name(
            codes.UNKNOWN)
    metrics.update(fields)
    metrics["outcome"] = "docked" if success else ("collided" if collided else "failed")
    metrics["dock_id"] = dock_id
    metrics["docks"] = list(database.ids)
    metrics["task_state"] = task.state
    metrics["reason"] = task.events[-1].reason if task.events else None
    metrics["staging_pose"] = [float(v) for v in berth.staging_pose()]
    metrics["database_pose"] = [float(v) for v in berth.pose]
    if perturbation is not None:
        metrics["perturbation"] = {"kind": perturbation.kind, "magnitude": perturbation.magnitude,
                                   "duration_s": perturbation.duration, "at_m": perturbation.at_m,
                                   "started_s": pr.perturbed_at}
    return RequestResult(metrics, list(task.events), log, scene)


def stderr_reporters(quiet: bool, every_s: int, heading: str | None = None):
    """``(notice, progress, on_event)`` callbacks of a command: a notice line, the time and
    position every ``every_s`` simulated seconds, and each task event (:func:`event_line`;
    ``None`` when quiet), all on stderr and silent when ``quiet``; ``heading`` is printed
    first."""
    import sys

    if heading is not None and not quiet:
        print(heading, file=sys.stderr)

    def notice(message):
        if not quiet:
            print(f"  {message}", file=sys.stderr)

    def progress(t, state):
        if not quiet and int(round(t)) % every_s == 0:
            print(f"  t = {t:6.1f} s  pos ({state[0]:7.2f}, {state[1]:7.2f})", file=sys.stderr)

    def on_event(e):
        print(event_line(e), file=sys.stderr)

    return notice, progress, (None if quiet else on_event)


def event_line(e) -> str:
    """One event as the commands print it: ``[t] task: state (reason)``."""
    code = f" {e.error_code} {codes.error_name(e.error_code)}" if e.state == "failed" else ""
    return f"  [{e.t:7.1f} s] {e.task}: {e.state}{code} ({e.reason})"


def events_jsonl(events) -> str:
    """The events as JSON lines (one object per transition, in order)."""
    import json

    from mppidock.io import plain

    return "".join(json.dumps(plain(e.to_dict()), allow_nan=False) + "\n" for e in events)


__all__ = ["RequestResult", "dock_not_valid", "events_jsonl", "run_dock_request"]
