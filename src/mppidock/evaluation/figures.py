"""Campaign figures: ``summary.png`` of one campaign and the comparison figure of
``mppidock report`` (several campaigns or configurations side by side).

Every panel is drawn by one function here from *groups* (``summary.json``'s
``results[config][family]`` dicts) and *records* (``episodes.jsonl`` lines), so the two
figures show the same quantities the same way:

- :func:`success_bars`: success rate per family, one bar per configuration side by side, the
  Wilson 95 % interval as the error bar, the strict-success rate as a black tick;
- :func:`time_boxes`: docking time (``docked_at_s`` of the successes) as box plots, one box per
  (family, configuration) on one axis;
- :func:`error_boxes`: a final-error distribution per (family, configuration), the axis
  scaled to the data (log for the position error), the success limit dashed when the axis
  reaches it and named in the axis label when it lies off scale;
- :func:`starts_map`: the starts on the dock map (dock frame), coloured by family, the outcome
  as the marker;
- :func:`error_hist`: histogram of a final error per family, bins spanning the data.

Colours are the Okabe-Ito palette (distinguishable with the common colour-vision
deficiencies; Okabe & Ito, "Color Universal Design", 2008). The figure functions return the
``matplotlib`` figure; the tests inspect its axes and plotted data.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence

import numpy as np

from mppidock.sim.metrics import DOCK_HEADING_DEG, DOCK_POS_M

# Okabe-Ito: orange, sky blue, bluish green, yellow, blue, vermillion, reddish purple, grey.
PALETTE = ("#E69F00", "#56B4E9", "#009E73", "#F0E442", "#0072B2", "#D55E00", "#CC79A7",
           "#999999")
# Outcome -> scatter marker on the starts map (unknown outcomes get "x").
OUTCOME_MARKERS = {"docked": "o", "collided": "X", "timeout": "s", "error": "D",
                   "interrupted": "v", "aborted": "P"}
ERROR_LIMITS = {"position_error_m": DOCK_POS_M, "heading_error_deg": DOCK_HEADING_DEG}
ERROR_LABELS = {"position_error_m": "final position error [m]",
                "heading_error_deg": "final heading error [deg]"}


def _unit(key: str) -> str:
    return "m" if key.endswith("_m") else "deg"


def colour(i: int) -> str:
    """The ``i``-th palette colour (cycling)."""
    return PALETTE[i % len(PALETTE)]


def _values(records: Sequence[dict], key: str, *, successes_only: bool = False) -> np.ndarray:
    vals = [r["metrics"].get(key) for r in records
            if not successes_only or r["metrics"].get("success")]
    return np.array([v for v in vals if v is not None], dtype=float)


def success_bars(ax, groups: Mapping[str, Mapping[str, dict]], families: Sequence[str]) -> None:
    """Bars of ``success_rate`` per family (x) and label (side by side), Wilson 95 % error
    bars from ``success_ci95``, the strict rate as a black tick. ``groups[label][family]`` is a
    ``summary.json`` group; a family a label lacks (or with no episode) gets no bar."""
    labels = list(groups)
    n = max(len(labels), 1)
    width = 0.8 / n
    x = np.arange(len(families))
    for i, label in enumerate(labels):
        heights, lo, hi, strict, xs = [], [], [], [], []
        for j, fam in enumerate(families):
            g = groups[label].get(fam)
            if not g or not g.get("episodes"):
                continue
            rate = float(g["success_rate"])
            ci = g["success_ci95"]
            xs.append(x[j] - 0.4 + width * (i + 0.5))
            heights.append(100 * rate)
            lo.append(100 * (rate - ci[0]))
            hi.append(100 * (ci[1] - rate))
            strict.append(100 * float(g["strict_success_rate"]))
        if not xs:
            continue
        ax.bar(xs, heights, width=width * 0.9, color=colour(i), label=label,
               yerr=[lo, hi], capsize=3, ecolor="k", error_kw={"lw": 1})
        ax.scatter(xs, strict, marker="D", s=28, color="w", edgecolors="k", zorder=5,
                   label="strict success" if i == 0 else None)
    ax.set_xticks(x, list(families))
    ax.set_ylim(0, 128)  # headroom above 100 % for the legend, so it covers no bar
    ax.set_yticks(np.arange(0, 101, 20))
    ax.set_ylabel("docked [%] (error bars: Wilson 95 %)")
    ax.set_title("success rate per family")
    ax.grid(axis="y", alpha=0.3)
    if ax.get_legend_handles_labels()[1]:  # some label had a finished episode
        ax.legend(fontsize=7, loc="upper center", ncol=min(len(labels) + 1, 4))


def _grouped(records_by_label: Mapping[str, Sequence[dict]], families: Sequence[str], key: str,
             successes_only: bool):
    labels = list(records_by_label)
    n = max(len(labels), 1)
    width = 0.8 / n
    data, positions, colours = [], [], []
    for j, fam in enumerate(families):
        for i, label in enumerate(labels):
            recs = [r for r in records_by_label[label] if r["scenario"] == fam]
            data.append(_values(recs, key, successes_only=successes_only))
            positions.append(j - 0.4 + width * (i + 0.5))
            colours.append(colour(i))
    return data, positions, colours, width


def time_boxes(ax, records_by_label: Mapping[str, Sequence[dict]],
               families: Sequence[str]) -> None:
    """Box plots of ``docked_at_s`` over the successes, one box per (family, label), all on
    one axis (labels coloured as in :func:`success_bars`)."""
    data, positions, colours, width = _grouped(records_by_label, families, "docked_at_s", True)
    _boxes_w(ax, data, positions, colours, width)
    ax.set_xticks(np.arange(len(families)), list(families))
    ax.set_xlim(-0.5, len(families) - 0.5)
    ax.set_ylabel("docked at [s] (start of the hold; successes)")
    ax.set_title("docking time")
    ax.grid(axis="y", alpha=0.3)


def _boxes_w(ax, data, positions, colours, width) -> None:
    keep = [k for k, d in enumerate(data) if d.size]
    if not keep:
        return
    bp = ax.boxplot([data[k] for k in keep], positions=[positions[k] for k in keep],
                    widths=width * 0.8, patch_artist=True, manage_ticks=False)
    for patch, k in zip(bp["boxes"], keep, strict=True):
        patch.set_facecolor(colours[k])
        patch.set_alpha(0.85)
    for med in bp["medians"]:
        med.set_color("k")


def _limit_line(ax, limit: float, unit: str, vertical: bool) -> str:
    """Draw the success limit dashed when the data's axis reaches it; otherwise say in the
    returned label suffix where it lies (the axis spans the data, not the limit)."""
    lo, hi = ax.get_xlim() if vertical else ax.get_ylim()
    if lo <= limit <= hi:
        (ax.axvline if vertical else ax.axhline)(limit, color="k", ls="--", lw=0.8)
        return " (dashed: success limit)"
    return f" (success limit {limit:g} {unit}, off scale)"


def error_boxes(ax, records_by_label: Mapping[str, Sequence[dict]], families: Sequence[str],
                key: str) -> None:
    """Box plots of a final error (``position_error_m`` or ``heading_error_deg``) over every
    finished episode with a value, one box per (family, label); the y axis spans the data
    (log scale for the position error); the success limit dashed when on the axis, else named
    in the label."""
    data, positions, colours, width = _grouped(records_by_label, families, key, False)
    _boxes_w(ax, data, positions, colours, width)
    limit = ERROR_LIMITS[key]
    every = np.concatenate([d for d in data if d.size]) if any(d.size for d in data) \
        else np.zeros(0)
    if key == "position_error_m":
        ax.set_yscale("log")
        if every.size:
            lo = max(float(every.min()), 1e-4)
            ax.set_ylim(lo / 1.5, max(float(every.max()), lo * 10) * 1.5)
    elif every.size:
        ax.set_ylim(0.0, max(float(every.max()), 1e-3) * 1.15)
    ax.set_xticks(np.arange(len(families)), list(families))
    ax.set_xlim(-0.5, len(families) - 0.5)
    ax.set_ylabel(ERROR_LABELS[key] + _limit_line(ax, limit, _unit(key), vertical=False))
    ax.set_title(ERROR_LABELS[key].split(" [")[0])
    ax.grid(axis="y", alpha=0.3)


def starts_map(ax, records: Sequence[dict], families: Sequence[str], dock, title: str) -> None:
    """Starts in the dock frame with 1.7 m heading arrows: colour = family, marker = outcome
    (legend: families, then outcomes with counts). ``dock`` is the campaign's ``DockConfig``."""
    from mppidock.plots import draw_world
    from mppidock.world.geometry import World

    draw_world(World(dock=dataclasses.replace(dock, x=0.0, y=0.0, yaw=0.0)), ax)
    outcomes: dict[str, int] = {}
    for j, fam in enumerate(families):
        mine = [r for r in records if r["scenario"] == fam]
        if not mine:
            continue
        pts = np.array([r["start_dock"] for r in mine], dtype=float).reshape(-1, 3)
        ax.quiver(pts[:, 0], pts[:, 1], np.cos(pts[:, 2]), np.sin(pts[:, 2]), color=colour(j),
                  angles="xy", scale_units="xy", scale=0.6, width=0.004, zorder=5)
        for outcome in sorted({r["metrics"].get("outcome") for r in mine}, key=str):
            sel = np.array([r["metrics"].get("outcome") == outcome for r in mine])
            ax.scatter(pts[sel, 0], pts[sel, 1], s=22, color=colour(j),
                       marker=OUTCOME_MARKERS.get(outcome, "x"), edgecolors="k",
                       linewidths=0.4, zorder=6)
            outcomes[outcome] = outcomes.get(outcome, 0) + int(sel.sum())
        ax.plot([], [], ls="none", marker="s", color=colour(j), label=f"{fam} ({len(mine)})")
    for outcome, count in outcomes.items():
        ax.plot([], [], ls="none", marker=OUTCOME_MARKERS.get(outcome, "x"), color="w",
                markeredgecolor="k", label=f"{outcome} ({count})")
    ax.set_aspect("equal")
    if records:
        pts = np.array([r["start_dock"] for r in records], dtype=float).reshape(-1, 3)
        reach = max(17.0, float(np.abs(pts[:, :2]).max()) + 3.0)
    else:
        reach = 17.0
    ax.set_xlim(-reach, reach)
    ax.set_ylim(-reach * 14 / 17, reach * 14 / 17)
    ax.set_xlabel("dock frame x [m] (+x into the berth)")
    ax.set_ylabel("dock frame y [m]")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", fontsize=7, ncol=2)


