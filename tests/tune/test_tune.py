"""``mppidock tune``: the search space's checks, the score's order, a resumed study with no
lost and no repeated trial, and best.toml (a fake episode function; seconds in all)."""

from __future__ import annotations

import csv
import sys
from pathlib import Path

import pytest

optuna = pytest.importorskip("optuna", reason="the 'tune' extra (optuna) is not installed")

sys.path.insert(0, str(Path(__file__).parent))
import _tunefakes  # noqa: E402

import mppidock.commands.tune as tune_cmd  # noqa: E402
from mppidock.cli import main  # noqa: E402
from mppidock.config import load_config  # noqa: E402
from mppidock.tune.objective import best_possible, score_records, tie_scale  # noqa: E402
from mppidock.tune.space import load_space  # noqa: E402
from mppidock.tune.study import run_study  # noqa: E402

SPACE = """\
base = "paper"
[campaign]
scenarios = ["front", "side"]
episodes = 2
seed = 3
[space.cost.w_dock_goal]
low = 0.1
high = 30.0
log = true
[space.cost.v_max]
low = 0.15
high = 0.5
[space.mppi.samples]
low = 200
high = 600
step = 100
"""


@pytest.fixture(autouse=True)
def _fake(monkeypatch, tmp_path):
    monkeypatch.setattr(tune_cmd, "EPISODE_FN", _tunefakes.tune_episode)
    monkeypatch.chdir(tmp_path)
    _tunefakes.CALLS.clear()
    _tunefakes.STOP_AT.clear()


