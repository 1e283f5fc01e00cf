"""``mppidock eval``: Monte Carlo evaluation campaigns over start families and configs."""

from __future__ import annotations

import argparse
import os
import sys
import time
from dataclasses import replace

from mppidock.cli import finite_float, nonempty, start_work
from mppidock.commands.run import (
    RawDisturbanceHelp,
    add_disturbance_flags,
    add_obstacle_flag,
    parse_obstacle_flags,
)
from mppidock.sim.backends import BACKENDS

# The episode function run_campaign uses; None means mppidock.sim.episode.run_episode.
# Tests set a module-level fake here.
EPISODE_FN = None

DESCRIPTION = """\
Run a Monte Carlo evaluation campaign: for every configuration (--config, repeatable), every
scenario family and every episode index, one docking episode from a random start, run in
parallel worker processes. Families are defined in the dock frame (origin at the dock center,
+x into the berth, open face toward -x): front = 6-15 m out within +-30 deg of -x; side =
5-12 m within +-30 deg of +y or -y; behind = 6-15 m within +-45 deg of +x; heading uniform;
starts closer than 0.3 m to a wall are redrawn. harbour (not in the default) = a quay behind
the berth, 2-6 moored boats beside it, 0-3 pilings in the approach and a start 8-25 m out at
any heading, all drawn from the episode seed (docs/evaluation.md). mission (not in the
default) = a whole mission per episode: 3 berths at random poses in a 60 m square, a start,
and dock B1 -> hold 10 s -> undock -> station keep 20 s -> dock B2 (docs/procedure.md); its
summary adds success per phase and error codes. An episode's seed depends
only on (campaign seed, family, index), so every configuration meets the same starts, and
each failure is listed with the `mppidock run` command that replays it alone.

Writes DIR/episodes.csv, summary.json, summary.md, summary.png, failures.txt, plus
campaign.json and episodes.jsonl (the append-only record --resume continues from).
Ctrl-C or SIGTERM stops cleanly (exit 130) and keeps the finished episodes. One process at
a time works on DIR (DIR/campaign.lock names it; a second one exits 2)."""

EPILOG = """\
examples:
  mppidock eval --episodes 50 --out runs/base
  mppidock eval --config default --config paper --scenarios front,behind --episodes 30
  mppidock eval --resume --out runs/base          # continue an interrupted campaign
  mppidock eval --executor ray --address auto --episodes 500 --out runs/big  # a Ray cluster
see docs/evaluation.md for the output files and the summary's fields."""


