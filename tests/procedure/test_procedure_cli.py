"""``mppidock run --docks/--dock-id`` and ``mppidock mission``: wrong requests fail cleanly
(an error code in metrics.json and exit 0), bad files exit 2 with one line and nothing
written, and a berth that is not where the database says fails with 904."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from mppidock.cli import main
from mppidock.procedure import codes

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
DOCKS = str(EXAMPLES / "docks.toml")


def test_unknown_dock_id_is_error_901_with_exit_0(tmp_path, capsys):
    out = tmp_path / "out"
    rc = main(["run", "--docks", DOCKS, "--dock-id", "Z", "--out", str(out), "--quiet"])
    assert rc == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["error_code"] == 901 and m["error_name"] == "DOCK_NOT_IN_DB"
    assert m["success"] is False and m["num_retries"] == 0 and "provenance" in m
    events = [json.loads(line) for line in (out / "events.jsonl").read_text().splitlines()]
    assert events[-1]["state"] == "failed" and events[-1]["error_code"] == 901
    assert "DOCK_NOT_IN_DB" in capsys.readouterr().out


@pytest.mark.parametrize("text, argv_extra, words", [
    ('[[docks]]\nid = "A"\npose = [1, 2]\n', [], "pose must be three finite numbers"),
    ('[[docks]\n', [], "not valid TOML"),
    ('[[docks]]\nid = "A"\npose = [0, 0, 0]\nwidth = 0\n', [], "width must be in"),
    (None, ["--oracle-dock"], "--oracle-dock is not available with --docks"),
    (None, ["--backend", "pybullet"], "--backend must be embedded"),
    (None, ["--scenario", "harbour"], "not a start preset"),
])
def test_bad_docking_requests_exit_2_with_one_line_and_nothing_written(tmp_path, capsys, text,
                                                                        argv_extra, words):
    docks = DOCKS
    if text is not None:
        docks = str(tmp_path / "docks.toml")
        Path(docks).write_text(text)
    out = tmp_path / "out"
    rc = main(["run", "--docks", docks, "--dock-id", "A", "--out", str(out), *argv_extra])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and words in err[0], err
    assert not out.exists()


def test_dock_id_without_database_exits_2(tmp_path, capsys):
    assert main(["run", "--dock-id", "A", "--out", str(tmp_path / "o")]) == 2
    assert "--dock-id needs --docks" in capsys.readouterr().err


@pytest.mark.parametrize("text, words", [
    ('docks = "docks.toml"\n[[phases]]\ntask = "dock"\ndock_id = "A"\n', "missing start"),
    ('docks = "docks.toml"\nstart = [0, 0, 0]\n[[phases]]\ntask = "fly"\n', "task must be"),
    ('docks = "docks.toml"\nstart = [0, 0, 0]\n[[phases]]\ntask = "undock"\n',
     "needs a dock phase before it"),
    ('docks = "docks.toml"\nstart = [0, 0, 0]\n[[phases]]\ntask = "hold"\nduration = -1\n',
     "needs a dock phase"),
    ('docks = "nowhere.toml"\nstart = [0, 0, 0]\n[[phases]]\ntask = "station_keep"\n',
     "not a readable file"),
    ('docks = "docks.toml"\nstart = [0, 0, 0]\n[[phases]]\ntask = "station_keep"\n'
     'duration = "long"\n', "duration must be a finite number"),
])
def test_bad_missions_exit_2_with_one_line(tmp_path, capsys, text, words):
    (tmp_path / "docks.toml").write_text(Path(DOCKS).read_text())
    f = tmp_path / "m.toml"
    f.write_text(text)
    out = tmp_path / "out"
    assert main(["mission", str(f), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0], err
    assert not out.exists()


def test_berth_not_where_the_database_says_fails_904_after_the_timeout():
    from mppidock.config import load_config
    from mppidock.procedure.database import load_docks
    from mppidock.procedure.request import run_dock_request

    cfg = load_config("default")
    db = load_docks(DOCKS, cfg.dock)
    berth = db.get("A")
    staging = berth.staging_pose()
    # the berth is really 3 m to port of where the database has it
    r = run_dock_request(cfg, db, "A", tuple(staging), true_pose=(10.0, -2.0, 0.0),
                         duration=60.0)
    m = r.metrics
    assert m["error_code"] == codes.FAILED_TO_DETECT_DOCK and m["success"] is False
    states = [e.state for e in r.events]
    assert states == ["stage", "detect", "failed"]
    detect_t = r.events[1].t
    assert r.events[-1].t - detect_t == pytest.approx(5.0, abs=0.25)
