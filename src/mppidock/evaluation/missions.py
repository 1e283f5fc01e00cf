"""The ``mission`` family of an evaluation campaign (docs/evaluation.md, "The mission
family"; docs/procedure.md, "Mission campaigns").

An episode of the family is a whole mission rather than one approach: from the episode's
seed, :func:`mppidock.procedure.campaign.draw_mission_tables` (the generator of
``mppidock mission --random``) draws a dock database of 3 berths in a 60 m square, a start
and the mission ``dock B1 -> hold -> undock -> station_keep -> dock B2``; the episode runs
it with :func:`mppidock.procedure.mission.run_mission` under the campaign's current and
wind. The campaign machinery is the one of every family: the planned
:class:`~mppidock.evaluation.params.Task` carries an :class:`~mppidock.sim.spec.EpisodeSpec`
(scenario ``mission``, the procedure's world of every berth, the first berth as the loop's),
:func:`run_family_episode` is the episode function (it hands every other family to
:func:`~mppidock.sim.episode.run_episode`), the record's metrics hold every key of
:data:`~mppidock.sim.metrics.METRIC_KEYS` plus the mission's own (:func:`episode_metrics`),
and :func:`mission_summary` adds per-phase successes and error codes to a group's summary.
Each mission episode's file is written to ``DIR/missions/`` so that a failure's replay
command is ``mppidock mission DIR/missions/<file>.toml``.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mppidock.errors import ParameterError

MISSION = "mission"  # the family's name (eval --scenarios)
MISSIONS_DIR = "missions"  # a campaign's mission files (the replay commands)

# campaign parameters the mission family does not take (the mission file has no such key)
_NOT_WITH_MISSION = (("dock", None), ("random_dock", False), ("duration", None),
                     ("oracle_dock", False), ("hold_after", 0.0), ("obstacles", ()))


def check_mission_params(params) -> None:
    """``ParameterError`` (on the parameter) when ``params`` asks the mission family for
    something a mission cannot do: its own dock pose, a duration (a mission's phases have
    their own time limits), the oracle dock, ``hold_after``, extra obstacles or another
    backend than ``embedded``."""
    for name, default in _NOT_WITH_MISSION:
        value = getattr(params, name)
        if value != default and not (name == "random_dock" and not value):
            raise ParameterError(name, f"{{{name}}} is not available with the mission "
                                 "scenario (a mission draws its own harbour and time limits)")
    if params.backend != "embedded":
        raise ParameterError("backend", "{backend} must be embedded with the mission scenario")


def drawn_mission(seed: int, config, disturbance, preset: str | None = None):
    """The :class:`~mppidock.procedure.mission.Mission` of episode ``seed``: the tables of
    :func:`~mppidock.procedure.campaign.draw_mission_tables`, run with ``config`` under
    ``disturbance`` (a :class:`~mppidock.config.Disturbance`)."""
    import dataclasses

    from mppidock.procedure.campaign import draw_mission_tables
    from mppidock.procedure.mission import parse_mission

    tables = draw_mission_tables(int(seed), config)
    mission = parse_mission(tables, f"drawn mission (seed {seed})")
    return dataclasses.replace(
        mission, config=config, preset=preset or config.name,
        current=(float(disturbance.current_speed), float(disturbance.current_dir)),
        wind=(float(disturbance.wind_force), float(disturbance.wind_dir)))


def plan_mission_task(params, entry, index: int, seed: int, disturbance):
    """The :class:`~mppidock.evaluation.params.Task` of mission episode ``index`` (seed
    ``seed``) for the configuration ``entry``: its start, its first berth as the task's
    dock, the spec of :func:`~mppidock.procedure.mission.mission_spec`."""
    from mppidock.evaluation.params import Task
    from mppidock.procedure.mission import _time_budget, mission_spec
    from mppidock.world.frames import relative

    mission = drawn_mission(seed, entry.config, disturbance, entry.preset)
    first = next(p.dock_id for p in mission.phases if p.task == "dock")
    spec = mission_spec(mission, first, _time_budget(mission))
    dock = mission.database.get(first).pose
    start = tuple(float(v) for v in mission.start)
    local = tuple(float(v) for v in relative(dock, start))
    return Task(entry.name, MISSION, index, seed, start, tuple(float(v) for v in dock), local,
                disturbance, spec)


def run_family_episode(spec):
    """The campaign's default episode function: a mission for a ``mission`` spec
    (:func:`run_mission_episode`), else :func:`~mppidock.sim.episode.run_episode`."""
    if spec.scenario == MISSION:
        return run_mission_episode(spec)
    from mppidock.sim.episode import run_episode

    return run_episode(spec)


def run_mission_episode(spec) -> dict:
    """Run the mission of a ``mission`` spec (drawn again from its seed, configuration and
    disturbance) and return its :func:`episode_metrics`."""
    import dataclasses

    from mppidock.procedure.mission import run_mission

    # the spec's configuration holds the first berth as its dock; the berths' dimensions are
    # the configuration's (the drawn berths have the default size)
    mission = drawn_mission(spec.seed, spec.config, spec.disturbance)
    if not np.allclose(mission.start, spec.start, rtol=0, atol=1e-9):
        raise ValueError(f"mission episode seed {spec.seed}: the spec's start "
                         f"{list(spec.start)} is not the drawn mission's {list(mission.start)}")
    mission = dataclasses.replace(mission, config=spec.config)
    result = run_mission(mission)
    return episode_metrics(result.metrics, spec)


def phase_names(phases: Sequence[dict]) -> list[str]:
    """Column names of a mission's phases: the task, numbered when it repeats
    (``dock1, hold, undock, station_keep, dock2``)."""
    tasks = [p["task"] for p in phases]
    count: dict[str, int] = {}
    names = []
    for t in tasks:
        count[t] = count.get(t, 0) + 1
        names.append(f"{t}{count[t]}" if tasks.count(t) > 1 else t)
    return names


def mission_outcome(m: dict) -> str:
    """The episode ``outcome`` of a mission's metrics ``m``: ``docked`` (every phase
    succeeded), ``collided``, ``error`` (the simulation raised), ``timeout`` (a phase's
    time limit, 999) or ``aborted`` (the procedure gave up: 901-905)."""
    from mppidock.procedure import codes

    if m["success"]:
        return "docked"
    if m["collided"]:
        return "collided"
    fail = m["phases"][m["failed_phase"]] if m.get("failed_phase") is not None else {}
    if m["error_code"] == codes.UNKNOWN:
        return "timeout" if "time limit" in str(fail.get("reason")) else "error"
    return "aborted"


def episode_metrics(m: dict, spec) -> dict:
    """A mission's metrics (docs/outputs.md, "Missions") as a campaign record's: every key
    of :data:`~mppidock.sim.metrics.METRIC_KEYS` (``success`` the mission's, the position and
    heading errors and ``docked_at_s`` of its last docking phase, ``error`` naming the code
    and phase of a failure) and the mission's own keys (docs/outputs.md, "Mission
    campaign records")."""
    from mppidock.sim.metrics import METRIC_KEYS

    out: dict[str, Any] = {k: None for k in METRIC_KEYS}
    phases = m["phases"]
    names = phase_names(phases)
    docks = [p for p in phases if p["task"] == "dock" and p.get("state") != "skipped"]
    last = docks[-1] if docks else {}
    d = spec.disturbance
    out.update(
        outcome=mission_outcome(m), success=bool(m["success"]), strict_success=False,
        collided=bool(m["collided"]),
        docked_at_s=last.get("end_s") if m["success"] else None,
        position_error_m=last.get("position_error_m"),
        heading_error_deg=last.get("heading_error_deg"),
        min_clearance_m=m.get("min_clearance_m"), path_length_m=m.get("path_length_m"),
        sim_time_s=m.get("sim_time_s"), wall_time_s=m.get("wall_time_s"),
        scenario=MISSION, seed=spec.seed, start=list(spec.start), dock=list(spec.dock),
        backend="embedded", oracle_dock=False, current=[d.current_speed, d.current_dir],
        wind=[d.wind_force, d.wind_dir])
    if not m["success"]:
        fail = phases[m["failed_phase"]]
        out["error"] = (f"{m['error_code']} {m['error_name']} in phase {fail['index'] + 1} "
                        f"({fail['label']}): {fail.get('reason')}")
    out.update(error_code=int(m["error_code"]), error_name=m["error_name"],
               failed_phase=m["failed_phase"], num_retries=int(m["num_retries"]),
               docks=m["docks"])
    for name, p in zip(names, phases, strict=True):
        out[f"{name}_state"] = p.get("state")
        out[f"{name}_success"] = bool(p.get("success"))
        out[f"{name}_s"] = p.get("duration_s")
    keep = next((p for p in phases if p["task"] == "station_keep"), {})
    for k in ("vrx_score", "mean_position_error_m", "mean_heading_error_deg"):
        out[f"keep_{k}"] = keep.get(k)
    out["phases"] = [{k: p.get(k) for k in ("index", "task", "label", "dock_id", "state",
                                            "success", "error_code", "error_name",
                                            "num_retries", "collided", "start_s", "end_s",
                                            "duration_s", "min_clearance_m", "reason")}
                     for p in phases]
    return out


