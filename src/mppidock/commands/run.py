"""``mppidock run``: one docking episode, its metrics and figures."""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

from mppidock.cli import finite_float, nonempty, start_work
from mppidock.sim.backends import BACKENDS

RANDOM = "random"  # the DIR of --current / --wind that draws it from the episode seed

# Library parameter (EpisodeSpec and Disturbance fields, run_episode's gui / video) -> this
# command's flag; mppidock.cli words ParameterErrors with it.
FLAG_NAMES = {
    "config": "--config", "start": "--start", "dock": "--dock", "seed": "--seed",
    "scenario": "--scenario", "duration": "--duration", "oracle_dock": "--oracle-dock",
    "backend": "--backend", "hold_after": "--hold-after", "disturbance": "--current/--wind",
    "current_speed": "--current SPEED", "current_dir": "--current DIR",
    "wind_force": "--wind FORCE", "wind_dir": "--wind DIR", "gui": "--gui",
    "video": "--video FILE", "obstacles": "--obstacle",
    # the command's own (not EpisodeSpec fields)
    "out": "--out", "record": "--record",
}


class DisturbanceAction(argparse.Action):
    """``--current SPEED [DIR]`` / ``--wind FORCE [DIR]``: stores ``(magnitude, dir)``, the
    magnitude a finite number >= 0, DIR a finite number [rad] or ``None`` (``random`` or
    left out: drawn from the episode seed)."""

    def __call__(self, parser, namespace, values, option_string=None):
        what = self.metavar[0]
        if len(values) > 2:
            parser.error(f"argument {option_string}: expected {what} [DIR], got "
                         f"{len(values)} values")
        try:
            magnitude = finite_float(values[0])
        except argparse.ArgumentTypeError as exc:
            parser.error(f"argument {option_string}: {what}: {exc}")
        if magnitude < 0:
            parser.error(f"argument {option_string}: {what} must be a number >= 0, got "
                         f"{values[0]!r}")
        direction = None
        if len(values) == 2 and values[1] != RANDOM:
            try:
                direction = finite_float(values[1])
            except argparse.ArgumentTypeError as exc:
                parser.error(f"argument {option_string}: DIR: {exc} or {RANDOM!r}")
        setattr(namespace, self.dest, (magnitude, direction))


class DisturbanceHelp(argparse.HelpFormatter):
    """Writes ``--current SPEED [DIR]`` (argparse alone would write ``SPEED [DIR ...]``)."""

    def _format_args(self, action, default_metavar):
        if isinstance(action, DisturbanceAction):
            return "{} [{}]".format(*action.metavar)
        return super()._format_args(action, default_metavar)


class RawDisturbanceHelp(DisturbanceHelp, argparse.RawDescriptionHelpFormatter):
    """:class:`DisturbanceHelp` keeping the description's own line breaks."""


def add_disturbance_flags(p: argparse.ArgumentParser, per: str) -> None:
    """``--current SPEED [DIR]`` and ``--wind FORCE [DIR]``, the same for ``run`` and
    ``eval``; ``per`` says where a random direction is drawn (help text). The parser's
    ``formatter_class`` should be :class:`DisturbanceHelp` (or :class:`RawDisturbanceHelp`)."""
    p.add_argument("--current", nargs="+", action=DisturbanceAction, default=None,
                   metavar=("SPEED", "DIR"),
                   help="constant current [m/s], >= 0, flowing toward DIR [rad, world frame]; "
                        f"DIR '{RANDOM}' or left out: drawn {per} (default: no current)")
    p.add_argument("--wind", nargs="+", action=DisturbanceAction, default=None,
                   metavar=("FORCE", "DIR"),
                   help="steady wind force [N], >= 0, pushing toward DIR [rad, world frame]; "
                        f"DIR '{RANDOM}' or left out: drawn {per} (default: no wind)")


