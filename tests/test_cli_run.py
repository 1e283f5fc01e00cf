"""`mppidock run` and `mppidock config`: outputs, exit codes, nothing written on bad input."""

import dataclasses
import json
import tomllib

import numba
import pytest

import mppidock.commands.run as run_cmd
from mppidock.cli import main
from mppidock.config import Config, Disturbance
from mppidock.provenance import config_sha256
from mppidock.sim.episode import EpisodeSpec


def test_run_writes_metrics_trajectory_and_figure(tmp_path, capsys):
    out = tmp_path / "r"
    rc = main(["run", "--start", "7.3", "-5.2", "0.1", "--duration", "40", "--seed", "1",
               "--out", str(out), "--quiet"])
    assert rc == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["outcome"] == "docked" and m["seed"] == 1 and m["scenario"] == "custom"
    assert m["provenance"]["version"] and m["provenance"]["backend"] == "embedded"
    assert m["provenance"]["config"]["cost"]["formulation"] == "geodesic"
    # the effective configuration is the default preset, unmodified, with its TOML hash
    assert m["provenance"]["config_sha256"] == config_sha256(Config())
    assert m["provenance"]["config_preset"] == "default"
    assert m["provenance"]["config_modified"] is False
    header = (out / "trajectory.csv").read_text().splitlines()[0].split(",")
    assert header[:4] == ["t", "x", "y", "psi"] and "est_status" in header
    assert (out / "trajectory.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    printed = capsys.readouterr().out
    assert "outcome" in printed and "docked" in printed


@pytest.mark.parametrize("argv, message", [
    (["run", "--scenario", "sideways"], "unknown scenario"),
    (["run", "--start", "12", "-5", "0"], "overlaps"),
    (["run", "--start", "0", "nan", "0"], "finite"),
    (["run", "--config", "no-such-file.toml"], "neither a preset"),
    (["run", "--seed", "-1"], "seed"),
    (["run", "--duration", "0"], "duration"),
    (["run", "--scenario", "front", "--start", "0", "0", "0"], "either"),
    (["run", "--video", "x.gif"], "pybullet"),
    (["run", "--current", "-1", "0"], "SPEED must be a number >= 0"),
    (["run", "--current", "0.1", "north"], "DIR"),
    (["run", "--wind", "1", "2", "3"], "FORCE [DIR]"),
])
def test_run_bad_input_exits_2_with_one_line_and_writes_nothing(tmp_path, capsys, argv,
                                                                 message):
    out = tmp_path / "never"
    rc = main(argv + ["--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert message in err and len(err.splitlines()) == 1
    assert not out.exists()


def test_invalid_toml_and_unknown_key_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[cost\nw_back = 1")
    assert main(["run", "--config", str(bad), "--out", str(tmp_path / "o")]) == 2
    assert "invalid TOML" in capsys.readouterr().err
    unknown = tmp_path / "unknown.toml"
    unknown.write_text("[cost]\nw_bak = 1.0\n")
    assert main(["run", "--config", str(unknown), "--out", str(tmp_path / "o")]) == 2
    assert "w_bak" in capsys.readouterr().err
    neg = tmp_path / "neg.toml"
    neg.write_text("[mppi]\nsamples = 0\n")
    assert main(["config", "--config", str(neg)]) == 2
    assert "samples" in capsys.readouterr().err
    lam = tmp_path / "lam.toml"
    lam.write_text("[mppi]\ntemperature = 0.0\n")
    assert main(["config", "--config", str(lam)]) == 2
    assert "lambda" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_more_mppi_threads_than_numba_has_exits_2_and_writes_nothing(tmp_path, capsys):
    many = tmp_path / "threads.toml"
    many.write_text(f"[mppi]\nthreads = {numba.config.NUMBA_NUM_THREADS + 1}\n")
    assert main(["run", "--config", str(many), "--out", str(tmp_path / "o")]) == 2
    assert "NUMBA_NUM_THREADS" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_config_prints_valid_toml_that_round_trips(tmp_path, capsys):
    assert main(["config", "--config", "paper"]) == 0
    text = capsys.readouterr().out
    data = tomllib.loads(text)
    assert data["preset"] == "paper" and data["cost"]["formulation"] == "paper"
    assert data["cost"]["w_max_speed"] == 5.0 and data["mppi"]["samples"] == 500
    f = tmp_path / "again.toml"
    f.write_text(text)
    assert main(["config", "--config", str(f)]) == 0
    again = tomllib.loads(capsys.readouterr().out)
    again.pop("name"), data.pop("name")
    assert again == data


def test_environment_failure_exits_1_with_one_line(tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    code = main(["run", "--backend", "pybullet", "--gui", "--duration", "1",
                 "--out", str(tmp_path / "r")])
    ours = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("mppidock: ")]
    assert code == 1
    assert len(ours) == 1 and "DISPLAY" in ours[0], ours
    assert "(--gui)" in ours[0] and "--video FILE" in ours[0]  # the library's words as flags
    assert not (tmp_path / "r" / "metrics.json").exists()


def test_unexpected_failure_exits_1_with_traceback(monkeypatch, capsys):
    import mppidock.commands.scan as scan_cmd

    def boom(args):
        raise ZeroDivisionError("deliberate")

    monkeypatch.setattr(scan_cmd, "main", boom)
    code = main(["scan", "--pose", "0", "0", "0", "--out", "x.png"])
    err = capsys.readouterr().err
    assert code == 1
    assert "Traceback" in err and "unexpected failure: ZeroDivisionError: deliberate" in err


def test_every_episode_parameter_has_a_run_flag(capsys):
    names = [f.name for f in dataclasses.fields(EpisodeSpec)]
    names += [f.name for f in dataclasses.fields(Disturbance)] + ["gui", "video"]
    names += ["out", "record"]  # the command's own outputs
    assert set(names) == set(run_cmd.FLAG_NAMES)
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    text = capsys.readouterr().out
    for flag in run_cmd.FLAG_NAMES.values():
        for option in flag.split()[0].split("/"):
            assert option + " " in text, flag
