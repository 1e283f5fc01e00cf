"""Every command's bad input, table-driven: the exit code, one line on stderr naming the flag
or key, nothing written, and no episode started (the input is checked before any work).

Runs in-process through ``mppidock.cli.main``; the episode functions are replaced by ones
that fail the test if called, so each case is cheap.
"""

from __future__ import annotations

import importlib.util
import os
import sys
from pathlib import Path

import numba
import pytest

sys.path.insert(0, str(Path(__file__).parent / "evaluation"))

import mppidock.commands.eval as eval_cmd  # noqa: E402
import mppidock.sim.episode as episode_mod  # noqa: E402
from mppidock.cli import main  # noqa: E402

HAS_FFMPEG = importlib.util.find_spec("imageio_ffmpeg") is not None

# TOML files the cases refer to as @name (written into the test's folder)
TOMLS = {
    "bad": "[cost\nw_back = ",
    "unknown": "[cost]\nnonsense = 1\n",
    "samples": "[mppi]\nsamples = 1000000000\n",
    "fine_grid": "[cost]\ngrid_resolution = 0.0001\n",
    "wide_grid": "[cost]\ngrid_half_extent = 100000\n",
    "tiny_dt": "[sim]\ndt = 1e-7\n",
    "mppi_dt": "[mppi]\ndt = 0.05\n",
    "rate3": "[lidar]\nrate_hz = 3\n",
    "threads": f"[mppi]\nthreads = {numba.config.NUMBA_NUM_THREADS + 1}\n",
    "beams": "[lidar]\nn_beams = 100000000\n",
    "long": "[sim]\nduration = 1e9\n",
    "far_dock": "[dock]\nx = 1e15\n",
    "substeps": "[plant]\nsubsteps = 1000000000\n",
    "zero_samples": "[mppi]\nsamples = 0\n",
    "lam": "[mppi]\ntemperature = 0.0\n",
}