def add_common_episode_flags(p: argparse.ArgumentParser) -> None:
    """Flags of ``run``'s episode besides the start and the disturbance."""
    p.add_argument("--dock", nargs=3, type=finite_float, default=None, metavar=("X", "Y", "YAW"),
                   help="dock center world pose [m, m, rad] (default: the configuration's, "
                        "10 -5 0)")
    p.add_argument("--config", type=nonempty, default=None,
                   help="built-in configuration (default, paper, realistic: navigation "
                        "from sensors) or a TOML file overriding any field; see `mppidock "
                        "config`")
    p.add_argument("--duration", type=finite_float, default=None,
                   help="time limit [s], at most 86400 (default 150)")
    p.add_argument("--oracle-dock", action="store_true",
                   help="ablation: give the controller the true dock pose instead of the "
                        "LiDAR estimate")
    p.add_argument("--backend", choices=BACKENDS, default="embedded",
                   help="who casts LiDAR rays and checks collisions (default embedded)")
    p.add_argument("--hold-after", type=finite_float, default=0.0, metavar="S",
                   help="keep simulating S seconds after a successful hold and report "
                        "left_berth (default 0)")


OBSTACLE_HELP = ("an obstacle in the world frame [m, rad], repeatable: box:X,Y,YAW,L,W "
                 "(center, yaw, length, width), circle:X,Y,R or polygon:X1,Y1,X2,Y2,X3,Y3,... "
                 "(convex); added to the configuration's [[world.obstacles]]")


def add_obstacle_flag(p: argparse.ArgumentParser) -> None:
    """Repeatable ``--obstacle SHAPE:NUMBERS`` (run, eval, scan); parsed later with
    :func:`mppidock.world.obstacles.parse_obstacle`, so a bad one names the flag."""
    p.add_argument("--obstacle", action="append", default=None, metavar="SHAPE:NUMBERS",
                   help=OBSTACLE_HELP)


def parse_obstacle_flags(values) -> tuple:
    """The ``--obstacle`` values as shapes (``ParameterError`` on ``obstacles``)."""
    from mppidock.world.obstacles import parse_obstacle

    return tuple(parse_obstacle(v, "obstacles") for v in (values or ()))


def register(sub) -> None:
    p = sub.add_parser(
        "run", help="run one docking episode", formatter_class=DisturbanceHelp,
        description="Run one docking episode (LiDAR -> perception -> MPPI -> plant) and write "
                    "metrics.json, trajectory.csv, scene.npz and trajectory.png into --out. "
                    "Exits 0 "
                    "whether or not the vessel docked (see outcome in metrics.json); 2 on bad "
                    "input (checked before the episode starts), with nothing written; 130 "
                    "when interrupted (Ctrl-C or SIGTERM: the partial episode is written, "
                    "outcome interrupted).")
    p.add_argument("--scenario", type=nonempty, default=None,
                   help="start preset in the dock frame: front (-10, 0, 0), side (0, -8, 0), "
                        "behind (10, 0, pi), or harbour (a random harbour and start drawn "
                        "from --seed, as eval's harbour family draws them) (default front "
                        "unless --start is given)")
    p.add_argument("--start", nargs=3, type=finite_float, default=None,
                   metavar=("X", "Y", "YAW"), help="world start pose [m, m, rad]")
    p.add_argument("--seed", type=int, default=0,
                   help="episode seed: LiDAR noise and MPPI sampling streams (default 0)")
    add_common_episode_flags(p)
    add_obstacle_flag(p)
    p.add_argument("--obstacles-random", type=int, default=None, metavar="N",
                   help="also place N random obstacles (a harbour: moored boats along a quay "
                        "behind the berth, pilings in the approach), drawn from the episode "
                        "seed as the harbour scenario draws them (docs/evaluation.md)")
    add_disturbance_flags(p, "from the episode seed, as eval draws it for that seed")
    out = p.add_argument_group("outputs (docs/outputs.md)")
    out.add_argument("--out", type=nonempty, default=None, metavar="DIR",
                     help="output folder (default runs/<timestamp>)")
    out.add_argument("--quiet", action="store_true",
                     help="print only the metrics table (no progress, no compile notice)")
    out.add_argument("--animate", action="store_true",
                     help="also write run.gif (2D top view with the scan, the dock estimate "
                          "and the best rollouts)")
    out.add_argument("--gif-speed", type=finite_float, default=5.0, metavar="X",
                     help="run.gif plays X times faster than real time (default 5)")
    out.add_argument("--record", type=nonempty, default=None, metavar="FILE",
                     help="also record the episode as a ROS 2-typed MCAP file (.mcap; a "
                          "relative name is resolved in --out)")
    out.add_argument("--gui", action="store_true",
                     help="open the PyBullet GUI (needs --backend pybullet and a display)")
    out.add_argument("--video", type=nonempty, default=None, metavar="FILE",
                     help="record the PyBullet scene (needs --backend pybullet): .gif via "
                          "Pillow, .mp4 with the video extra; a relative name is in --out")
    request = p.add_argument_group("a docking request (docs/procedure.md)")
    request.add_argument("--docks", type=nonempty, default=None, metavar="FILE",
                         help="dock database TOML ([[docks]] id, pose, width, depth): run a "
                              "docking request (stage, detect, approach, retry) to --dock-id; "
                              "--dock is then where that berth really is; also writes "
                              "events.jsonl")
    request.add_argument("--dock-id", type=nonempty, default=None, metavar="ID",
                         help="the berth of --docks to dock in (an id not in it: error_code "
                              "901)")
    p.add_argument("--fault", action="append", default=None, metavar="NAME[@T]",
                   help="inject a named fault (repeatable), at T seconds or at a time drawn "
                        "from the episode seed: thruster-loss, thruster-stuck, "
                        "two-thruster-loss, lidar-blackout, gnss-outage, gnss-jump, ... "
                        "(docs/faults.md); added to the configuration's [faults] names")
    p.set_defaults(func=main, flag_names=FLAG_NAMES)


