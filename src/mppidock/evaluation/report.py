"""Campaign reports: episodes.csv, summary.json, summary.md, summary.png, failures.txt.

Every file is regenerated from the episode records and written atomically
(:mod:`mppidock.io`), so an interrupted campaign never leaves a half-written one.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import shlex
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from mppidock.evaluation.missions import MISSION, mission_summary, mission_table, replay_command
from mppidock.evaluation.params import FORMAT, CampaignParams, ConfigEntry, Task
from mppidock.evaluation.stats import OBSTACLE_CLEARANCE_TARGET, ZONE_SPEED_LIMIT, summarize_group
from mppidock.io import save_figure, write_json, write_text
from mppidock.provenance import provenance
from mppidock.sim.metrics import METRIC_KEYS

CSV_LEAD = ("config", "scenario", "index", "seed", "start_x", "start_y", "start_yaw",
            "dock_x", "dock_y", "dock_yaw", "start_dock_x", "start_dock_y", "start_dock_yaw")


# --------------------------------------------------------------------------- summary

def build_summary(params: CampaignParams, configs: Sequence[ConfigEntry], tasks: Sequence[Task],
                  records: Sequence[dict], sessions: Sequence[dict],
                  argv: list[str] | None = None) -> dict[str, Any]:
    """``summary.json``'s content.

    ``results[config][scenario]`` is :func:`~mppidock.evaluation.stats.summarize_group` plus
    ``planned``; ``results[config]["all"]`` pools the scenarios. ``campaign`` holds the
    parameters, ``episodes_planned`` / ``episodes_done``, ``complete``, ``wall_time_s``
    (all sessions) and ``sessions``.
    """
    results: dict[str, dict] = {}
    for entry in configs:
        per: dict[str, dict] = {}
        mine = [r for r in records if r["config"] == entry.name]
        for scenario in (*params.scenarios, "all"):
            group = mine if scenario == "all" else [r for r in mine
                                                    if r["scenario"] == scenario]
            planned = sum(1 for t in tasks if t.config == entry.name
                          and (scenario == "all" or t.scenario == scenario))
            per[scenario] = {"planned": planned, **summarize_group(group)}
            mission = mission_summary(group)
            if mission is not None:  # the mission family's phases and error codes
                per[scenario]["mission"] = mission
        results[entry.name] = per
    return {
        "format": FORMAT,
        "campaign": {
            **params.to_dict(),
            "configs": [e.name for e in configs],
            "config_sources": {e.name: e.source for e in configs},
            "episodes_planned": len(tasks),
            "episodes_done": len(records),
            "complete": len(records) == len(tasks),
            "wall_time_s": sum(float(s.get("wall_time_s") or 0.0) for s in sessions),
            "sessions": list(sessions),
        },
        "results": results,
        "provenance": provenance(argv, params.backend, {e.name: e.config for e in configs},
                                 {e.name: e.preset for e in configs}),
    }


def _num(x: Any, digits: int = 2) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    return f"{x:.{digits}f}"


def _pair(stat: dict, digits: int = 2) -> str:
    return f"{_num(stat.get('median'), digits)} / {_num(stat.get('p95'), digits)}"


def success_cells(g: dict) -> tuple[str, str]:
    """A group's "docked [95% CI]" and "strict" table cells (``0/0`` and ``-`` when empty)."""
    n = g["episodes"]
    if not n:
        return "0/0", "-"
    lo, hi = g["success_ci95"]
    return (f"{g['successes']}/{n} = {100 * g['success_rate']:.0f}% "
            f"[{100 * lo:.0f}, {100 * hi:.0f}]", f"{100 * g['strict_success_rate']:.0f}%")


