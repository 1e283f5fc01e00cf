"""The mission family of ``mppidock eval`` (docs/evaluation.md, "The mission family"):
planning, the record's metrics, the summary's phases and error codes, the replay files.
The missions are faked (a real one takes minutes); the family's episodes are run for real
by the campaign of docs/procedure.md."""

from __future__ import annotations

import json
import shlex

import numpy as np
import pytest

from mppidock.cli import main
from mppidock.errors import ParameterError
from mppidock.evaluation.campaign import run_campaign
from mppidock.evaluation.missions import (
    MISSION,
    episode_metrics,
    mission_outcome,
    phase_names,
)
from mppidock.evaluation.params import CampaignParams, ConfigEntry, plan_campaign
from mppidock.evaluation.seeds import episode_seed
from mppidock.procedure import codes
from mppidock.procedure.campaign import draw_mission_tables
from mppidock.procedure.mission import load_mission
from mppidock.sim.metrics import METRIC_KEYS

PHASES = (("dock", "dock B1", "docked"), ("hold", "hold 10 s", "held"),
          ("undock", "undock", "undocked"), ("station_keep", "station_keep 20 s", "kept"),
          ("dock", "dock B2", "docked"))


def fake_mission_metrics(seed: int) -> dict:
    """run_mission-like metrics: seed % 4 == 1 collides in the second docking, == 2 fails
    to stage the first (903), else succeeds."""
    fail = {1: (4, codes.FAILED_TO_CONTROL, True), 2: (0, codes.FAILED_TO_STAGE, False)}
    at, code, collided = fail.get(seed % 4, (None, codes.NONE, False))
    phases, t = [], 0.0
    for i, (task, label, state) in enumerate(PHASES):
        p = {"index": i, "task": task, "label": label, "dock_id": None, "num_retries": 0}
        if at is not None and i > at:
            p.update(state="skipped", success=False, error_code=None, error_name=None)
        else:
            bad = i == at
            p.update(state="failed" if bad else state, success=not bad, start_s=t,
                     end_s=t + 20.0, duration_s=20.0, collided=bad and collided,
                     error_code=code if bad else 0,
                     error_name=codes.error_name(code if bad else 0),
                     reason="staging pose not reached in 300 s" if bad and not collided
                     else "ok", position_error_m=0.02, heading_error_deg=0.5)
            if task == "station_keep":
                p.update(vrx_score=0.02, mean_position_error_m=0.01,
                         mean_heading_error_deg=0.2)
            t += 20.0
        phases.append(p)
    return {"success": at is None, "collided": collided, "error_code": int(code),
            "error_name": codes.error_name(code), "failed_phase": at, "num_retries": 0,
            "phases": phases, "docks": [], "sim_time_s": t, "wall_time_s": 0.0,
            "path_length_m": 50.0, "min_clearance_m": -0.01 if collided else 0.8}


def fake_family_episode(spec):
    assert spec.scenario == MISSION
    return episode_metrics(fake_mission_metrics(spec.seed), spec)


def _seeds_with(n):
    """The first mission campaign seed whose n episodes hit each fake case."""
    for s in range(200):
        got = {episode_seed(s, MISSION, i) % 4 for i in range(n)}
        if {0, 1, 2} <= got:
            return s
    raise AssertionError("no such seed")


def test_mission_tasks_draw_the_mission_generator_from_the_episode_seed():
    tasks = plan_campaign(CampaignParams(scenarios=(MISSION,), episodes=2, seed=3),
                          [ConfigEntry.load("default")])
    assert [t.scenario for t in tasks] == [MISSION, MISSION]
    for i, t in enumerate(tasks):
        assert t.seed == episode_seed(3, MISSION, i) == t.spec.seed
        tables = draw_mission_tables(t.seed)
        assert list(t.start) == tables["start"] and list(t.spec.start) == tables["start"]
        assert list(t.dock) == tables["docks"][0]["pose"] == list(t.spec.dock)
        assert t.spec.scenario == MISSION
        assert len(t.spec.obstacles) == 6  # the two other berths' three walls each
    assert tasks[0].seed != tasks[1].seed


@pytest.mark.parametrize("field, value", [
    ("oracle_dock", True), ("duration", 100.0), ("hold_after", 5.0), ("dock", (1, 2, 0)),
    ("random_dock", True), ("backend", "pybullet")])
def test_the_mission_family_refuses_what_a_mission_cannot_do(field, value):
    params = CampaignParams(scenarios=("front", MISSION), episodes=1, **{field: value})
    with pytest.raises(ParameterError) as info:
        plan_campaign(params, [ConfigEntry.load("default")])
    assert info.value.field == field