def build_spec(args: argparse.Namespace):
    """Validate the flags into an EpisodeSpec (raises ValueError on bad input); sets
    ``args.config_preset``, the preset the configuration started from (provenance)."""
    import dataclasses

    from mppidock import bounds
    from mppidock.config import load_config_and_preset
    from mppidock.evaluation.params import draw_disturbance
    from mppidock.sim.episode import EpisodeSpec, validate_spec
    from mppidock.sim.scenarios import SCENARIOS, scenario_start
    from mppidock.sim.seeding import check_seed, episode_streams

    check_seed(args.seed)
    cfg, args.config_preset = load_config_and_preset(args.config)
    if getattr(args, "fault", None):
        from mppidock.faults.config import with_faults

        cfg = with_faults(cfg, args.fault, "--fault")
    if args.dock is not None:
        bounds.check_pose("dock", args.dock, "dock")
        cfg = dataclasses.replace(cfg, dock=dataclasses.replace(
            cfg.dock, x=args.dock[0], y=args.dock[1], yaw=args.dock[2]))
    dock = tuple(float(v) for v in cfg.dock.pose)
    if args.start is not None and args.scenario is not None:
        raise ValueError("give either --scenario or --start, not both")
    harbour_obstacles: tuple = ()
    n_random = getattr(args, "obstacles_random", None)
    if n_random is not None and n_random < 0:
        raise ValueError(f"--obstacles-random must be an integer >= 0, got {n_random}")
    if args.start is not None:
        start, scenario = tuple(args.start), "custom"
    elif args.scenario == "harbour":
        from mppidock.evaluation.harbour import draw_harbour

        scenario = "harbour"
        h = draw_harbour(episode_streams(args.seed).start, cfg.dock, cfg.vessel,
                         n_obstacles=n_random)
        start, harbour_obstacles = h.start, h.obstacles
    else:
        scenario = args.scenario or "front"
        if scenario not in SCENARIOS:
            raise ValueError(f"unknown scenario {scenario!r}; expected one of "
                             f"{', '.join((*SCENARIOS, 'harbour'))}")
        start = tuple(float(v) for v in scenario_start(scenario, dock))
    if args.start is not None:
        bounds.check_pose("start", args.start, "start")
    if n_random is not None and scenario != "harbour":
        from mppidock.evaluation.harbour import draw_harbour_obstacles

        harbour_obstacles = draw_harbour_obstacles(episode_streams(args.seed).start, cfg.dock,
                                                   cfg.vessel, n_random, start=start)
    cur = getattr(args, "current", None) or (0.0, 0.0)
    wind = getattr(args, "wind", None) or (0.0, 0.0)
    disturbance = draw_disturbance(episode_streams(args.seed).disturbance, cur[0], wind[0],
                                   cur[1], wind[1])
    obstacles = parse_obstacle_flags(getattr(args, "obstacle", None)) + harbour_obstacles
    spec = EpisodeSpec(config=cfg, start=start, dock=dock, seed=args.seed, scenario=scenario,
                       duration=args.duration, oracle_dock=args.oracle_dock,
                       backend=args.backend, hold_after=args.hold_after,
                       disturbance=disturbance, obstacles=obstacles)
    validate_spec(spec)
    return spec