def summary_table(summary: dict) -> str:
    """Markdown table, one row per (scenario, configuration), configurations side by side
    within each scenario (``all`` pools the scenarios). An ``aborted`` column follows
    ``timeout`` when any episode was aborted, ``left berth`` and the obstacle clearance
    come last when any episode reports them."""
    camp = summary["campaign"]
    scenarios = list(camp["scenarios"]) + (["all"] if len(camp["scenarios"]) > 1 else [])
    results = summary["results"]
    has_left = any("left_berth" in g for per in results.values() for g in per.values())
    zone_key = f"fraction_le_{ZONE_SPEED_LIMIT:g}"
    head = ["scenario", "config", "episodes", "docked [95% CI]", "strict", "collided",
            "timeout", "error", "pos. err. med/p95 [m]", "heading err. med/p95 [deg]",
            "final speed med/p95 [m/s]", "max speed p95 [m/s]", "docked at med/p95 [s]",
            "time ratio med/p95",
            "path eff. med", "jerk med [m/s^3]", "min clear. med [m]",
            "thrust rate med [N]", "thrust TV med [N/s]", "thrust HF share med",
            "impulse med [N s]",
            f"zone speed p95 [m/s] (<= {ZONE_SPEED_LIMIT:g})"]
    has_obstacles = any("min_obstacle_clearance_m" in g for per in results.values()
                        for g in per.values())
    # aborted episodes (a fault or a procedure gave up: docs/faults.md) get their own
    # column, after timeout, in a campaign that has any; so a row's outcomes always add up
    has_aborted = any(g["outcomes"].get("aborted", 0) for per in results.values()
                      for g in per.values())
    if has_aborted:
        head.insert(head.index("timeout") + 1, "aborted")
    if has_left:
        head.append("left berth")
    if has_obstacles:
        head.append(f"obstacle clear. p1/med [m] (>= {OBSTACLE_CLEARANCE_TARGET:g})")
    rows = []
    for scenario in scenarios:
        for name in camp["configs"]:
            g = results[name][scenario]
            n = g["episodes"]
            docked, strict = success_cells(g)
            zone = g["max_speed_in_zone_mps"]
            frac = zone.get(zone_key)
            row = [scenario, name, f"{n}" + (f" of {g['planned']}" if n != g["planned"] else ""),
                   docked, strict, str(g["collisions"]), str(g["outcomes"].get("timeout", 0)),
                   str(g["errors"]), _pair(g["position_error_m"]),
                   _pair(g["heading_error_deg"], 1), _pair(g["final_speed_mps"], 3),
                   _num(g["max_speed_mps"]["p95"], 3), _pair(g["docked_at_s"], 1),
                   _pair(g["time_ratio"]) if "time_ratio" in g else "-",
                   _num(g["path_efficiency"]["median"]), _num(g["mean_jerk"]["median"], 3),
                   _num(g["min_clearance_m"]["median"]),
                   *(_num(g[k].get("median"), 3) if k in g else "-"
                     for k in ("thrust_rate_mean_n", "thrust_tv_n_per_s", "thrust_hf_share",
                               "impulse_ns")),
                   _num(zone["p95"], 3) + (f" ({100 * frac:.0f}%)" if frac is not None else "")]
            if has_aborted:  # (before the columns appended below)
                row.insert(head.index("aborted"), str(g["outcomes"].get("aborted", 0)))
            if has_left:
                lb = g.get("left_berth")
                row.append(f"{lb['count']}/{lb['n']}" if lb else "-")
            if has_obstacles:
                oc = g.get("min_obstacle_clearance_m")
                key = f"fraction_ge_{OBSTACLE_CLEARANCE_TARGET:g}"
                row.append(f"{_num(oc['p1'])} / {_num(oc['median'])} "
                           f"({100 * oc[key]:.0f}%)" if oc else "-")
            rows.append(row)
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def _disturbance_text(camp: dict) -> str:
    cdir, wdir = camp.get("current_dir"), camp.get("wind_dir")
    if cdir is None and wdir is None:
        return (f"current {camp['current']:g} m/s, wind {camp['wind']:g} N (directions drawn "
                "per episode)")

    def toward(d):
        return "direction drawn per episode" if d is None else f"toward {d:g} rad"

    return (f"current {camp['current']:g} m/s ({toward(cdir)}), wind {camp['wind']:g} N "
            f"({toward(wdir)})")


def summary_markdown(summary: dict, failures: Sequence[tuple[dict, str]]) -> str:
    """``summary.md``: parameters, the table, failures (count; commands in failures.txt)."""
    camp = summary["campaign"]
    prov = summary["provenance"]
    state = "complete" if camp["complete"] else (
        f"INCOMPLETE: {camp['episodes_done']} of {camp['episodes_planned']} episodes "
        "(continue with --resume)")
    dock = ("random per episode (within 50 m of the origin)" if camp["random_dock"]
            else (" ".join(f"{v:g}" for v in camp["dock"]) if camp["dock"] else
                  "each configuration's dock pose"))
    lines = [
        "# mppidock evaluation campaign", "",
        f"- status: {state}",
        f"- configurations: {', '.join(camp['configs'])}",
        f"- scenarios: {', '.join(camp['scenarios'])}; {camp['episodes']} episodes each; "
        f"campaign seed {camp['seed']}",
        f"- dock: {dock}; backend {camp['backend']}; "
        f"{'oracle dock; ' if camp['oracle_dock'] else ''}"
        f"duration {camp['duration'] if camp['duration'] is not None else 'from config'}",
        f"- {_disturbance_text(camp)}; hold after {camp['hold_after']:g} s",
        f"- wall time {camp['wall_time_s']:.1f} s over {len(camp['sessions'])} session(s)",
        f"- mppidock {prov['version']} (commit {prov['git_commit'] or 'unknown'}): "
        f"`{shlex.join(prov['command'])}`",
        "",
        summary_table(summary),
        *(["## Missions", "", mission_table(summary),
           "Per phase: succeeded / attempted (median duration of the attempted, s); "
           "undocked of docked: undockings that succeeded of the missions whose first "
           "docking did; mission time over the successful missions.", ""]
          if mission_table(summary) else []),
        "Errors count as failures. Median / p95 over all finished episodes with a value; "
        "docked-at over successes; 95% CI is Wilson's.",
        "",
        f"## Failures: {len(failures)}",
        "",
    ]
    if failures:
        lines.append("Re-run commands for each are in `failures.txt`.")
        lines.append("")
    return "\n".join(lines)


# --------------------------------------------------------------------------- failures

