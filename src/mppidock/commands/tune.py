"""``mppidock tune``: search configuration fields with Optuna, each trial a small campaign."""

from __future__ import annotations

import argparse
import os
import sys
import time

from mppidock.cli import nonempty, start_work

# The episode function of every trial's campaign; None means run_episode. Tests set a fake.
EPISODE_FN = None

DESCRIPTION = """\
Tune CostConfig / MPPIConfig fields named in a search-space TOML (--space FILE: ranges, log
scale, choices; docs/scaling.md) with Optuna. Each trial is a small seeded campaign (the
space's [campaign] table: families, episodes, seed, conditions) of the base configuration
with the trial's values, scored by the Wilson lower bound of its success rate, ties broken
by the median docking time and the smoothness of the thrust. A trial that can no longer beat
the best finished one is pruned after its first episodes (--pruner bound). The study lives in
an Optuna journal file in DIR (or --storage URL, shared by several machines), so an
interrupted study continues with --resume, with no lost and no repeated trial.

Writes DIR/study.json, journal.log, trials/NNNN/ (each trial's campaign), trials.csv,
report.md, report.png and best.toml (the best configuration, for --config)."""

EPILOG = """\
examples:
  mppidock tune --space examples/tune_paper.toml --trials 20 --out runs/tune
  mppidock tune --resume --out runs/tune                    # continue an interrupted study
  mppidock eval --config runs/tune/best.toml --episodes 30  # check the best on new starts
  mppidock tune --space s.toml --storage postgresql://host/optuna --study-name dock \\
      --executor ray --address auto --out runs/tune-a     # one of several machines
see docs/scaling.md."""

FLAG_NAMES = {"space": "--space", "trials": "--trials", "seed": "--seed",
              "storage": "--storage", "study_name": "--study-name", "pruner": "--pruner",
              "prune_after": "--prune-after", "startup_trials": "--startup-trials",
              "workers": "--workers", "out_dir": "--out", "resume": "--resume",
              "executor": "--executor", "address": "--address", "tune": "mppidock tune"}


def register(sub) -> None:
    from mppidock.commands.eval import add_executor_flags

    p = sub.add_parser("tune", help="tune cost / MPPI fields with Optuna over campaigns",
                       description=DESCRIPTION, epilog=EPILOG,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--space", type=nonempty, default=None, metavar="FILE",
                   help="search-space TOML (required for a new study; docs/scaling.md)")
    p.add_argument("--out", type=nonempty, default=None, metavar="DIR",
                   help="study folder (default runs/tune-<timestamp>)")
    p.add_argument("--resume", action="store_true",
                   help="continue the study in --out DIR (its space, storage and seed)")
    p.add_argument("--trials", type=int, default=20, metavar="N",
                   help="trials the study holds when done, all sessions and machines "
                        "together (default 20)")
    p.add_argument("--seed", type=int, default=0, metavar="S",
                   help="sampler seed (default 0); the campaign seed is the space's")
    p.add_argument("--startup-trials", type=int, default=5, metavar="K",
                   help="random trials before the TPE sampler models the results "
                        "(default 5; the base configuration, trial 0, counts)")
    p.add_argument("--pruner", choices=("bound", "none"), default="bound",
                   help="bound (default): stop a trial once it cannot beat the best "
                        "finished one; none: run every trial to the end")
    p.add_argument("--prune-after", type=int, default=None, metavar="K",
                   help="episodes a trial runs before it may be pruned (default: one per "
                        "family)")
    p.add_argument("--storage", type=nonempty, default=None, metavar="URL",
                   help="Optuna storage: an RDB URL (sqlite:///study.db, postgresql://...) "
                        "or journal:PATH (default: DIR/journal.log)")
    p.add_argument("--study-name", type=nonempty, default=None, metavar="NAME",
                   help="study name in the storage (default mppidock)")
    p.add_argument("--workers", type=int, default=1, metavar="W",
                   help="episodes of a trial at once (default 1: in this process)")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    add_executor_flags(p)
    p.set_defaults(func=main, flag_names=FLAG_NAMES)


def main(args: argparse.Namespace) -> int:
    from mppidock.errors import worded
    from mppidock.evaluation.pool import WorkerStartupError, check_workers
    from mppidock.tune.space import load_space
    from mppidock.tune.study import require_optuna, run_study

    require_optuna()
    if args.resume and args.out is None:
        raise ValueError("--resume needs --out DIR, the study to continue")
    if not args.resume and args.space is None:
        raise ValueError("a new study needs --space FILE (the search-space TOML)")
    space = load_space(args.space) if args.space is not None else None
    check_workers(args.workers)
    out = args.out or os.path.join("runs", time.strftime("tune-%Y%m%d-%H%M%S"))
    from mppidock.evaluation.executors import build_executor, close_executor

    executor = build_executor(args.executor, args.workers, args.address)
    start_work(args)
    try:
        outcome = run_study(space, out, trials=args.trials, seed=args.seed,
                            storage=args.storage, study_name=args.study_name,
                            pruner=args.pruner, prune_after=args.prune_after,
                            startup_trials=args.startup_trials, executor=executor,
                            episode_fn=EPISODE_FN, resume=args.resume, quiet=args.quiet,
                            argv=getattr(args, "argv", None))
    except WorkerStartupError as exc:
        print(f"mppidock: error: {worded(exc, FLAG_NAMES)} (finished trials kept; continue "
              f"with: mppidock tune --resume --out {out})", file=sys.stderr)
        return 1
    finally:
        close_executor(executor)
    print((outcome.study_dir / "report.md").read_text(), end="")
    names = ", ".join(os.path.basename(str(p)) for p in outcome.files.values())
    print(f"\nwrote {out}/: study.json, {names} ({outcome.ran} trial(s) run now)")
    if outcome.interrupted:
        print(f"mppidock: interrupted; continue with: mppidock tune --resume --out {out}",
              file=sys.stderr)
        return 130
    return 0