def _space(tmp_path, text=SPACE, name="space.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


@pytest.mark.parametrize("change, words", [
    (("[space.cost.w_dock_goal]", "[space.cost.w_dock_gaol]"), "w_dock_gaol"),
    (("[space.mppi.samples]", "[space.vessel.m11]"), "space.vessel"),
    (("low = 0.1\n", "low = -1.0\n"), "low must be > 0 with log"),
    (("low = 0.15", "low = 0.9"), "low must be below high"),
    (("step = 100", "step = 0.5"), "step"),
    (("low = 200", "low = 200.5"), "must be an integer"),
    (("high = 0.5", "high = -0.5"), "low must be below high"),
    (("low = 0.15\nhigh = 0.5", "low = -0.5\nhigh = 0.5"), "gives no valid configuration"),
    (("episodes = 2", "episodes = 0"), "campaign.episodes"),
    (("scenarios = [\"front\", \"side\"]", "scenarios = [\"upside\"]"), "upside"),
    (("base = \"paper\"", "base = \"nonesuch\""), "nonesuch"),
    (("seed = 3", "sed = 3"), "campaign.sed"),
    (("log = true", "log = true\nlag = 1"), "lag"),
])
def test_bad_space_exits_2_and_writes_nothing(tmp_path, capsys, change, words):
    text = SPACE.replace(*change, 1)
    assert text != SPACE
    space = _space(tmp_path, text)
    assert main(["tune", "--space", str(space), "--trials", "2", "--out", "study"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0] and str(space) in err[0], err
    assert not (tmp_path / "study").exists()


@pytest.mark.parametrize("argv, words", [
    (["--trials", "0"], "--trials"), (["--workers", "0"], "--workers"),
    (["--prune-after", "0"], "--prune-after"), (["--pruner", "median"], "median"),
    (["--address", "auto"], "--executor ray"),
])
def test_bad_flags_exit_2(tmp_path, capsys, argv, words):
    space = _space(tmp_path)
    assert main(["tune", "--space", str(space), "--out", "study", *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0], err
    assert not (tmp_path / "study").exists()


def test_missing_optuna_is_one_line_exit_1(tmp_path, capsys, monkeypatch):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "optuna" else real(name, *a))
    assert main(["tune", "--space", str(_space(tmp_path)), "--out", "study"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "pip install" in err[0] and "optuna" in err[0], err
    assert not (tmp_path / "study").exists()


def test_more_successes_always_score_higher():
    for n in (1, 3, 6, 30, 150):
        tie = tie_scale(n)
        for k in range(n):
            worst_k1 = score_records(_recs(k + 1, n, docked=149.9, rate=1e9), n, 150.0)
            best_k = score_records(_recs(k, n, docked=0.0, rate=0.0), n, 150.0)
            assert worst_k1["score"] > best_k["score"], (n, k)
            assert best_k["score"] - best_k["wilson_lower"] <= tie * (1 + 1e-9)
    # the pruning bound: all remaining episodes dock, at the best tie-breakers
    recs = _recs(1, 3, docked=10.0, rate=0.0)  # 1 of 3 recorded docked, 3 more planned
    assert best_possible(recs, 6) >= score_records(_recs(4, 6, 0.0, 0.0), 6, 150.0)["score"]
    assert best_possible(recs, 6) < score_records(_recs(5, 6, 149.0, 9.0), 6, 150.0)["score"]


def _recs(k, n, docked, rate):
    return [{"metrics": {"success": i < k, "docked_at_s": docked if i < k else None,
                         "thrust_rate_mean_n": rate}} for i in range(n)]


def _trials(study_dir):
    with open(study_dir / "trials.csv") as fh:
        return list(csv.DictReader(fh))


def test_interrupted_study_resumes_without_lost_or_repeated_trials(tmp_path):
    space = load_space(str(_space(tmp_path)))
    kw = dict(trials=4, seed=1, startup_trials=2, episode_fn=_tunefakes.tune_episode,
              quiet=True)
    ref = run_study(space, tmp_path / "ref", **kw)
    ref_calls = list(_tunefakes.CALLS)
    assert not ref.interrupted and ref.ran == 4
    _tunefakes.CALLS.clear()
    # Ctrl-C in the middle of trial 1 (its second episode; trial 0 ran before)
    calls_before = sum(1 for name, _ in ref_calls if name == "trial-0000")
    _tunefakes.STOP_AT.append(calls_before + 2)
    part = run_study(space, tmp_path / "s", **kw)
    assert part.interrupted and part.ran == 1
    states = {t.number: t.state.name for t in part.study.get_trials()}
    assert states[1] == "RUNNING" and len(states) == 2
    # resume: the stored space, the same trial 1 continued, 2 more trials
    done = run_study(None, tmp_path / "s", resume=True, **kw)
    assert not done.interrupted
    got, want = _trials(tmp_path / "s"), _trials(tmp_path / "ref")
    assert [r["number"] for r in got] == [str(i) for i in range(4)]
    assert [r["state"] for r in got] == [r["state"] for r in want]
    for g, w in zip(got, want, strict=True):
        assert {k: v for k, v in g.items() if k != "number"} == \
               {k: v for k, v in w.items() if k != "number"}
    # no episode of the interrupted trial ran twice, none was lost
    lines = (tmp_path / "s" / "trials" / "0001" / "episodes.jsonl").read_text().splitlines()
    assert len(lines) == len(set(lines)) == int(got[1]["episodes"])
    calls = list(_tunefakes.CALLS)
    del calls[calls_before + 1]  # the interrupted call returned nothing: it ran again
    assert sorted(calls) == sorted(ref_calls)
    # the base trial first, best.toml reads back as a configuration with the best values
    assert got[0]["base"] == "True"
    cfg = load_config(str(tmp_path / "s" / "best.toml"))
    assert cfg.name == "mppidock-best" and cfg.cost.formulation == "paper"
    best = done.best
    assert cfg.cost.w_dock_goal == pytest.approx(best["values"]["cost.w_dock_goal"])
    assert cfg.mppi.samples == best["values"]["mppi.samples"]
    for name in ("report.md", "report.png", "trials.csv", "study.json", "journal.log"):
        assert (tmp_path / "s" / name).is_file()
    # nothing left to do: a further resume runs no trial
    again = run_study(None, tmp_path / "s", resume=True, **kw)
    assert again.ran == 0


def test_cli_study_and_resume_errors(tmp_path, capsys):
    space = _space(tmp_path)
    argv = ["tune", "--space", str(space), "--trials", "2", "--out", "st", "--quiet"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "Trials: 2" in out and "best.toml" in out
    assert main(argv) == 2  # the folder holds a study
    assert "--resume" in capsys.readouterr().err
    assert main(["tune", "--resume", "--out", "st", "--trials", "3", "--quiet"]) == 0
    assert len(_trials(tmp_path / "st")) == 3
    assert main(["tune", "--resume", "--out", "nothing-here"]) == 2
    assert "holds no tuning study" in capsys.readouterr().err