def _spread(values) -> dict:
    from mppidock.evaluation.stats import spread

    return spread(values)


def mission_summary(records: Sequence[dict]) -> dict | None:
    """The mission part of a group's summary (``None`` without mission records):
    ``missions``, ``successes``, ``collisions``, per phase ``{attempted, succeeded,
    duration_s (n, median, p95 over the attempted)}``, ``undock_success_of_docked`` ``[k,
    n]`` (undockings that succeeded, of the episodes whose first docking did),
    ``error_codes`` (name -> count over the missions), ``retries`` (total, missions with
    any), ``mission_time_s`` and ``keep_vrx_score`` spreads."""
    from mppidock.procedure import codes

    ms = [r["metrics"] for r in records if r.get("scenario") == MISSION]
    if not ms:
        return None
    phases: dict[str, dict] = {}
    for m in ms:
        if not m.get("phases"):  # an episode that raised has no phases
            continue
        for name, p in zip(phase_names(m["phases"]), m["phases"], strict=True):
            g = phases.setdefault(name, {"attempted": 0, "succeeded": 0, "_t": []})
            if p.get("state") in (None, "skipped"):
                continue
            g["attempted"] += 1
            g["succeeded"] += bool(p.get("success"))
            g["_t"].append(p.get("duration_s"))
    for g in phases.values():
        g["duration_s"] = _spread(g.pop("_t"))
    first_dock = next((n for n in phases if n.startswith("dock")), None)
    docked = [m for m in ms if first_dock and m.get(f"{first_dock}_success")]
    found = sorted({m.get("error_code") if m.get("error_code") is not None else codes.UNKNOWN
                    for m in ms})
    return {
        "missions": len(ms),
        "successes": sum(bool(m.get("success")) for m in ms),
        "collisions": sum(bool(m.get("collided")) for m in ms),
        "phases": phases,
        "undock_success_of_docked": [sum(bool(m.get("undock_success")) for m in docked),
                                     len(docked)],
        "error_codes": {codes.error_name(c): sum((m.get("error_code") if m.get("error_code")
                                                  is not None else codes.UNKNOWN) == c
                                                 for m in ms) for c in found},
        "retries": {"total": int(sum(m.get("num_retries") or 0 for m in ms)),
                    "missions_with_retries": sum(bool(m.get("num_retries")) for m in ms)},
        "mission_time_s": _spread(m.get("sim_time_s") for m in ms if m.get("success")),
        "keep_vrx_score": _spread(m.get("keep_vrx_score") for m in ms),
    }


