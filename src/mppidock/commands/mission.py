"""``mppidock mission FILE.toml``: a sequence of docking, holding, undocking and station
keeping tasks (docs/procedure.md, "Missions")."""

from __future__ import annotations

import argparse
from pathlib import Path

from mppidock.cli import nonempty

FLAG_NAMES = {"mission": "FILE", "docks": "FILE's docks", "out": "--out",
              "random": "--random", "seed": "--seed"}


def register(sub) -> None:
    p = sub.add_parser(
        "mission", help="run a mission: dock, hold, undock, station-keep, dock again",
        description="Run the mission FILE.toml (docs/procedure.md) and write metrics.json "
                    "(per phase and for the whole mission), events.jsonl, trajectory.csv "
                    "(with a phase column) and mission.png into --out. Exits 0 whether or "
                    "not the mission succeeded (see success and error_code in metrics.json); "
                    "2 on a bad mission or dock database file, with nothing written.")
    p.add_argument("mission", type=nonempty, metavar="FILE", nargs="?", default=None,
                   help="mission TOML (docks, start, [[phases]]); see examples/mission.toml")
    p.add_argument("--random", type=int, default=None, metavar="N",
                   help="instead of FILE: a campaign of N drawn missions (3 berths in a 60 m "
                        "square, a mission over two; episode seeds --seed .. --seed + N - 1, "
                        "default from 0); writes missions/, campaign.csv, summary.json "
                        "(`mppidock eval --scenarios mission` runs the same generator with "
                        "eval's workers, resume and reports)")
    p.add_argument("--out", type=nonempty, default=None,
                   help="output folder (default runs/mission-<timestamp>)")
    p.add_argument("--seed", type=int, default=None,
                   help="episode seed, replacing the file's seed")
    p.add_argument("--quiet", action="store_true", help="print only the summary")
    p.set_defaults(func=main, flag_names=FLAG_NAMES)


def main(args: argparse.Namespace) -> int:
    import dataclasses
    import time

    from mppidock.bounds import check_out_dir
    from mppidock.cli import start_work
    from mppidock.errors import ParameterError
    from mppidock.procedure.mission import load_mission, run_mission, write_mission
    from mppidock.sim.seeding import check_seed

    if args.random is not None:
        return _campaign(args)
    if args.mission is None:
        raise ParameterError("mission", "give a mission FILE.toml or --random N")
    mission = load_mission(args.mission)
    if args.seed is not None:
        try:
            check_seed(args.seed)
        except (ValueError, TypeError):
            raise ParameterError("seed", "--seed must be a non-negative integer, got {got!r}",
                                 got=args.seed) from None
        mission = dataclasses.replace(mission, seed=args.seed)
    from mppidock.procedure.mission import mission_spec
    from mppidock.sim.spec import validate_spec

    ids = [p.dock_id for p in mission.phases if p.task == "dock"
           and mission.database.get(p.dock_id) is not None]
    validate_spec(mission_spec(mission, ids[0] if ids else mission.database.berths[0].id,
                               600.0))
    out = Path(args.out) if args.out else Path("runs") / time.strftime("mission-%Y%m%d-%H%M%S")
    check_out_dir("out", out)
    start_work(args)
    from mppidock.procedure.request import stderr_reporters

    notice, progress, on_event = stderr_reporters(
        args.quiet, 20, f"mppidock mission: {args.mission}: "
        f"{' -> '.join(p.label() for p in mission.phases)}, seed {mission.seed}")
    result = run_mission(mission, notice=notice, progress=progress, on_event=on_event)
    written = write_mission(result, out, args.argv, mission)
    m = result.metrics
    for p in m["phases"]:
        extra = ""
        if p.get("vrx_score") is not None:
            extra = (f"  vrx {p['vrx_score']:.3f}, mean {p['mean_position_error_m']:.3f} m / "
                     f"{p['mean_heading_error_deg']:.2f} deg")
        print(f"{p['index'] + 1:>2}. {p['label']:<22} {p.get('state', '-'):<9} "
              f"{'ok' if p.get('success') else (p.get('error_name') or '-'):<22} "
              f"retries {p.get('num_retries') or 0}{extra}")
    print(f"success {str(m['success']).lower()}, error_code {m['error_code']} "
          f"({m['error_name']}), retries {m['num_retries']}, collided "
          f"{str(m['collided']).lower()}, {m['sim_time_s'] or 0:.1f} s simulated")
    print(f"wrote {out}/: {', '.join(written)}")
    return 0


def _campaign(args: argparse.Namespace) -> int:
    import time

    from mppidock.bounds import MAX_EPISODES, check_out_dir
    from mppidock.cli import start_work
    from mppidock.errors import ParameterError
    from mppidock.procedure.campaign import run_campaign
    from mppidock.sim.seeding import check_seed

    if args.mission is not None:
        raise ParameterError("random", "--random N draws its missions; give no FILE with it")
    if not 1 <= args.random <= MAX_EPISODES:
        raise ParameterError("random", "--random must be an integer in [1, {m}], got {got}",
                             m=MAX_EPISODES, got=args.random)
    seed = 0 if args.seed is None else args.seed
    try:
        check_seed(seed)
    except (ValueError, TypeError):
        raise ParameterError("seed", "--seed must be a non-negative integer, got {got!r}",
                             got=seed) from None
    out = Path(args.out) if args.out else Path("runs") / time.strftime("missions-%Y%m%d-%H%M%S")
    check_out_dir("out", out)
    start_work(args)
    s = run_campaign(args.random, seed, out,
                     report=(lambda line: None) if args.quiet else print)
    print(f"missions {s['mission_success']}/{s['episodes']} succeeded, {s['collisions']} "
          f"collided; undocked {s['undock_success_of_docked'][0]}/"
          f"{s['undock_success_of_docked'][1]} of those docked; error codes {s['error_codes']}")
    for name, p in s["phases"].items():
        print(f"  {name:<13} {p['succeeded']}/{p['attempted']}")
    for f in s["failures"]:
        print(f"  failed: episode {f['episode']} {f['error_name']} ({f['error_code']}) in "
              f"phase {f['failed_phase']}: {f['replay']}")
    print(f"wrote {out}/: missions/, campaign.csv, summary.json")
    return 0