def register(sub) -> None:
    p = sub.add_parser("eval", help="run a Monte Carlo evaluation campaign",
                       description=DESCRIPTION, epilog=EPILOG,
                       formatter_class=RawDisturbanceHelp)
    p.add_argument("--config", action="append", type=nonempty, default=None, metavar="SPEC",
                   help="configuration: a preset (default, paper, realistic) or a TOML file; "
                        "repeat to compare several side by side on the same starts (default: "
                        "default)")
    p.add_argument("--scenarios", default=None, metavar="LIST",
                   help="comma-separated start families from front, side, behind, "
                        "harbour, mission (default: front,side,behind)")
    p.add_argument("--episodes", type=int, default=None, metavar="N",
                   help="episodes per configuration and scenario, >= 1 (default 20)")
    p.add_argument("--seed", type=int, default=None, metavar="S",
                   help="campaign seed, >= 0; episode seeds derive from it (default 0)")
    p.add_argument("--faults", default=None, metavar="NAME[,NAME...]",
                   help="one campaign condition per named fault: every configuration runs "
                        "again as CONFIG+NAME with that fault, drawn per episode from its "
                        "seed (start time, thruster); the summary gets one row per fault "
                        "and family (docs/faults.md); give it again with --resume")
    dock = p.add_mutually_exclusive_group()
    dock.add_argument("--dock", nargs=3, type=finite_float, default=None,
                      metavar=("X", "Y", "YAW"),
                      help="world dock pose [m, m, rad] (default: the configuration's, "
                           "10 -5 0)")
    dock.add_argument("--random-dock", action="store_true", default=None,
                      help="draw the dock pose per episode from its start stream: center "
                           "within 50 m of the origin, any yaw")
    p.add_argument("--duration", type=finite_float, default=None, metavar="S",
                   help="episode time limit [s] (default: the configuration's sim.duration)")
    p.add_argument("--oracle-dock", action="store_true", default=None,
                   help="ablation: the controller gets the true dock pose, not the perceived "
                        "one")
    p.add_argument("--backend", choices=BACKENDS, default=None,
                   help="simulation backend (default embedded)")
    add_disturbance_flags(p, "per episode from its seed")
    add_obstacle_flag(p)
    p.add_argument("--hold-after", type=finite_float, default=None, metavar="S",
                   help="keep simulating S seconds after a successful hold and report "
                        "left_berth (default 0)")
    p.add_argument("--out", type=nonempty, default=None, metavar="DIR",
                   help="campaign directory (default runs/eval-<timestamp>)")
    p.add_argument("--resume", action="store_true",
                   help="continue the interrupted campaign in --out DIR without re-running "
                        "its finished episodes; options not given are taken from the "
                        "campaign, options given must match it")
    p.add_argument("--record", action="store_true",
                   help="also record every episode run now as a ROS 2-typed MCAP file, "
                        "DIR/episodes/<config>_<family>_seed<seed>.mcap (docs/outputs.md; "
                        "replay one with `mppidock replay FILE`)")
    p.add_argument("--quiet", action="store_true",
                   help="no progress line on stderr (the summary table still goes to "
                        "stdout)")
    p.add_argument("--workers", type=int, default=None, metavar="W",
                   help="worker processes, >= 1 (default: all cores, os.cpu_count()); "
                        "1 runs episodes in this process")
    add_executor_flags(p)
    p.set_defaults(func=main, flag_names=FLAG_NAMES)


def add_executor_flags(p) -> None:
    """``--executor`` and ``--address`` (``eval`` and ``tune``; docs/scaling.md)."""
    from mppidock.evaluation import EXECUTORS

    p.add_argument("--executor", choices=EXECUTORS, default="local",
                   help="where episodes run: local (this process or --workers local worker "
                        "processes; default) or ray (each episode a Ray task; the 'ray' "
                        "extra; docs/scaling.md)")
    p.add_argument("--address", type=nonempty, default=None, metavar="ADDR",
                   help="with --executor ray: the Ray cluster to use (ray.init(address=ADDR):"
                        " auto, HOST:PORT, ray://HOST:10001); default: start a local Ray "
                        "with --workers CPUs")


# CampaignParams field / run_campaign parameter -> flag (mppidock.cli words the library's
# ParameterErrors with it).
FLAG_NAMES = {
    "scenarios": "--scenarios", "episodes": "--episodes", "seed": "--seed", "dock": "--dock",
    "random_dock": "--random-dock", "duration": "--duration", "oracle_dock": "--oracle-dock",
    "backend": "--backend", "current": "--current", "current_dir": "--current DIR",
    "wind": "--wind", "wind_dir": "--wind DIR", "hold_after": "--hold-after",
    "workers": "--workers", "configs": "--config", "out_dir": "--out", "resume": "--resume",
    "obstacles": "--obstacle", "executor": "--executor", "address": "--address",
}

# Flags whose value is the CampaignParams field of the same name.
_SAME_NAME = ("scenarios", "episodes", "seed", "dock", "random_dock", "duration",
              "oracle_dock", "backend", "hold_after")


