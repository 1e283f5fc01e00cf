"""``mppidock eval`` through mppidock.cli.main: bad input, a full run, Ctrl-C and --resume."""

from __future__ import annotations

import dataclasses
import json
import os
import re
import signal
import sys
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
import _evalfakes  # noqa: E402

import mppidock.commands.eval as eval_cmd  # noqa: E402
import mppidock.commands.run as run_cmd  # noqa: E402
from mppidock.cli import build_parser, main  # noqa: E402
from mppidock.config import Disturbance  # noqa: E402
from mppidock.errors import ParameterError  # noqa: E402
from mppidock.evaluation.params import CampaignParams  # noqa: E402

HERE = Path(__file__).parent
REPO = HERE.parents[1]
FLAGS = ("--scenarios", "--episodes", "--seed", "--workers", "--config", "--dock",
         "--random-dock", "--duration", "--out", "--resume", "--oracle-dock", "--backend",
         "--current", "--wind", "--hold-after", "--quiet")


@pytest.fixture(autouse=True)
def _fake(monkeypatch, tmp_path):
    monkeypatch.setattr(eval_cmd, "EPISODE_FN", _evalfakes.fake_episode)
    monkeypatch.chdir(tmp_path)  # the default --out lands here if a test forgets it


_timeless = _evalfakes.timeless_summary