def rerun_command(record: dict, entry: ConfigEntry, params: CampaignParams) -> str:
    """``mppidock run ...`` that replays the episode of ``record`` alone."""
    def num(v: float) -> str:
        return repr(float(v))

    cmd = ["mppidock", "run", "--start", *map(num, record["start"]),
           "--dock", *map(num, record["dock"]), "--seed", str(record["seed"]),
           "--config", entry.source]
    if params.duration is not None:
        cmd += ["--duration", num(params.duration)]
    if params.backend != "embedded":
        cmd += ["--backend", params.backend]
    if params.oracle_dock:
        cmd.append("--oracle-dock")
    cs, cd, wf, wd = record.get("disturbance") or (0.0, 0.0, 0.0, 0.0)
    if cs:
        cmd += ["--current", num(cs), num(cd)]
    if wf:
        cmd += ["--wind", num(wf), num(wd)]
    if params.hold_after:
        cmd += ["--hold-after", num(params.hold_after)]
    for name in added_faults(entry):  # eval --faults (CONFIG+NAME)
        cmd += ["--fault", name]
    from mppidock.world.obstacles import describe, obstacles_from_tables

    tables = (record.get("metrics") or {}).get("obstacles") or []
    own = tables[len(entry.config.world.obstacles):]  # the configuration's come with it
    for ob in obstacles_from_tables(own, "obstacles"):
        cmd += ["--obstacle", describe(ob, precise=True)]
    return shlex.join(cmd)


def added_faults(entry: ConfigEntry) -> tuple[str, ...]:
    """The faults ``eval --faults`` added to ``entry``'s configuration (``CONFIG+NAME``):
    its fault names beyond those of the source it was loaded from (every one when the
    source can no longer be read)."""
    from mppidock.config import load_config

    faults = tuple(entry.config.faults.names)
    try:
        own_faults = tuple(load_config(entry.source).faults.names)
    except ValueError:  # the source is gone or changed since: replay every fault
        own_faults = ()
    if faults[:len(own_faults)] == own_faults:
        faults = faults[len(own_faults):]
    return faults


def failure_commands(records: Sequence[dict], configs: Sequence[ConfigEntry],
                     params: CampaignParams, out_dir=None) -> list[tuple[dict, str]]:
    """``(record, re-run command)`` of every episode that did not succeed (errors included);
    a mission episode's is ``mppidock mission`` of its file in ``out_dir``'s ``missions/``
    (:func:`~mppidock.evaluation.missions.replay_command`)."""
    by_name = {e.name: e for e in configs}
    return [(r, replay_command(r, out_dir) if r["scenario"] == MISSION
             else rerun_command(r, by_name[r["config"]], params)) for r in records
            if not r["metrics"].get("success")]


def failure_line(record: dict) -> str:
    """``config scenario #index (seed S): outcome[: error]``."""
    m = record["metrics"]
    extra = f": {m['error']}" if m.get("error") else ""
    return (f"{record['config']} {record['scenario']} #{record['index']} "
            f"(seed {record['seed']}): {m.get('outcome')}{extra}")


def failures_text(failures: Sequence[tuple[dict, str]]) -> str:
    lines = [f"# {len(failures)} failed episode(s); each command replays one alone"]
    for rec, cmd in failures:
        lines += [f"# {failure_line(rec)}", cmd]
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------- files

def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ""
    if isinstance(v, (list, tuple, dict)):
        return json.dumps(v, separators=(",", ":"))
    return str(v)


def episodes_csv(records: Sequence[dict]) -> str:
    """``episodes.csv``: the lead columns, every METRIC_KEYS key (``scenario`` and ``seed``
    once), then any further metric keys (sorted)."""
    metric_cols = [k for k in METRIC_KEYS if k not in CSV_LEAD]
    extra = sorted({k for r in records for k in r["metrics"]} - set(METRIC_KEYS)
                   - set(CSV_LEAD))
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow([*CSV_LEAD, *metric_cols, *extra])
    for r in records:
        m = r["metrics"]
        lead = [r["config"], r["scenario"], r["index"], r["seed"], *r["start"], *r["dock"],
                *r["start_dock"]]
        w.writerow([_cell(v) for v in lead] + [_cell(m.get(k)) for k in (*metric_cols, *extra)])
    return buf.getvalue()


def write_reports(out_dir: str | os.PathLike, summary: dict, records: Sequence[dict],
                  configs: Sequence[ConfigEntry],
                  failures: Sequence[tuple[dict, str]]) -> list[Path]:
    """Write episodes.csv, summary.json, summary.md, failures.txt, summary.png (atomically);
    returns their paths."""
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    paths = [out / n for n in ("episodes.csv", "summary.json", "summary.md", "failures.txt",
                               "summary.png")]
    write_text(paths[0], episodes_csv(records))
    write_json(paths[1], summary)
    write_text(paths[2], summary_markdown(summary, failures))
    write_text(paths[3], failures_text(failures))
    from mppidock.evaluation.figures import summary_figure

    fig = summary_figure(summary, records, configs)
    try:
        save_figure(fig, paths[4], dpi=100)
    finally:
        plt.close(fig)
    return paths