def main(args: argparse.Namespace) -> int:
    from mppidock.errors import worded
    from mppidock.evaluation.campaign import run_campaign
    from mppidock.evaluation.params import CampaignParams, ConfigEntry
    from mppidock.evaluation.pool import WorkerStartupError, check_workers
    from mppidock.evaluation.report import failure_line, summary_table
    from mppidock.evaluation.store import read_campaign

    if args.resume:
        if args.out is None:
            raise ValueError("--resume needs --out DIR, the campaign to continue")
        stored = read_campaign(args.out)
        base = CampaignParams.from_dict(stored["params"])
        specs = args.config or [c["source"] for c in stored.get("configs", [])]
    else:
        base = CampaignParams()
        specs = args.config or ["default"]
    given = {name: getattr(args, name) for name in _SAME_NAME
             if getattr(args, name) is not None}
    for name in ("current", "wind"):
        if getattr(args, name) is not None:
            given[name], given[f"{name}_dir"] = getattr(args, name)
    if args.obstacle is not None:
        from mppidock.world.obstacles import obstacle_to_table

        given["obstacles"] = tuple(obstacle_to_table(ob)
                                   for ob in parse_obstacle_flags(args.obstacle))
    if "scenarios" in given:
        given["scenarios"] = tuple(s.strip() for s in given["scenarios"].split(","))
    if "dock" in given:
        given["dock"] = tuple(given["dock"])
        given.setdefault("random_dock", False)
    if given.get("random_dock"):
        given.setdefault("dock", None)
    params = replace(base, **given)
    workers = args.workers if args.workers is not None else (os.cpu_count() or 1)
    check_workers(workers)
    entries = [ConfigEntry.load(s) for s in specs]
    if args.faults:
        from mppidock.faults.config import fault_entries

        entries = fault_entries(entries, args.faults)
    out = args.out or os.path.join("runs", time.strftime("eval-%Y%m%d-%H%M%S"))

    from mppidock.bounds import check_out_dir

    check_out_dir("out_dir", out)
    episode_fn = EPISODE_FN
    if args.record and "mission" in params.scenarios:
        from mppidock.errors import ParameterError

        raise ParameterError("scenarios", "--record is not available with the mission "
                             "scenario of {scenarios}")
    if args.record:
        from mppidock.logs.mcap_log import RecordedEpisode

        episode_fn = RecordedEpisode(os.path.join(out, "episodes"))
    executor = None
    if args.executor != "local" or args.address is not None:
        from mppidock.evaluation.executors import build_executor

        # on an existing cluster, no --workers means as many episodes at once as it has CPUs
        executor = build_executor(args.executor, args.workers if args.address else workers,
                                  args.address)
    start_work(args)  # run_campaign checks the rest before it writes (ParameterError)
    try:
        outcome = run_campaign(params, entries, out, workers=workers, episode_fn=episode_fn,
                               resume=args.resume, quiet=args.quiet,
                               argv=getattr(args, "argv", None), executor=executor)
    except WorkerStartupError as exc:
        print(f"mppidock: error: {worded(exc, FLAG_NAMES)} (finished episodes kept; "
              f"continue with: mppidock eval --resume --out {out})", file=sys.stderr)
        return 1
    finally:
        if executor is not None:
            from mppidock.evaluation.executors import close_executor

            close_executor(executor)
    camp = outcome.summary["campaign"]
    print(summary_table(outcome.summary), end="")
    from mppidock.evaluation.missions import mission_table

    missions = mission_table(outcome.summary)
    if missions:
        print("\nmissions (per phase: succeeded/attempted, median duration):")
        print(missions, end="")
    if outcome.failures:
        print(f"\n{len(outcome.failures)} failed episode(s); replay one alone with:")
        for rec, cmd in outcome.failures:
            print(f"  # {failure_line(rec)}\n  {cmd}")
    print(f"\nwrote {out}/: episodes.csv, summary.json, summary.md, summary.png, failures.txt "
          f"({camp['episodes_done']} of {camp['episodes_planned']} episodes, "
          f"{outcome.ran} run now)")
    if outcome.interrupted:
        print(f"mppidock: interrupted after {camp['episodes_done']} of "
              f"{camp['episodes_planned']} episodes; continue with: mppidock eval --resume "
              f"--out {out}", file=sys.stderr)
        return 130
    return 0