def _check_outputs(args, spec) -> Path:
    """The output folder, every output file and the video's writer checked before any work
    (``ParameterError`` naming the flag; ``ParameterUnavailable`` for a missing extra)."""
    from mppidock.bounds import check_out_dir, check_out_file
    from mppidock.errors import ParameterError, ParameterUnavailable
    from mppidock.plots import gif_timing

    if (args.gui or args.video) and spec.backend != "pybullet":
        raise ParameterError("backend", "{gui} and {video} need {backend} pybullet")
    if args.video is not None and Path(args.video).suffix.lower() not in (".gif", ".mp4"):
        raise ParameterError("video", "{video} must end in .gif or .mp4, got {got!r}",
                             got=args.video)
    if args.record is not None and Path(args.record).suffix.lower() != ".mcap":
        raise ParameterError("record", "{record} must end in .mcap, got {got!r}",
                             got=args.record)
    gif_timing(1.0, args.gif_speed)  # raises on a bad speed
    out = Path(args.out) if args.out else Path("runs") / time.strftime("%Y%m%d-%H%M%S")
    check_out_dir("out", out)
    own = {(out / name).resolve() for name in RUN_OUTPUTS}
    for field, name in (("video", args.video), ("record", args.record)):
        if name is None:
            continue
        if (out / name).resolve() in own:
            raise ParameterError(field, f"{{{field}}} {{got!r}} is one of the files the run "
                                 "writes into {out} ({names}); choose another name", got=name,
                                 names=", ".join(RUN_OUTPUTS))
        check_out_file(field, out / name)
    if args.video is not None and Path(args.video).suffix.lower() == ".mp4":
        from mppidock.sim.video import _mp4_writer_module

        if _mp4_writer_module() is None:
            raise ParameterUnavailable(
                "video", "writing an .mp4 ({video}) needs imageio-ffmpeg; install the video "
                "extra: pip install mppidock[video] (or write a .gif instead)")
    if args.record is not None:
        import importlib.util

        missing = [m for m in ("mcap", "mcap_ros2") if importlib.util.find_spec(m) is None]
        if missing:
            raise ParameterUnavailable(
                "record", "recording ({record}) needs the {what} package(s): pip install mcap "
                "mcap-ros2-support", what=", ".join(missing))
    return out


# What a run (and a replay) writes into --out besides the optional recordings.
RUN_OUTPUTS = ("trajectory.csv", "scene.npz", "metrics.json", "trajectory.png", "run.gif")


# trajectory.png plots at most this many rows of the log (every k-th, and the last): 4000
# rows are 400 s at 10 Hz, more points per line than the figure has pixels across. A longer
# log drawn whole costs matplotlib ~4 kB a row (an hour: ~150 MB) for no visible difference.
PLOT_MAX_ROWS = 4000