# (id, argv, exit code, words in the one line). @name: a TOML of TOMLS; {tmp}: the folder;
# {file}: an existing plain file there; {dir_png}: an existing folder named d.png. A case
# without its own --out gets --out {tmp}/out (which must not appear).
RUN = [
    ("run-out-proc", ["run", "--out", "/proc/x"], 2, "--out '/proc/x' cannot be written"),
    ("run-out-under-file", ["run", "--out", "{file}/sub"], 2, "is a file, not a folder"),
    ("run-out-is-file", ["run", "--out", "{file}"], 2, "exists and is not a folder"),
    ("run-out-empty", ["run", "--out", ""], 2, "argument --out: expected a value"),
    ("run-scenario-empty", ["run", "--scenario", ""], 2, "argument --scenario"),
    ("run-config-empty", ["run", "--config", ""], 2, "argument --config"),
    ("run-start-far", ["run", "--start", "1e6", "0", "0"], 2, "--start position"),
    ("run-start-1e308", ["run", "--start", "1e308", "0", "0"], 2, "--start position"),
    ("run-start-yaw", ["run", "--start", "0", "-5", "1e9"], 2, "--start yaw"),
    ("run-dock-yaw", ["run", "--dock", "10", "-5", "1e300"], 2, "--dock yaw"),
    ("run-dock-far", ["run", "--dock", "1e15", "1e15", "0"], 2, "--dock position"),
    ("run-current-huge", ["run", "--current", "1e6", "0"], 2,
     "--current SPEED must be a current speed >= 0 and below the vessel's top speed 2 m/s"),
    ("run-current-top", ["run", "--current", "2", "0"], 2, "--current SPEED"),
    ("run-wind-huge", ["run", "--wind", "1e12", "0"], 2, "--wind FORCE must be a wind force"),
    ("run-duration-1e9", ["run", "--duration", "1e9"], 2, "--duration must be at most 86400"),
    ("run-duration-0", ["run", "--duration", "0"], 2, "--duration"),
    ("run-hold-after-huge", ["run", "--hold-after", "1e9"], 2, "--hold-after"),
    ("run-samples", ["run", "--config", "@samples"], 2, "GiB"),
    ("run-grid-fine", ["run", "--config", "@fine_grid"], 2, "grid_resolution"),
    ("run-grid-wide", ["run", "--config", "@wide_grid"], 2, "grid_half_extent"),
    ("run-sim-dt-tiny", ["run", "--config", "@tiny_dt"], 2, "sim: dt must be at least 0.001 s"),
    ("run-mppi-dt", ["run", "--config", "@mppi_dt"], 2, "mppi.dt = 0.05 s must be a whole"),
    ("run-lidar-rate", ["run", "--config", "@rate3"], 2, "LiDAR period"),
    ("run-threads", ["run", "--config", "@threads"], 2, "NUMBA_NUM_THREADS"),
    ("run-beams", ["run", "--config", "@beams"], 2, "n_beams"),
    ("run-config-duration", ["run", "--config", "@long"], 2, "sim: duration must be at most"),
    ("run-config-dock", ["run", "--config", "@far_dock"], 2, "dock: x, y"),
    ("run-substeps", ["run", "--config", "@substeps"], 2, "substeps"),
    ("run-video-mp4", ["run", "--backend", "pybullet", "--video", "x.mp4"],
     2 if HAS_FFMPEG else 1, "x.mp4" if HAS_FFMPEG else "--video FILE) needs imageio-ffmpeg"),
    ("run-video-suffix", ["run", "--backend", "pybullet", "--video", "x.avi"], 2,
     "--video FILE must end in .gif or .mp4"),
    ("run-video-own-file", ["run", "--backend", "pybullet", "--video", "run.gif"], 2,
     "one of the files the run writes"),
    ("run-video-under-file", ["run", "--backend", "pybullet", "--video", "{file}/v.gif"], 2,
     "--video FILE"),
    ("run-record-suffix", ["run", "--record", "x.bag"], 2, "--record must end in .mcap"),
    ("run-record-proc", ["run", "--record", "/proc/r.mcap"], 2, "--record '/proc/r.mcap'"),
    ("run-gif-speed", ["run", "--gif-speed", "0"], 2, "speed"),
    # the cases tests/test_cli_run.py had
    ("run-scenario-unknown", ["run", "--scenario", "sideways"], 2, "unknown scenario"),
    ("run-start-in-wall", ["run", "--start", "12", "-5", "0"], 2, "--start (12, -5, 0) overlaps"),
    ("run-start-nan", ["run", "--start", "0", "nan", "0"], 2, "finite"),
    ("run-config-missing", ["run", "--config", "no-such-file.toml"], 2, "neither a preset"),
    ("run-config-invalid", ["run", "--config", "@bad"], 2, "invalid TOML"),
    ("run-config-unknown-key", ["run", "--config", "@unknown"], 2, "nonsense"),
    ("run-seed", ["run", "--seed", "-1"], 2, "--seed"),
    ("run-scenario-and-start", ["run", "--scenario", "front", "--start", "0", "0", "0"], 2,
     "either"),
    ("run-video-embedded", ["run", "--video", "x.gif"], 2, "need --backend pybullet"),
    ("run-current-negative", ["run", "--current", "-1", "0"], 2, "SPEED must be a number >= 0"),
    ("run-current-dir", ["run", "--current", "0.1", "north"], 2, "DIR"),
    ("run-wind-three", ["run", "--wind", "1", "2", "3"], 2, "FORCE [DIR]"),
    ("run-unknown-flag", ["run", "--speed", "3"], 2, "unrecognized arguments"),
    ("run-fault-unknown", ["run", "--fault", "engine-fire"], 2, "--fault: unknown fault"),
    ("run-fault-time", ["run", "--fault", "thruster-loss@soon"], 2, "start time"),
    ("run-fault-needs-nav", ["run", "--fault", "gnss-outage"], 2, "navigation.enabled"),
]
SCAN = [
    ("scan-out-proc", ["scan", "--pose", "2", "-5", "0", "--out", "/proc/x.png"], 2,
     "--out '/proc/x.png' cannot be written"),
    ("scan-out-under-file", ["scan", "--pose", "2", "-5", "0", "--out", "{file}/s.png"], 2,
     "is not a folder"),
    ("scan-out-dir-png", ["scan", "--pose", "2", "-5", "0", "--out", "{dir_png}"], 2,
     "is an existing folder"),
    ("scan-out-empty", ["scan", "--pose", "2", "-5", "0", "--out", ""], 2, "argument --out"),
    ("scan-pose-1e300", ["scan", "--pose", "1e300", "0", "0", "--out", "{tmp}/s.png"], 2,
     "--pose position"),
    ("scan-dock-far", ["scan", "--pose", "0", "0", "0", "--dock", "1e5", "0", "0", "--out",
                       "{tmp}/s.png"], 2, "--dock position"),
    ("scan-pose-in-wall", ["scan", "--pose", "10", "-7", "0", "--out", "{tmp}/s.png"], 2,
     "--pose: start pose (10, -7, 0) overlaps an obstacle"),
    ("scan-not-png", ["scan", "--pose", "2", "-5", "0", "--out", "{tmp}/s.jpg"], 2,
     "--out must name a .png file"),
    ("scan-seed", ["scan", "--pose", "2", "-5", "0", "--seed", "-1", "--out", "{tmp}/s.png"],
     2, "--seed must be a non-negative integer"),
]
EVAL = [
    ("eval-out-proc", ["eval", "--out", "/proc/x"], 2, "--out '/proc/x' cannot be written"),
    ("eval-out-under-file", ["eval", "--out", "{file}/camp"], 2, "is a file, not a folder"),
    ("eval-out-empty", ["eval", "--out", ""], 2, "argument --out"),
    ("eval-config-empty", ["eval", "--config", ""], 2, "argument --config"),
    ("eval-lidar-rate", ["eval", "--config", "@rate3"], 2, "LiDAR period"),
    ("eval-threads", ["eval", "--config", "@threads"], 2, "NUMBA_NUM_THREADS"),
    ("eval-samples", ["eval", "--config", "@samples"], 2, "GiB"),
    ("eval-grid", ["eval", "--config", "@fine_grid"], 2, "grid_resolution"),
    ("eval-sim-dt", ["eval", "--config", "@tiny_dt"], 2, "dt must be at least"),
    ("eval-current-huge", ["eval", "--current", "1e6"], 2,
     "--current must be a current speed >= 0 and below the vessel's top speed"),
    ("eval-wind-huge", ["eval", "--wind", "1e12"], 2, "--wind must be a wind force"),
    ("eval-duration-1e9", ["eval", "--duration", "1e9"], 2, "--duration must be at most"),
    ("eval-hold-after-huge", ["eval", "--hold-after", "1e9"], 2, "--hold-after"),
    ("eval-dock-far", ["eval", "--dock", "1e15", "0", "0"], 2, "--dock position"),
    ("eval-episodes-huge", ["eval", "--episodes", "1000000000"], 2, "--episodes must be at most"),
    ("eval-workers-huge", ["eval", "--workers", "100000"], 2, "--workers must be at most"),
    # the cases tests/evaluation/test_evaluation_cli.py had
    ("eval-episodes-0", ["eval", "--episodes", "0"], 2, "--episodes"),
    ("eval-scenarios-unknown", ["eval", "--scenarios", "front,upside"], 2, "front, side, behind"),
    ("eval-scenarios-empty", ["eval", "--scenarios", ""], 2, "--scenarios"),
    ("eval-config-missing", ["eval", "--config", "missing.toml"], 2, "missing.toml"),
    ("eval-config-invalid", ["eval", "--config", "@bad"], 2, "bad.toml"),
    ("eval-config-unknown-key", ["eval", "--config", "@unknown"], 2, "nonsense"),
    ("eval-workers-0", ["eval", "--workers", "0"], 2, "--workers"),
    ("eval-seed", ["eval", "--seed", "-1"], 2, "--seed"),
    ("eval-duration-0", ["eval", "--duration", "0"], 2, "--duration"),
    ("eval-current-negative", ["eval", "--current", "-0.1"], 2, "--current"),
    ("eval-backend", ["eval", "--backend", "gazebo"], 2, "gazebo"),
    ("eval-dock-and-random", ["eval", "--dock", "1", "2", "3", "--random-dock"], 2,
     "--random-dock"),
    ("eval-episodes-word", ["eval", "--episodes", "many"], 2, "many"),
    ("eval-hold-after-negative", ["eval", "--hold-after", "-1"], 2,
     "--hold-after must be a number >= 0"),
    ("eval-current-three", ["eval", "--current", "0.1", "2", "3"], 2, "--current"),
    ("eval-current-dir", ["eval", "--current", "0.1", "north"], 2, "'random'"),
    ("eval-wind-negative", ["eval", "--wind", "-1"], 2, "--wind: FORCE must be a number >= 0"),
    ("eval-resume-no-out", ["eval", "--resume"], 2, "--resume needs --out"),
    ("eval-faults-unknown", ["eval", "--faults", "thruster-loss,meteor"], 2,
     "--faults: unknown fault 'meteor'"),
    ("eval-resume-nothing", ["eval", "--resume", "--out", "{tmp}/none"], 2,
     "holds no evaluation campaign"),
]
OTHER = [
    ("config-samples", ["config", "--config", "@samples"], 2, "GiB"),
    ("config-zero-samples", ["config", "--config", "@zero_samples"], 2, "samples"),
    ("config-lambda", ["config", "--config", "@lam"], 2, "lambda"),
    ("config-mppi-dt", ["config", "--config", "@mppi_dt"], 2, "sim.dt"),
    ("replay-nothing", ["replay", "{tmp}/nothing"], 2, "neither a run directory"),
    ("no-command", [], 2, "required"),
]
CASES = RUN + SCAN + EVAL + OTHER