@pytest.mark.parametrize("argv, words", [
    (["--episodes", "0"], "--episodes"),
    (["--scenarios", "front,upside"], "front, side, behind"),
    (["--scenarios", ""], "--scenarios"),
    (["--config", "missing.toml"], "missing.toml"),
    (["--config", "bad.toml"], "bad.toml"),
    (["--config", "unknown.toml"], "nonsense"),
    (["--workers", "0"], "--workers"),
    (["--seed", "-1"], "--seed"),
    (["--duration", "0"], "--duration"),
    (["--current", "-0.1"], "--current"),
    (["--backend", "gazebo"], "gazebo"),
    (["--dock", "1", "2", "3", "--random-dock"], "--random-dock"),
    (["--episodes", "many"], "many"),
    (["--hold-after", "-1"], "--hold-after must be a number >= 0"),
    (["--current", "0.1", "2", "3"], "--current"),
    (["--current", "0.1", "north"], "'random'"),
    (["--wind", "-1"], "--wind: FORCE must be a number >= 0"),
])
def test_bad_input_exits_2_with_one_line_and_writes_nothing(argv, words, tmp_path, capsys):
    (tmp_path / "bad.toml").write_text("[cost\nw_back = ")
    (tmp_path / "unknown.toml").write_text("[cost]\nnonsense = 1\n")
    before = sorted(p.name for p in tmp_path.iterdir())
    rc = main(["eval", *argv, "--out", str(tmp_path / "out"), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.count("\n") == 1 and err.startswith("mppidock: error:") and words in err
    assert not (tmp_path / "out").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == before


def test_resume_without_campaign_exits_2(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    assert main(["eval", "--resume", "--out", str(tmp_path / "empty")]) == 2
    assert "holds no evaluation campaign" in capsys.readouterr().err
    assert not list((tmp_path / "empty").iterdir())
    assert main(["eval", "--resume"]) == 2
    assert "--resume needs --out" in capsys.readouterr().err
    assert not (tmp_path / "runs").exists()


def test_full_run_two_configs(tmp_path, capsys):
    toml = tmp_path / "slow.toml"
    toml.write_text('name = "slow"\n[cost]\nw_back = 0.2\n')
    out = tmp_path / "camp"
    rc = main(["eval", "--scenarios", "front,side", "--episodes", "3", "--seed", "2",
               "--workers", "2", "--config", "default", "--config", str(toml),
               "--current", "0.1", "--wind", "2", "--duration", "80", "--out", str(out),
               "--quiet"])
    cap = capsys.readouterr()
    assert rc == 0 and cap.err == ""
    summary = json.loads((out / "summary.json").read_text())
    assert summary["campaign"]["configs"] == ["default", "slow"]
    assert summary["provenance"]["command"][:2] == ["mppidock", "eval"]
    assert summary["provenance"]["config"]["slow"]["cost"]["w_back"] == 0.2
    # the side-by-side table on stdout is summary.md's
    table = [ln for ln in cap.out.splitlines() if ln.startswith("|")]
    assert len(table) == 2 + 3 * 2  # header, rule, (front, side, all) x 2 configs
    assert all(ln in (out / "summary.md").read_text() for ln in table)
    # every failure is listed with a command that replays it alone
    cmds = re.findall(r"^  (mppidock run .*)$", cap.out, re.M)
    fails = [r for r in map(json.loads, (out / "episodes.jsonl").read_text().splitlines())
             if not r["metrics"]["success"]]
    assert len(cmds) == len(fails) > 0
    rec = fails[0]
    args = cmds[0].split()
    assert args[args.index("--seed") + 1] == str(rec["seed"])
    start = [float(v) for v in args[args.index("--start") + 1:args.index("--start") + 4]]
    assert start == rec["start"]  # full precision: replays the exact start
    assert args[args.index("--current") + 1] == "0.1" and "--wind" in args
    assert args[args.index("--duration") + 1] == "80.0"
    cfg = args[args.index("--config") + 1]
    assert cfg in ("default", str(toml.resolve()))


def test_help_and_docs_name_every_flag(capsys):
    with pytest.raises(SystemExit):
        main(["eval", "--help"])
    text = capsys.readouterr().out
    docs = (REPO / "docs" / "evaluation.md").read_text()
    for flag in FLAGS:
        assert flag in text, flag
        assert f"`{flag}" in docs, flag


def test_ctrl_c_stops_cleanly_and_resume_completes(tmp_path, capsys):
    out = tmp_path / "camp"
    argv = ["eval", "--episodes", "10", "--seed", "9", "--workers", "2", "--out", str(out),
            "--quiet"]
    proc = _evalfakes.eval_subprocess(argv, 1.0)
    jsonl = out / "episodes.jsonl"
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        if jsonl.exists() and len(jsonl.read_text().splitlines()) >= 4:
            break
        if proc.poll() is not None:
            break
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGINT)  # as a terminal's Ctrl-C: parent and workers
    stdout, stderr = proc.communicate(timeout=30)
    assert proc.returncode == 130, stderr
    assert "--resume" in stderr and "Traceback" not in stderr
    lines = [json.loads(x) for x in jsonl.read_text().splitlines()]  # every line complete
    done = {(r["scenario"], r["index"]) for r in lines}
    assert 4 <= len(lines) < 30
    summary = json.loads((out / "summary.json").read_text())
    assert summary["campaign"]["episodes_done"] == len(lines)
    assert summary["campaign"]["complete"] is False
    assert not list(out.glob(".*"))

    # resume in this process (the non-sleeping fake gives the same metrics)
    ran = []
    orig = eval_cmd.EPISODE_FN

    def spy(spec):  # workers=1 runs in-process, so a closure is fine
        ran.append((spec.scenario, spec.seed))
        return orig(spec)

    eval_cmd.EPISODE_FN = spy
    capsys.readouterr()
    rc = main(["eval", "--resume", "--out", str(out), "--workers", "1", "--quiet"])
    assert rc == 0, capsys.readouterr().err
    assert len(ran) == 30 - len(lines)
    assert not {(s, r["seed"]) for r in lines for s in [r["scenario"]]} & set(ran)
    keys = [(r["scenario"], r["index"]) for r in
            map(json.loads, jsonl.read_text().splitlines())]
    assert len(keys) == len(set(keys)) == 30 and done <= set(keys)

    eval_cmd.EPISODE_FN = orig
    assert main(["eval", "--episodes", "10", "--seed", "9", "--workers", "1",
                 "--out", str(tmp_path / "ref"), "--quiet"]) == 0
    assert _timeless(out / "summary.json") == _timeless(tmp_path / "ref" / "summary.json")
    capsys.readouterr()


def test_resume_flags_must_match(tmp_path, capsys):
    out = tmp_path / "camp"
    assert main(["eval", "--episodes", "2", "--scenarios", "behind", "--out", str(out),
                 "--workers", "1", "--quiet", "--seed", "4"]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    capsys.readouterr()
    assert main(["eval", "--resume", "--out", str(out), "--episodes", "3"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("mppidock: error: --resume: parameters do not match")
    assert "episodes: campaign 2, now 3" in err
    assert main(["eval", "--resume", "--out", str(out), "--config", "paper"]) == 2
    assert "configs" in capsys.readouterr().err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    # matching flags (and flags left out) are fine
    assert main(["eval", "--resume", "--out", str(out), "--seed", "4", "--quiet"]) == 0


def test_every_library_parameter_has_an_eval_flag(capsys):
    names = [f.name for f in dataclasses.fields(CampaignParams)]
    names += ["workers", "configs", "out_dir", "resume"]  # run_campaign's own
    names += ["executor", "address"]  # where episodes run (docs/scaling.md)
    assert set(names) == set(eval_cmd.FLAG_NAMES)
    with pytest.raises(SystemExit):
        main(["eval", "--help"])
    text = capsys.readouterr().out
    for flag in eval_cmd.FLAG_NAMES.values():
        assert flag.split()[0] + " " in text, flag


@pytest.mark.parametrize("field, bad", [
    ("scenarios", ("upside",)), ("scenarios", ()), ("episodes", 0), ("seed", -1),
    ("dock", (1.0, 2.0)), ("duration", 0.0), ("backend", "gazebo"), ("current", -0.1),
    ("current_dir", float("nan")), ("wind", -1.0), ("wind_dir", "north"),
    ("hold_after", -1.0),
])
def test_params_errors_name_the_field_and_eval_words_its_flag(field, bad):
    with pytest.raises(ParameterError) as info:
        CampaignParams(**{field: bad})
    exc = info.value
    assert exc.field == field and field in str(exc)
    assert "--" not in str(exc)  # the library speaks parameters, not flags
    assert eval_cmd.FLAG_NAMES[field] in exc.worded(eval_cmd.FLAG_NAMES)


def _records(out):
    return [json.loads(x) for x in (out / "episodes.jsonl").read_text().splitlines()]


def test_current_and_wind_take_a_direction_or_draw_it(tmp_path):
    base = ["eval", "--episodes", "2", "--scenarios", "front,side", "--seed", "3",
            "--workers", "1", "--quiet"]
    forms = {"fixed": ["--current", "0.1", "1.5", "--wind", "2", "-0.5"],
             "random": ["--current", "0.1", "random", "--wind", "2", "random"],
             "short": ["--current", "0.1", "--wind", "2"],  # the older eval syntax
             "mixed": ["--current", "0.1", "1.5", "--wind", "2"]}
    for name, flags in forms.items():
        assert main([*base, *flags, "--out", str(tmp_path / name)]) == 0, name
    fixed = _records(tmp_path / "fixed")
    assert [r["disturbance"] for r in fixed] == [[0.1, 1.5, 2.0, -0.5]] * 4
    camp = json.loads((tmp_path / "fixed" / "summary.json").read_text())["campaign"]
    assert (camp["current"], camp["current_dir"], camp["wind"], camp["wind_dir"]) == \
        (0.1, 1.5, 2.0, -0.5)
    assert "toward 1.5 rad" in (tmp_path / "fixed" / "summary.md").read_text()
    drawn = _records(tmp_path / "random")
    assert len({r["disturbance"][1] for r in drawn}) == 4  # a direction per episode
    assert _timeless(tmp_path / "random" / "summary.json")["campaign"]["current_dir"] is None
    assert _timeless(tmp_path / "random" / "summary.json") == \
        _timeless(tmp_path / "short" / "summary.json")
    assert (tmp_path / "random" / "episodes.csv").read_text() == \
        (tmp_path / "short" / "episodes.csv").read_text()
    mixed = _records(tmp_path / "mixed")  # a given direction never shifts the other's draw
    assert [r["disturbance"][1] for r in mixed] == [1.5] * 4
    assert [r["disturbance"][3] for r in mixed] == [r["disturbance"][3] for r in drawn]

    # `run` has the same syntax; its random direction is the one eval drew for that seed
    rec = drawn[3]
    argv = ["run", "--start", *map(repr, rec["start"]), "--dock", *map(repr, rec["dock"]),
            "--seed", str(rec["seed"]), "--current", "0.1", "random", "--wind", "2"]
    spec = run_cmd.build_spec(build_parser().parse_args(argv))
    assert spec.disturbance == Disturbance(*rec["disturbance"])
    argv[-5:] = ["--current", "0.1", "1.5", "--wind", "2", "-0.5"]
    spec = run_cmd.build_spec(build_parser().parse_args(argv))
    assert spec.disturbance == Disturbance(0.1, 1.5, 2.0, -0.5)


def test_a_fault_condition_replays_with_its_fault(tmp_path, capsys):
    out = tmp_path / "camp"
    rc = main(["eval", "--scenarios", "front", "--episodes", "4", "--workers", "1",
               "--faults", "thruster-loss", "--out", str(out), "--quiet"])
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    cmds = re.findall(r"^  (mppidock run .*)$", cap.out, re.M)
    recs = [json.loads(line) for line in (out / "episodes.jsonl").read_text().splitlines()]
    failed = [r for r in recs if not r["metrics"]["success"]]
    assert len(cmds) == len(failed) > 0
    assert any(r["config"] == "default+thruster-loss" for r in failed)
    for cmd, rec in zip(cmds, failed, strict=True):
        args = cmd.split()
        if rec["config"] == "default+thruster-loss":
            assert args[args.index("--fault") + 1] == "thruster-loss"
        else:
            assert "--fault" not in args
        build_parser().parse_args(args[1:])  # a command run accepts