def error_hist(ax, records: Sequence[dict], families: Sequence[str], key: str,
               title: str) -> None:
    """Step histograms of a final error, one per family, bins spanning the data (log bins for
    the position error); the success limit as in :func:`error_boxes`."""
    from matplotlib.ticker import NullFormatter

    limit = ERROR_LIMITS[key]
    vals = {f: _values([r for r in records if r["scenario"] == f], key) for f in families}
    every = np.concatenate(list(vals.values())) if vals else np.zeros(0)
    if every.size:
        if key == "position_error_m":
            lo = max(float(every.min()), 1e-4)
            bins = np.geomspace(lo, max(float(every.max()) * 1.2, lo * 10), 25)
            ax.set_xscale("log")
            ax.xaxis.set_minor_formatter(NullFormatter())
        else:
            bins = np.linspace(0.0, max(float(every.max()), 1e-3) * 1.15, 31)
        for j, fam in enumerate(families):
            v = vals[fam]
            if v.size:
                ax.hist(np.clip(v, bins[0], bins[-1]), bins=bins, histtype="step", lw=1.5,
                        color=colour(j), label=f"{fam} ({v.size})")
        ax.set_xlim(bins[0], bins[-1])
        ax.legend(fontsize=7)
    ax.set_xlabel(ERROR_LABELS[key] + _limit_line(ax, limit, _unit(key), vertical=True))
    ax.set_ylabel("episodes")
    ax.yaxis.get_major_locator().set_params(integer=True)
    ax.set_title(title)
    ax.grid(alpha=0.3)


