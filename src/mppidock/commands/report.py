"""``mppidock report``: compare finished campaigns side by side (a table and a figure)."""

from __future__ import annotations

import argparse
from pathlib import Path

from mppidock.cli import nonempty, start_work

# Parameter -> flag (mppidock.cli words ParameterErrors with it).
FLAG_NAMES = {"dirs": "DIR", "out": "--out"}

DESCRIPTION = """\
Compare campaigns written by `mppidock eval`: every configuration of every DIR becomes one
label (its configuration name, or FOLDER/CONFIG where names repeat), and each family is shown
with the labels side by side. Prints the comparison table (Markdown). With --out, also writes
OUT/report.md (the table and where each label comes from) and OUT/report.png: success rate
per family with Wilson 95 % intervals and the strict rate, docking-time box plots, and the
final position- and heading-error distributions on axes scaled to the data. The campaign
directories are only read (docs/evaluation.md, "Comparing campaigns")."""

EPILOG = """\
examples:
  mppidock eval --config default --out runs/a && mppidock eval --config paper --out runs/b
  mppidock report runs/a runs/b --out runs/a-vs-b
  mppidock report runs/cmp                     # one campaign's configurations, table only"""


def register(sub) -> None:
    p = sub.add_parser("report", help="compare finished campaigns (table and figure)",
                       description=DESCRIPTION, epilog=EPILOG,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("dirs", nargs="+", metavar="DIR",
                   help="campaign directories (mppidock eval --out)")
    p.add_argument("--out", type=nonempty, default=None, metavar="DIR",
                   help="write report.md and report.png there (default: print the table only)")
    p.set_defaults(func=main, flag_names=FLAG_NAMES)


def main(args: argparse.Namespace) -> int:
    from mppidock.bounds import check_out_dir
    from mppidock.evaluation.compare import compare, comparison_markdown

    cmp = compare(args.dirs)  # ParameterError naming the directory: exit 2, nothing written
    out = check_out_dir("out", args.out)
    start_work(args)
    table = comparison_markdown(cmp)
    print(table, end="")
    if out is None:
        return 0
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from mppidock.evaluation.figures import comparison_figure
    from mppidock.io import save_figure, write_text

    out.mkdir(parents=True, exist_ok=True)
    write_text(out / "report.md", "# Campaign comparison\n\n" + table)
    fig = comparison_figure(cmp.groups, cmp.records, cmp.families)
    try:
        save_figure(fig, Path(out) / "report.png", dpi=100)
    finally:
        plt.close(fig)
    print(f"wrote {out}/: report.md, report.png")
    return 0