def _files(root: Path) -> list[str]:
    return sorted(str(p.relative_to(root)) for p in root.rglob("*"))


@pytest.fixture
def no_episodes(monkeypatch):
    """Episode functions that fail the test: bad input must not start one."""
    started = []

    def refuse(*args, **kwargs):
        started.append(args)
        raise AssertionError("an episode started on bad input")

    monkeypatch.setattr(episode_mod, "run_episode", refuse)
    monkeypatch.setattr(eval_cmd, "EPISODE_FN", refuse)
    return started


@pytest.mark.parametrize("argv, code, words", [c[1:] for c in CASES],
                         ids=[c[0] for c in CASES])
def test_bad_input_fails_first_with_one_line(argv, code, words, tmp_path, monkeypatch, capsys,
                                             no_episodes):
    monkeypatch.chdir(tmp_path)  # default outputs (runs/...) would land here
    for name, text in TOMLS.items():
        (tmp_path / f"{name}.toml").write_text(text)
    (tmp_path / "plain").write_text("a file\n")
    (tmp_path / "d.png").mkdir()
    subs = {"{tmp}": str(tmp_path), "{file}": str(tmp_path / "plain"),
            "{dir_png}": str(tmp_path / "d.png")}

    def fill(a: str) -> str:
        if a.startswith("@"):
            return str(tmp_path / f"{a[1:]}.toml")
        for k, v in subs.items():
            a = a.replace(k, v)
        return a

    argv = [fill(a) for a in argv]
    if argv and argv[0] in ("run", "eval") and "--out" not in argv and "--resume" not in argv:
        argv += ["--out", str(tmp_path / "out")]
    if argv and argv[0] in ("run", "eval"):
        argv.append("--quiet")
    before = _files(tmp_path)
    rc = main(argv)
    err = capsys.readouterr().err
    lines = err.splitlines()
    assert rc == code, err
    assert len(lines) == 1, err
    assert lines[0].startswith("mppidock: error: ") and words in lines[0], lines[0]
    assert _files(tmp_path) == before  # nothing written (the probe folders are gone too)
    assert not no_episodes


def test_the_table_covers_every_command():
    assert {c[1][0] for c in CASES if c[1]} == {"run", "scan", "eval", "config", "replay"}
    assert len({c[0] for c in CASES}) == len(CASES)


def test_output_probe_leaves_nothing_and_accepts_writable_places(tmp_path):
    from mppidock.bounds import check_out_dir, check_out_file

    assert check_out_dir("out", tmp_path / "a" / "b") == tmp_path / "a" / "b"
    assert check_out_file("out", tmp_path / "x" / "f.png") == tmp_path / "x" / "f.png"
    (tmp_path / "d").mkdir()
    assert check_out_dir("out", tmp_path / "d") == tmp_path / "d"
    assert _files(tmp_path) == ["d"]


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write into a read-only folder")
def test_read_only_folder_is_refused(tmp_path, capsys):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        assert main(["run", "--out", str(ro / "r"), "--quiet"]) == 2
        assert "cannot be written" in capsys.readouterr().err
    finally:
        ro.chmod(0o700)
