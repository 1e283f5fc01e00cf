"""``mppidock run --docks FILE --dock-id ID``: one docking request from the command line
(docs/procedure.md). Kept apart from :mod:`mppidock.commands.run`, which only hands over
when ``--docks`` or ``--dock-id`` is given."""

from __future__ import annotations

import sys
from pathlib import Path

from mppidock.errors import ParameterError

# run's flags the procedure does not take (each would need the procedure to honour it)
_NOT_WITH_DOCKS = (("oracle_dock", "--oracle-dock"), ("gui", "--gui"), ("video", "--video"),
                   ("record", "--record"), ("obstacles_random", "--obstacles-random"))

FLAG_NAMES = {"docks": "--docks", "dock_id": "--dock-id"}

TABLE_KEYS = ("outcome", "success", "error_code", "error_name", "num_retries", "task_state",
              "dock_id", "docked_at_s", "position_error_m", "heading_error_deg",
              "min_clearance_m", "sim_time_s", "wall_time_s")


def build_request(args):
    """Check the flags of a docking request: ``(config, preset, database, start, true
    pose or None, disturbance, obstacles, out)``; ``ParameterError`` on bad input."""
    import time

    from mppidock import bounds
    from mppidock.commands.run import parse_obstacle_flags
    from mppidock.config import load_config_and_preset
    from mppidock.evaluation.params import draw_disturbance
    from mppidock.procedure.database import load_docks
    from mppidock.sim.scenarios import SCENARIOS, scenario_start
    from mppidock.sim.seeding import check_seed, episode_streams

    if args.docks is None:
        raise ParameterError("dock_id", "{dock_id} needs {docks} FILE (the dock database)")
    if args.dock_id is None:
        raise ParameterError("docks", "{docks} needs {dock_id} ID (the berth to dock in)")
    for name, flag in _NOT_WITH_DOCKS:
        value = getattr(args, name, None)
        if value not in (None, False):
            raise ParameterError("docks", f"{flag} is not available with {{docks}} (a "
                                 "docking request)")
    if args.backend != "embedded":
        raise ParameterError("backend", "{backend} must be embedded with {docks}")
    if args.hold_after:
        raise ParameterError("hold_after", "{hold_after} is not available with {docks}")
    check_seed(args.seed)
    cfg, preset = load_config_and_preset(args.config)
    db = load_docks(args.docks, cfg.dock)
    berth = db.get(args.dock_id)
    true_pose = None
    if args.dock is not None:
        true_pose = bounds.check_pose("dock", args.dock, "dock")
    if args.start is not None and args.scenario is not None:
        raise ValueError("give either --scenario or --start, not both")
    if args.start is not None:
        start = bounds.check_pose("start", args.start, "start")
    else:
        scenario = args.scenario or "front"
        if scenario not in SCENARIOS:
            raise ParameterError("scenario", "{scenario} {got!r} is not a start preset "
                                 "with {docks}; expected one of {names}", got=scenario,
                                 names=", ".join(SCENARIOS))
        ref = true_pose if true_pose is not None else (
            berth.pose if berth is not None else db.berths[0].pose)
        start = tuple(float(v) for v in scenario_start(scenario, ref))
    if args.duration is not None:
        bounds.check_duration("duration", args.duration, cfg.sim.dt)
    cur = getattr(args, "current", None) or (0.0, 0.0)
    wind = getattr(args, "wind", None) or (0.0, 0.0)
    disturbance = draw_disturbance(episode_streams(args.seed).disturbance, cur[0], wind[0],
                                   cur[1], wind[1])
    bounds.check_current("current_speed", disturbance.current_speed, cfg.vessel)
    bounds.check_wind("wind_force", disturbance.wind_force, cfg.vessel)
    obstacles = parse_obstacle_flags(getattr(args, "obstacle", None))
    out = Path(args.out) if args.out else Path("runs") / time.strftime("%Y%m%d-%H%M%S")
    bounds.check_out_dir("out", out)
    if berth is not None:  # the world must be valid before any work
        from mppidock.procedure.driver import procedure_spec
        from mppidock.sim.spec import validate_spec

        validate_spec(procedure_spec(cfg, db, berth.id, start, seed=args.seed,
                                     true_pose=true_pose, disturbance=disturbance,
                                     duration=args.duration or 600.0, obstacles=obstacles))
    return cfg, preset, db, start, true_pose, disturbance, obstacles, out


def main(args) -> int:
    """The docking request of ``mppidock run`` (see the module docstring)."""
    from mppidock.cli import start_work
    from mppidock.commands.run import _fmt, write_outputs
    from mppidock.io import write_json, write_text
    from mppidock.procedure.driver import procedure_spec
    from mppidock.procedure.request import event_line, events_jsonl, run_dock_request
    from mppidock.provenance import provenance

    # the request's own flags, for the one-line message of bad input (mppidock.cli)
    args.flag_names = {**getattr(args, "flag_names", {}), **FLAG_NAMES}
    cfg, preset, db, start, true_pose, disturbance, obstacles, out = build_request(args)
    start_work(args)
    quiet = args.quiet
    from mppidock.procedure.request import stderr_reporters

    notice, progress, on_event = stderr_reporters(
        quiet, 10, f"mppidock run: dock request {args.dock_id!r} of {args.docks} from "
        f"({start[0]:.2f}, {start[1]:.2f}, {start[2]:.2f}), seed {args.seed}")
    duration = args.duration or 600.0
    result = run_dock_request(cfg, db, args.dock_id, start, seed=args.seed,
                              true_pose=true_pose, disturbance=disturbance,
                              duration=duration, obstacles=obstacles,
                              keep_scene=True, notice=notice, progress=progress,
                              on_event=on_event)
    out.mkdir(parents=True, exist_ok=True)
    if result.simulated:
        spec = procedure_spec(cfg, db, args.dock_id, start, seed=args.seed,
                              true_pose=true_pose, disturbance=disturbance,
                              duration=duration, obstacles=obstacles)
        written = write_outputs(result, spec, out, args.argv, args.animate, args.gif_speed,
                                None, preset, release=True)
    else:
        if not quiet:
            for e in result.events:
                print(event_line(e), file=sys.stderr)
        metrics = dict(result.metrics)
        metrics["provenance"] = provenance(args.argv, "embedded", cfg, preset)
        write_json(out / "metrics.json", metrics)
        written = ["metrics.json"]
    write_text(out / "events.jsonl", events_jsonl(result.events))
    written.append("events.jsonl")
    width = max(len(k) for k in TABLE_KEYS)
    for k in TABLE_KEYS:
        print(f"{k:<{width}}  {_fmt(result.metrics.get(k))}")
    print(f"{'reason':<{width}}  {result.metrics.get('reason')}")
    print(f"wrote {out}/: {', '.join(written)}")
    return 0
