"""Random missions: a campaign of missions over drawn harbours (``mppidock mission --random
N``, docs/procedure.md, "Mission campaigns").

Each episode draws, from its seed alone, a dock database of :data:`N_BERTHS` berths of the
default size with centers uniform in a :data:`SQUARE_M` m square about the origin and
headings uniform in ``[-pi, pi)`` (redrawn until the database is valid: 2 m of water between
berths, staging poses in open water), a start uniform in the same square clear of every
berth by :data:`START_CLEARANCE_M`, and the mission ``dock B1 -> hold -> undock ->
station_keep -> dock B2`` over the first two berths.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from mppidock.errors import ParameterError

N_BERTHS = 3
SQUARE_M = 60.0  # m, side of the square the berths and the start are drawn in
START_CLEARANCE_M = 2.0  # m, least gap between the start and any berth's circumcircle
HOLD_S = 10.0  # s, the hold phase of a drawn mission
KEEP_S = 20.0  # s, its station-keeping phase
CAMPAIGN_STREAM = 15  # the SeedSequence key of the drawing stream (seed, 15)
MAX_DRAWS = 1000


def draw_mission_tables(seed: int, config=None) -> dict:
    """The TOML tables of episode ``seed``'s mission (see the module docstring)."""
    from mppidock.config import load_config
    from mppidock.procedure.database import berth_radius, parse_docks

    cfg = config or load_config("default")
    rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence([seed, CAMPAIGN_STREAM])))
    half = SQUARE_M / 2
    db = None
    for _ in range(MAX_DRAWS):
        docks = [{"id": f"B{i + 1}", "pose": [float(rng.uniform(-half, half)),
                                              float(rng.uniform(-half, half)),
                                              float(rng.uniform(-math.pi, math.pi))]}
                 for i in range(N_BERTHS)]
        try:
            db = parse_docks({"docks": docks}, "drawn", cfg.dock)
        except ParameterError:
            continue
        if all(max(abs(c) for c in b.staging_pose()[:2]) <= half for b in db.berths):
            break
        db = None
    if db is None:
        raise ValueError(f"no valid harbour in {MAX_DRAWS} draws")
    for _ in range(MAX_DRAWS):
        start = [float(rng.uniform(-half, half)), float(rng.uniform(-half, half)),
                 float(rng.uniform(-math.pi, math.pi))]
        if all(math.hypot(start[0] - b.x, start[1] - b.y) > berth_radius(b, cfg.dock)
               + START_CLEARANCE_M for b in db.berths):
            break
    else:
        raise ValueError(f"no start clear of the berths in {MAX_DRAWS} draws")
    return {"docks": docks, "start": start, "seed": int(seed),
            "phases": [{"task": "dock", "dock_id": "B1"},
                       {"task": "hold", "duration": HOLD_S},
                       {"task": "undock"},
                       {"task": "station_keep", "duration": KEEP_S},
                       {"task": "dock", "dock_id": "B2"}]}


def mission_toml(tables: dict) -> str:
    """A mission file holding ``tables`` (its docks inline): ``mppidock mission`` runs it."""
    lines = [f"start = [{', '.join(repr(v) for v in tables['start'])}]",
             f"seed = {tables['seed']}", ""]
    for d in tables["docks"]:
        lines += ["[[docks]]", f"id = \"{d['id']}\"",
                  f"pose = [{', '.join(repr(v) for v in d['pose'])}]", ""]
    for p in tables["phases"]:
        lines.append("[[phases]]")
        for k, v in p.items():
            lines.append(f"{k} = \"{v}\"" if isinstance(v, str) else f"{k} = {v!r}")
        lines.append("")
    return "\n".join(lines)


def run_campaign(n: int, seed: int, out: Path, *, report=print) -> dict:
    """Run ``n`` drawn missions (episode seeds ``seed .. seed + n - 1``) one after the
    other; write ``missions/epNNN.toml``, ``campaign.csv`` and ``summary.json`` into ``out``
    (each atomically) and return the summary."""
    from mppidock.io import write_text
    from mppidock.procedure.mission import parse_mission, run_mission

    rows = []
    names = ["dock1", "hold", "undock", "station_keep", "dock2"]
    for k in range(n):
        s = seed + k
        tables = draw_mission_tables(s)
        path = out / "missions" / f"ep{k:03d}.toml"
        write_text(path, mission_toml(tables))
        mission = parse_mission(tables, str(path), path.parent)
        r = run_mission(mission).metrics
        row = {"episode": k, "seed": s, "success": r["success"], "collided": r["collided"],
               "error_code": r["error_code"], "error_name": r["error_name"],
               "failed_phase": r["failed_phase"], "num_retries": r["num_retries"],
               "sim_time_s": r["sim_time_s"], "wall_time_s": r["wall_time_s"]}
        for name, ph in zip(names, r["phases"], strict=True):
            row[f"{name}_state"] = ph.get("state")
            row[f"{name}_success"] = ph.get("success")
        keep = r["phases"][3]
        row["vrx_score"] = keep.get("vrx_score")
        row["replay"] = f"mppidock mission {path}"
        rows.append(row)
        report(f"ep {k:3d} seed {s:4d}: {'ok' if row['success'] else 'FAILED'} "
               f"code {row['error_code']} ({row['error_name']}) retries {row['num_retries']} "
               f"phases {' '.join(str(row[f'{nm}_state']) for nm in names)} "
               f"{row['sim_time_s'] or 0:.0f} s sim, {row['wall_time_s']:.0f} s wall")
        _summarise(rows, names, len(rows), seed, out)  # an interrupted campaign keeps these
    return _summarise(rows, names, n, seed, out)


def _summarise(rows, names, n, seed, out):
    """Write ``campaign.csv`` and ``summary.json`` of the episodes so far."""
    import csv
    import io

    from mppidock.io import write_json, write_text
    from mppidock.procedure import codes

    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(rows[0]))
    w.writeheader()
    w.writerows(rows)
    write_text(out / "campaign.csv", buf.getvalue())
    per_phase = {}
    for name in names:
        tried = [r for r in rows if r[f"{name}_state"] not in (None, "skipped")]
        per_phase[name] = {"attempted": len(tried),
                           "succeeded": sum(bool(r[f"{name}_success"]) for r in tried)}
    docked = [r for r in rows if r["dock1_success"]]
    summary = {
        "episodes": n, "seed": seed,
        "mission_success": sum(bool(r["success"]) for r in rows),
        "collisions": sum(bool(r["collided"]) for r in rows),
        "undock_success_of_docked": [sum(bool(r["undock_success"]) for r in docked),
                                     len(docked)],
        "phases": per_phase,
        "error_codes": {codes.error_name(c): sum(r["error_code"] == c for r in rows)
                        for c in sorted({r["error_code"] for r in rows})},
        "failures": [{"episode": r["episode"], "error_code": r["error_code"],
                      "error_name": r["error_name"], "failed_phase": r["failed_phase"],
                      "replay": r["replay"]} for r in rows if not r["success"]],
        "mean_vrx_score": float(np.mean([r["vrx_score"] for r in rows
                                         if r["vrx_score"] is not None]))
        if any(r["vrx_score"] is not None for r in rows) else None,
    }
    write_json(out / "summary.json", summary)
    return summary


__all__ = ["draw_mission_tables", "mission_toml", "run_campaign"]
