"""Missions: the file's checks, the drawn missions of a campaign, and a short mission run
through the command (a phase that succeeds, then one that fails cleanly with 901)."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import numpy as np

from mppidock.cli import main
from mppidock.procedure.campaign import draw_mission_tables, mission_toml
from mppidock.procedure.mission import load_mission, parse_mission

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def test_example_mission_loads():
    m = load_mission(EXAMPLES / "mission.toml")
    assert [p.label() for p in m.phases] == ["dock A", "hold 30 s", "undock",
                                             "station_keep 60 s", "dock B"]
    assert m.database.ids == ("A", "B", "C") and m.start == (-2.0, -5.0, 0.0)


def test_drawn_missions_depend_on_the_seed_only_and_round_trip_as_files():
    a, b = draw_mission_tables(3), draw_mission_tables(3)
    assert a == b and a != draw_mission_tables(4)
    poses = np.array([d["pose"] for d in a["docks"]])
    assert poses.shape == (3, 3) and np.all(np.abs(poses[:, :2]) <= 30.0)
    m = parse_mission(tomllib.loads(mission_toml(a)))
    assert m.database.ids == ("B1", "B2", "B3") and m.seed == 3
    assert [p.task for p in m.phases] == ["dock", "hold", "undock", "station_keep", "dock"]


def test_a_mission_runs_its_phases_and_stops_at_a_clean_failure(tmp_path, capsys):
    f = tmp_path / "m.toml"
    f.write_text(f'docks = "{EXAMPLES / "docks.toml"}"\nstart = [-2.0, -5.0, 0.0]\n'
                 '[[phases]]\ntask = "station_keep"\nduration = 2.0\n'
                 '[[phases]]\ntask = "dock"\ndock_id = "Z"\n'
                 '[[phases]]\ntask = "station_keep"\nduration = 2.0\n')
    out = tmp_path / "out"
    assert main(["mission", str(f), "--out", str(out), "--quiet"]) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["success"] is False and m["error_code"] == 901 and m["failed_phase"] == 1
    keep, dock, skipped = m["phases"]
    assert keep["success"] is True and keep["state"] == "kept"
    assert keep["vrx_score"] is not None and keep["mean_position_error_m"] < 0.2
    assert dock["error_name"] == "DOCK_NOT_IN_DB" and skipped["state"] == "skipped"
    events = [json.loads(x) for x in (out / "events.jsonl").read_text().splitlines()]
    assert [e["state"] for e in events] == ["keep", "kept", "failed"]
    header = (out / "trajectory.csv").read_text().splitlines()[0].split(",")
    assert header[-2:] == ["phase", "task_state"]
    assert (out / "mission.png").stat().st_size > 0
