"""``mppidock replay``: redraw a saved run's figures without simulating, or summarise an MCAP."""

from __future__ import annotations

import argparse
from pathlib import Path

from mppidock.cli import finite_float, nonempty, start_work

# Parameter -> flag (mppidock.cli words ParameterErrors with it).
FLAG_NAMES = {"out": "--out", "path": "DIR|FILE.mcap"}

DESCRIPTION = """\
Redraw trajectory.png (and run.gif with --animate) of a saved run without simulating it: from
a run directory written by `mppidock run` (trajectory.csv, metrics.json and, when present,
scene.npz) or from an MCAP file written by `mppidock run --record` (the same files are
attached to it). The figures are those the run drew: the same data through the same code.
With --info, print an `mcap info`-style summary of an MCAP file instead (topics, types,
message counts, rates, duration) and write nothing."""

EPILOG = """\
examples:
  mppidock replay runs/front0                    # rewrites runs/front0/trajectory.png
  mppidock replay runs/front0/run.mcap --animate --gif-speed 10 --out runs/front0-replay
  mppidock replay --info runs/front0/run.mcap"""


def register(sub) -> None:
    p = sub.add_parser("replay", help="redraw a saved run's figures; summarise an MCAP file",
                       description=DESCRIPTION, epilog=EPILOG,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("path", metavar="DIR|FILE.mcap",
                   help="a run directory or an MCAP recording")
    p.add_argument("--out", type=nonempty, default=None, metavar="DIR",
                   help="where to write the figures (default: the run directory, or the "
                        "MCAP file's folder)")
    p.add_argument("--animate", action="store_true", help="also write run.gif")
    p.add_argument("--gif-speed", type=finite_float, default=5.0, metavar="X",
                   help="run.gif plays X times faster than real time (default 5)")
    p.add_argument("--info", action="store_true",
                   help="print a summary of the MCAP file (topics, types, counts, duration) "
                        "and write nothing")
    p.set_defaults(func=main, flag_names=FLAG_NAMES)


def main(args: argparse.Namespace) -> int:
    from mppidock.commands.run import render_run
    from mppidock.plots import gif_timing

    path = Path(args.path)
    is_mcap = path.suffix.lower() == ".mcap"
    if args.info:
        if not is_mcap:
            raise ValueError(f"--info needs an .mcap file, got {args.path!r}")
        from mppidock.logs.mcap_read import mcap_info

        print(mcap_info(path), end="")
        return 0
    if not (path.is_dir() or (is_mcap and path.is_file())):
        raise ValueError(f"{args.path!r} is neither a run directory nor an .mcap file")
    gif_timing(1.0, args.gif_speed)  # raises on a bad speed
    from mppidock.logs.rundir import read_run

    read_run(path)  # raises ValueError on files that do not parse, before writing anything
    out = Path(args.out) if args.out else (path if path.is_dir() else path.parent)
    from mppidock.bounds import check_out_dir

    check_out_dir("out", out)
    start_work(args)  # from here on a ValueError is a failure, not bad input
    written = render_run(path, out, args.animate, args.gif_speed)
    print(f"wrote {out}/: {', '.join(written)}")
    return 0