def thinned(run, max_rows: int = PLOT_MAX_ROWS):
    """``run`` (a RunData) with its log thinned to at most ``max_rows + 1`` rows for the
    figure: every ``k``-th row and always the last (``run`` itself when it is short)."""
    import dataclasses

    import numpy as np

    n = len(run.log["t"])
    if n <= max_rows:
        return run
    k = -(-n // max_rows)
    rows = np.unique(np.append(np.arange(0, n, k), n - 1))
    return dataclasses.replace(run, log={c: v[rows] for c, v in run.log.items()})


def render_run(source, out: Path, animate: bool, gif_speed: float = 5.0) -> list[str]:
    """Draw ``trajectory.png`` (and with ``animate`` ``run.gif``) of the saved run at
    ``source`` (a run directory or an MCAP recording) into ``out``; the file names written.

    ``mppidock run`` draws its figures this way, from the files it has just written, and
    ``mppidock replay`` the same way: the figures depend only on the saved run.
    """
    from mppidock.io import save_figure
    from mppidock.logs.rundir import read_run
    from mppidock.plots import animate_run, plot_trajectory, plt

    run = read_run(source)
    out.mkdir(parents=True, exist_ok=True)
    fig = plot_trajectory(thinned(run))
    try:
        save_figure(fig, out / "trajectory.png", dpi=100)
    finally:
        plt.close(fig)
    written = ["trajectory.png"]
    if animate:
        animate_run(run, out / "run.gif", speed=gif_speed)
        written.append("run.gif")
    return written


def write_outputs(result, spec, out: Path, argv, animate: bool, gif_speed: float = 5.0,
                  record=None, preset: str | None = None, release: bool = False) -> list[str]:
    """metrics.json (with provenance; ``preset``: the one the configuration started from),
    trajectory.csv, scene.npz, trajectory.png[, run.gif] into ``out``, and with ``record``
    (a begun McapRecorder) the MCAP file, the run's files attached. Returns the names
    written. ``release``: drop ``result.log`` and ``result.scene`` once written (a long
    run's peak memory)."""
    from mppidock.logs.rundir import write_run
    from mppidock.provenance import provenance

    metrics = dict(result.metrics)
    metrics["provenance"] = provenance(argv, spec.backend, spec.config, preset)
    files = write_run(out, result.log, metrics, result.scene)
    if release:  # the figures are drawn from the files: let the in-memory copies go first
        result.log, result.scene = {}, None
    written = list(files) + render_run(out, out, animate, gif_speed)
    if record is not None:
        record.finish(files)
        written.append(_shown(record.path, out))
    return written


def _shown(path: Path, out: Path) -> str:
    """``path`` relative to ``out`` when inside it, else as given."""
    try:
        return str(Path(path).relative_to(out))
    except ValueError:
        return str(path)


def _fmt(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return f"{v:.4g}" if math.isfinite(v) else str(v)
    return str(v)


TABLE_KEYS = ("outcome", "success", "strict_success", "docked_at_s", "time_ratio",
              "position_error_m", "heading_error_deg", "final_speed_mps", "max_speed_mps",
              "max_speed_in_zone_mps",
              "min_clearance_m", "path_efficiency", "thrust_rate_mean_n", "sim_time_s",
              "wall_time_s", "real_time_factor")


def main(args: argparse.Namespace) -> int:
    from mppidock.sim.episode import run_episode

    if args.docks is not None or args.dock_id is not None:
        from mppidock.procedure import cli as procedure_cli

        return procedure_cli.main(args)
    spec = build_spec(args)
    out = _check_outputs(args, spec)
    start_work(args)  # everything is checked: from here on a ValueError is a failure
    quiet = args.quiet

    def progress(t, state):
        if not quiet and int(round(t)) % 10 == 0:
            print(f"  t = {t:6.1f} s  pos ({state[0]:7.2f}, {state[1]:7.2f})", file=sys.stderr)

    if not quiet:
        print(f"mppidock run: {spec.scenario} from ({spec.start[0]:.2f}, {spec.start[1]:.2f}, "
              f"{spec.start[2]:.2f}), dock ({spec.dock[0]:.2f}, {spec.dock[1]:.2f}, "
              f"{spec.dock[2]:.2f}), seed {spec.seed}, config {spec.config.name}",
              file=sys.stderr)
    video = out / args.video if args.video is not None else None  # absolute stays absolute
    if video is not None:
        video.parent.mkdir(parents=True, exist_ok=True)

    def notice(message):
        if not quiet:
            print(f"  {message}", file=sys.stderr)

    record = None
    if args.record is not None:
        from mppidock.logs.mcap_log import McapRecorder

        record = McapRecorder(out / args.record)
    try:
        result = run_episode(spec, keep_rollouts=True, progress=progress, video=video,
                             gui=args.gui, notice=notice, record=record,
                             keep_interrupted=True)
        written = write_outputs(result, spec, out, args.argv, args.animate, args.gif_speed,
                                record, getattr(args, "config_preset", None),
                                release=True)
    finally:
        if record is not None:
            record.abort()  # nothing left behind unless finish() renamed it into place
    if video is not None and video.exists():
        written.append(_shown(video, out))
    width = max(len(k) for k in TABLE_KEYS)
    for k in TABLE_KEYS:
        print(f"{k:<{width}}  {_fmt(result.metrics.get(k))}")
    if result.metrics.get("error"):
        print(f"{'error':<{width}}  {result.metrics['error']}")
    print(f"wrote {out}/: {', '.join(written)}")
    if result.metrics.get("outcome") == "interrupted":
        print(f"mppidock: interrupted at t = {_fmt(result.metrics.get('sim_time_s'))} s; the "
              f"partial episode is in {out}/ (outcome interrupted)", file=sys.stderr)
        return 130
    return 0