def test_cli_refuses_a_mission_flag_with_exit_2(tmp_path, capsys):
    out = tmp_path / "c"
    assert main(["eval", "--scenarios", MISSION, "--oracle-dock", "--out", str(out),
                 "--workers", "1", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "--oracle-dock" in err and "mission" in err and not out.exists()


def test_record_metrics_hold_every_key_and_the_mission_fields():
    tasks = plan_campaign(CampaignParams(scenarios=(MISSION,), episodes=1),
                          [ConfigEntry.load("default")])
    spec = tasks[0].spec
    m = episode_metrics(fake_mission_metrics(1), spec)
    assert set(METRIC_KEYS) <= set(m)
    assert m["outcome"] == "collided" and not m["success"] and m["collided"]
    assert m["error_code"] == 905 and m["failed_phase"] == 4
    assert m["error"].startswith("905 FAILED_TO_CONTROL in phase 5 (dock B2)")
    assert m["dock1_state"] == "docked" and m["dock2_state"] == "failed"
    assert m["keep_vrx_score"] == 0.02
    assert mission_outcome(fake_mission_metrics(2)) == "aborted"
    assert mission_outcome(fake_mission_metrics(0)) == "docked"
    assert phase_names([{"task": t} for t, _, _ in PHASES]) == [
        "dock1", "hold", "undock", "station_keep", "dock2"]


def test_mission_campaign_summary_phases_codes_and_replay_files(tmp_path):
    n = 6
    seed = _seeds_with(n)
    out = tmp_path / "camp"
    outcome = run_campaign(CampaignParams(scenarios=(MISSION,), episodes=n, seed=seed),
                           [ConfigEntry.load("default")], out, workers=1,
                           episode_fn=fake_family_episode, quiet=True)
    seeds = [episode_seed(seed, MISSION, i) for i in range(n)]
    s = json.loads((out / "summary.json").read_text())
    ms = s["results"]["default"][MISSION]["mission"]
    ok = sum(x % 4 not in (1, 2) for x in seeds)
    collided = sum(x % 4 == 1 for x in seeds)
    staged = sum(x % 4 == 2 for x in seeds)
    assert ms["missions"] == n and ms["successes"] == ok and ms["collisions"] == collided
    assert ms["phases"]["dock1"] == {"attempted": n, "succeeded": n - staged,
                                     "duration_s": ms["phases"]["dock1"]["duration_s"]}
    assert ms["phases"]["dock2"]["attempted"] == n - staged
    assert ms["phases"]["dock2"]["succeeded"] == ok
    assert ms["undock_success_of_docked"] == [n - staged, n - staged]
    assert ms["error_codes"] == {k: v for k, v in (("NONE", ok), ("FAILED_TO_STAGE", staged),
                                                   ("FAILED_TO_CONTROL", collided)) if v}
    assert s["results"]["default"][MISSION]["successes"] == ok
    md = (out / "summary.md").read_text()
    assert "## Missions" in md and "dock2 ok/tried" in md
    # every failure: its code in failures.txt and a replay command of its own mission file
    lines = (out / "failures.txt").read_text().splitlines()
    assert lines[0].startswith(f"# {n - ok} failed")
    cmds = [ln for ln in lines[1:] if not ln.startswith("#")]
    notes = [ln for ln in lines[1:] if ln.startswith("#")]
    assert len(cmds) == n - ok and all(("905 FAILED_TO_CONTROL" in x) or
                                       ("903 FAILED_TO_STAGE" in x) for x in notes)
    for (rec, cmd), line in zip(outcome.failures, cmds, strict=True):
        assert cmd == line
        argv = shlex.split(cmd)
        assert argv[:2] == ["mppidock", "mission"]
        mission = load_mission(argv[2])
        tables = draw_mission_tables(rec["seed"])
        assert mission.seed == rec["seed"] and list(mission.start) == tables["start"]
        assert [list(b.pose) for b in mission.database.berths] == [
            d["pose"] for d in tables["docks"]]
        assert np.allclose(mission.start, rec["start"])


def test_an_interrupted_mission_campaign_resumes(tmp_path):
    out = tmp_path / "camp"
    params = CampaignParams(scenarios=(MISSION,), episodes=3, seed=1)
    entry = [ConfigEntry.load("default")]
    run_campaign(params, entry, out, workers=1, episode_fn=fake_family_episode, quiet=True)
    whole = json.loads((out / "summary.json").read_text())["results"]
    lines = (out / "episodes.jsonl").read_text().splitlines()
    (out / "episodes.jsonl").write_text("\n".join(lines[:1]) + "\n")  # two were lost
    again = run_campaign(params, entry, out, workers=1, episode_fn=fake_family_episode,
                         quiet=True, resume=True)
    assert again.ran == 2
    assert json.loads((out / "summary.json").read_text())["results"] == whole


def test_a_fault_condition_s_mission_file_carries_its_fault(tmp_path):
    """eval --faults: the replay file of a failed mission names a configuration beside it
    that holds the added fault (the base preset alone would replay a healthy vessel)."""
    from mppidock.faults.config import fault_entries

    n = 4
    seed = _seeds_with(n)
    out = tmp_path / "camp"
    entries = fault_entries([ConfigEntry.load("default")], "thruster-loss")
    outcome = run_campaign(CampaignParams(scenarios=(MISSION,), episodes=n, seed=seed),
                           entries, out, workers=1, episode_fn=fake_family_episode,
                           quiet=True)
    assert outcome.failures
    for _rec, cmd in outcome.failures:
        mission = load_mission(shlex.split(cmd)[2])
        assert mission.config.faults.names == ("thruster-loss",)
        assert mission.config.vessel == entries[0].config.vessel
    assert sorted(p.name for p in (out / "missions").glob("*.config.toml")) == [
        "default+thruster-loss.config.toml"]
