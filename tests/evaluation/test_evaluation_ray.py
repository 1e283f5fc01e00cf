"""``--executor ray``: the same records and summary as the local executor, --resume across
executors, and a one-line exit 1 without Ray. The Ray part starts a local Ray instance with
2 CPUs (20-80 s on a shared 2-core machine): it runs with MPPIDOCK_RAY_TESTS=1 and the 'ray'
extra installed, and is skipped with the reason otherwise."""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

import pytest

HERE = Path(__file__).parent
sys.path.insert(0, str(HERE))
import _evalfakes  # noqa: E402

import mppidock.commands.eval as eval_cmd  # noqa: E402
from mppidock.cli import main  # noqa: E402
from mppidock.evaluation import executors  # noqa: E402

_timeless = _evalfakes.timeless_summary


def _records(path):
    out = {}
    for line in Path(path).read_text().splitlines():
        r = json.loads(line)
        r.pop("worker_s")
        out[(r["config"], r["scenario"], r["index"])] = r
    return out


@pytest.fixture
def fake(monkeypatch, tmp_path):
    monkeypatch.setattr(eval_cmd, "EPISODE_FN", _evalfakes.sleepy_episode)
    monkeypatch.setenv("FAKE_SLEEP_S", "0.02")
    # Ray's local workers inherit this environment: they import _evalfakes as we do
    paths = [str(HERE), *os.environ.get("PYTHONPATH", "").split(os.pathsep)]
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(os.path.abspath(p) for p in paths if p))
    monkeypatch.chdir(tmp_path)


def test_missing_ray_is_one_line_exit_1(fake, tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(executors, "ray_available", lambda: False)
    assert main(["eval", "--executor", "ray", "--episodes", "2", "--out", "c"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--executor ray" in err[0] and "pip install" in err[0], err
    assert not (tmp_path / "c").exists()


def test_address_needs_ray_executor(fake, tmp_path, capsys):
    assert main(["eval", "--address", "auto", "--episodes", "2", "--out", "c"]) == 2
    assert "--executor ray" in capsys.readouterr().err
    assert not (tmp_path / "c").exists()


@pytest.mark.skipif(not executors.ray_available(),
                    reason="the 'ray' extra is not installed (pip install 'mppidock[ray]')")
@pytest.mark.skipif(os.environ.get("MPPIDOCK_RAY_TESTS") != "1",
                    reason="starting a local Ray takes 20-80 s on a shared 2-core machine; "
                           "set MPPIDOCK_RAY_TESTS=1 to run it (docs/scaling.md)")
def test_ray_matches_local_and_resumes_across_executors(fake, tmp_path, capsys):
    common = ["eval", "--episodes", "4", "--seed", "0", "--quiet"]
    t0 = time.monotonic()
    assert main([*common, "--workers", "1", "--out", "local"]) == 0
    t1 = time.monotonic()
    assert main([*common, "--workers", "2", "--executor", "ray", "--out", "ray"]) == 0
    t2 = time.monotonic()
    assert _timeless("ray/summary.json") == _timeless("local/summary.json")
    assert _records("ray/episodes.jsonl") == _records("local/episodes.jsonl")
    sessions = json.loads(Path("ray/campaign.json").read_text())["sessions"]
    assert [(s["executor"], s["workers"]) for s in sessions] == [("ray", 2)]
    # a campaign begun on the local pool (its first 5 episodes kept) finished on Ray
    (tmp_path / "mixed").mkdir()
    for name in ("campaign.json", "episodes.jsonl"):
        lines = Path("local", name).read_text()
        if name == "episodes.jsonl":
            lines = "".join(lines.splitlines(keepends=True)[:5])
        Path("mixed", name).write_text(lines)
    assert main(["eval", "--resume", "--out", "mixed", "--executor", "ray", "--workers", "2",
                 "--quiet"]) == 0
    assert "7 run now" in capsys.readouterr().out
    assert _timeless("mixed/summary.json") == _timeless("local/summary.json")
    print(f"local {t1 - t0:.1f} s, ray {t2 - t1:.1f} s (12 fake episodes)")
