"""The examples run (briefly) and show what they claim."""

from __future__ import annotations

import importlib.util
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _load(name: str):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_own_loop_both_ways_give_the_same_trajectory(capsys):
    own_loop = _load("own_loop")
    assert own_loop.main(["--seconds", "2", "--scenario", "side", "--seed", "1"]) == 0
    out = capsys.readouterr().out
    assert "(a) outcome timeout after 2.0 s" in out
    assert "reproduces (a)'s 21 states bit for bit: True" in out


def test_harsh_sensor_example_loads():
    from mppidock.config import load_config

    cfg = load_config(str(EXAMPLES / "harsh.toml"))
    assert (cfg.lidar.noise_sigma, cfg.lidar.dropout, cfg.lidar.spurious) == (0.3, 0.3, 0.02)
    assert cfg.name == "harsh"


def test_train_sac_runs_or_names_its_extra(tmp_path, capsys):
    """With the optional 'rl' extra a short training writes the model and evaluates it;
    without it (CI) the script says which extra it needs and exits 1."""
    train_sac = _load("train_sac")
    argv = ["--timesteps", "50", "--eval-episodes", "1", "--duration", "2",
            "--out", str(tmp_path / "sac")]
    try:
        import stable_baselines3  # noqa: F401
    except ImportError:
        assert train_sac.main(argv) == 1
        assert "'rl' extra" in capsys.readouterr().err
        assert not (tmp_path / "sac").exists()
        return
    assert train_sac.main(argv) == 0
    out = capsys.readouterr().out
    assert (tmp_path / "sac" / "sac_model.zip").is_file()
    assert "docked 0/1" in out or "docked 1/1" in out