def mission_table(summary: dict) -> str:
    """Markdown table of every configuration's mission group (empty without one): the
    missions, the per-phase successes, undockings of the docked, error codes, retries and
    the median / p95 time of the successful missions and of each phase."""
    results = summary["results"]
    rows = []
    names: list[str] = []
    for cfg in summary["campaign"]["configs"]:
        g = (results.get(cfg) or {}).get(MISSION) or {}
        ms = g.get("mission")
        if not ms:
            continue
        names = names or list(ms["phases"])
        rows.append((cfg, g, ms))
    if not rows:
        return ""

    def num(x, digits=0):
        return "-" if x is None else f"{x:.{digits}f}"

    head = ["config", "missions [95% CI]", "collided",
            *(f"{n} ok/tried (med s)" for n in names), "undocked of docked", "error codes",
            "retries", "mission time med/p95 [s]"]
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    for cfg, g, ms in rows:
        from mppidock.evaluation.report import success_cells

        cells = [cfg, success_cells(g)[0], str(ms["collisions"])]
        for n in names:
            p = ms["phases"].get(n, {"attempted": 0, "succeeded": 0, "duration_s": {}})
            cells.append(f"{p['succeeded']}/{p['attempted']} "
                         f"({num(p['duration_s'].get('median'))})")
        k, n = ms["undock_success_of_docked"]
        cells += [f"{k}/{n}", ", ".join(f"{c} {v}" for c, v in ms["error_codes"].items()),
                  f"{ms['retries']['total']} in {ms['retries']['missions_with_retries']}",
                  f"{num(ms['mission_time_s']['median'])} / {num(ms['mission_time_s']['p95'])}"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def mission_file(record: dict, out_dir=None) -> Path:
    """Where a campaign keeps the mission file of ``record``:
    ``DIR/missions/<config>_<index>.toml`` (``out_dir`` ``None``: relative to the
    campaign folder)."""
    name = f"{_safe_config(record)}_{int(record['index']):03d}.toml"
    return _missions_dir(out_dir) / name


def _safe_config(record: dict) -> str:
    """``record``'s configuration name as a file name (odd characters become ``_``)."""
    return re.sub(r"[^A-Za-z0-9_.+-]", "_", str(record["config"]))


def _missions_dir(out_dir) -> Path:
    return (Path(out_dir) if out_dir is not None else Path(".")) / MISSIONS_DIR


def mission_config_file(record: dict, out_dir=None) -> Path:
    """Where a campaign keeps the configuration of ``record``'s mission file when
    ``eval --faults`` added faults to it: ``DIR/missions/<config>.config.toml``."""
    return _missions_dir(out_dir) / f"{_safe_config(record)}.config.toml"


def mission_config_text(entry) -> str:
    """The whole configuration of ``entry`` as TOML (what ``mppidock config`` prints)."""
    from mppidock.config.toml import to_dict, to_toml

    return to_toml(to_dict(entry.config))


def mission_file_text(record: dict, entry) -> str:
    """The mission file that replays ``record`` alone (``mppidock mission FILE``): its drawn
    harbour, start, seed and phases, the configuration (its source, a preset or an absolute
    TOML path; with faults added by ``eval --faults``, the whole configuration in
    :func:`mission_config_file` beside it) and the episode's current and wind."""
    from mppidock.evaluation.report import added_faults
    from mppidock.procedure.campaign import draw_mission_tables, mission_toml

    tables = draw_mission_tables(int(record["seed"]), entry.config)
    head = []
    if added_faults(entry):
        head.append(f"config = {_toml_str(mission_config_file(record).name)}")
    elif entry.source != "default":
        head.append(f"config = {_toml_str(entry.source)}")
    cs, cd, wf, wd = record.get("disturbance") or (0.0, 0.0, 0.0, 0.0)
    if cs:
        head.append(f"current = [{float(cs)!r}, {float(cd)!r}]")
    if wf:
        head.append(f"wind = [{float(wf)!r}, {float(wd)!r}]")
    return "\n".join(head + [mission_toml(tables)])


def _toml_str(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def write_mission_files(out_dir, records: Sequence[dict], configs) -> None:
    """Write the mission file of every mission record into ``DIR/missions/`` (each
    atomically; a file already there is left as it is: the same seed draws the same)."""
    from mppidock.evaluation.report import added_faults
    from mppidock.io import write_text

    by_name = {e.name: e for e in configs}
    for r in records:
        if r.get("scenario") != MISSION:
            continue
        path = mission_file(r, out_dir)
        entry = by_name[r["config"]]
        if added_faults(entry):
            cfg_path = mission_config_file(r, out_dir)
            if not cfg_path.exists():
                write_text(cfg_path, mission_config_text(entry))
        if not path.exists():
            write_text(path, mission_file_text(r, entry))


def replay_command(record: dict, out_dir=None) -> str:
    """``mppidock mission DIR/missions/<config>_<index>.toml`` for ``record``."""
    import shlex

    return shlex.join(["mppidock", "mission", str(mission_file(record, out_dir))])


__all__ = ["MISSION", "MISSIONS_DIR", "check_mission_params", "drawn_mission",
           "episode_metrics", "mission_file", "mission_file_text", "mission_outcome",
           "mission_summary", "mission_table", "phase_names", "plan_mission_task",
           "replay_command", "run_family_episode", "run_mission_episode",
           "write_mission_files"]