def summary_figure(summary: dict, records: Sequence[dict], configs: Sequence) -> object:
    """``summary.png``: a top row comparing the configurations (success rate with Wilson
    intervals per family, docking-time boxes, heading-error boxes), then one row per
    configuration (starts by family and outcome, position- and heading-error histograms)."""
    import matplotlib.pyplot as plt

    families = list(summary["campaign"]["scenarios"])
    rows = 1 + len(configs)
    fig, axes = plt.subplots(rows, 3, figsize=(16, 4.8 * rows), squeeze=False)
    groups = {e.name: summary["results"][e.name] for e in configs}
    by_label = {e.name: [r for r in records if r["config"] == e.name] for e in configs}
    success_bars(axes[0][0], groups, families)
    time_boxes(axes[0][1], by_label, families)
    error_boxes(axes[0][2], by_label, families, "heading_error_deg")
    for row, entry in zip(axes[1:], configs, strict=True):
        mine = by_label[entry.name]
        starts_map(row[0], mine, families, entry.config.dock, f"{entry.name}: starts")
        error_hist(row[1], mine, families, "position_error_m", f"{entry.name}: position error")
        error_hist(row[2], mine, families, "heading_error_deg", f"{entry.name}: heading error")
    fig.tight_layout()
    return fig


def comparison_figure(groups: Mapping[str, Mapping[str, dict]],
                      records_by_label: Mapping[str, Sequence[dict]],
                      families: Sequence[str]) -> object:
    """``mppidock report``'s figure: success rate (Wilson 95 %), docking time, final position
    and heading error, each per family with the labels side by side."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(13, 9), squeeze=False)
    success_bars(axes[0][0], groups, families)
    time_boxes(axes[0][1], records_by_label, families)
    error_boxes(axes[1][0], records_by_label, families, "position_error_m")
    error_boxes(axes[1][1], records_by_label, families, "heading_error_deg")
    fig.tight_layout()
    return fig
