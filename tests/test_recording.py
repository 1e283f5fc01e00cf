"""`mppidock run --record`, `mppidock replay`, `mppidock eval --record`: the MCAP file decodes
with mcap-ros2-support's reader, every channel at its rate and type, recording leaves the
episode unchanged, and a replay redraws the run's own figures."""

import json
import math
import re
import shutil

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from mppidock.cli import main
from mppidock.logs import ros_msgs
from mppidock.logs.mcap_log import TOPICS
from mppidock.logs.mcap_read import mcap_info, read_attachments
from mppidock.logs.rundir import RUN_FILES, parse_csv, read_run

DURATION = 4.0  # s: 41 rows at 10 Hz, 21 scans at 5 Hz
RUN = ["run", "--start", "7.3", "-5.2", "0.1", "--duration", str(DURATION), "--seed", "1",
       "--quiet"]
SKIP = {"wall_time_s", "real_time_factor", "startup_s", "timing_ms", "provenance"}


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    root = tmp_path_factory.mktemp("rec")
    out = root / "run"
    assert main(RUN + ["--record", "run.mcap", "--animate", "--out", str(out)]) == 0
    return out


def _messages(path):
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        return [(s.name, c.topic, m.log_time, d) for s, c, m, d in
                reader.iter_decoded_messages(log_time_order=True)]


def test_record_lands_in_out_and_is_listed(recorded, capsys):
    assert (recorded / "run.mcap").is_file()
    assert not [p for p in recorded.iterdir() if p.name.startswith(".")]  # no temp left


def test_every_channel_decodes_with_its_schema_and_rate(recorded):
    msgs = _messages(recorded / "run.mcap")
    by_topic = {}
    for schema, topic, t, _ in msgs:
        by_topic.setdefault(topic, []).append(t)
        assert schema == ros_msgs.schema_name(TOPICS[topic])
    assert set(by_topic) == set(TOPICS)
    rows = int(round(DURATION / 0.1)) + 1
    scans = int(round(DURATION * 5.0)) + 1
    assert len(by_topic["/odom"]) == rows and len(by_topic["/tf"]) == rows
    assert len(by_topic["/scan"]) == scans
    np.testing.assert_allclose(np.diff(by_topic["/odom"]) / 1e9, 0.1, atol=1e-6)  # 10 Hz
    np.testing.assert_allclose(np.diff(by_topic["/scan"]) / 1e9, 0.2, atol=1e-6)  # 5 Hz
    for topic in ("/dock/status", "/dock/stale", "/cmd/wrench", "/cmd/thrusters",
                  "/markers/disturbance"):
        assert len(by_topic[topic]) == rows, topic
    assert len(by_topic["/tf_static"]) == 1 and len(by_topic["/markers/world"]) == 1


def test_messages_carry_the_logged_values_in_ros_frames(recorded):
    log = read_run(recorded).log
    msgs = _messages(recorded / "run.mcap")
    odom = [d for _, topic, _, d in msgs if topic == "/odom"]
    assert odom[0].header.frame_id == "map" and odom[0].child_frame_id == "base_link"
    x = np.array([o.pose.pose.position.x for o in odom])
    np.testing.assert_allclose(x, log["x"], rtol=1e-5)
    q = odom[-1].pose.pose.orientation
    assert 2 * math.atan2(q.z, q.w) == pytest.approx(log["psi"][-1], abs=1e-5)
    u = np.array([o.twist.twist.linear.x for o in odom])  # body frame (child_frame_id)
    np.testing.assert_allclose(u, log["u"], rtol=1e-5, atol=1e-9)
    thr = [d for _, topic, _, d in msgs if topic == "/cmd/thrusters"]
    dim = thr[0].layout.dim[0]
    assert dim.label == "surge_stbd,surge_port,sway_bow,sway_stern" and dim.size == 4
    np.testing.assert_allclose([t.data[1] for t in thr], log["f1"], rtol=1e-5, atol=1e-9)
    wrench = [d for _, topic, _, d in msgs if topic == "/cmd/wrench"]
    surge = np.array([w.wrench.force.x for w in wrench])
    np.testing.assert_allclose(surge, log["f0"] + log["f1"], rtol=1e-4, atol=1e-6)
    scan = next(d for _, topic, _, d in msgs if topic == "/scan")
    assert scan.header.frame_id == "lidar" and len(scan.ranges) == 3600
    assert scan.angle_increment == pytest.approx(2 * math.pi / 3600, rel=1e-6)
    assert scan.range_max == pytest.approx(50.0)
    status = [d.data for _, topic, _, d in msgs if topic == "/dock/status"]
    np.testing.assert_array_equal(status, log["est_status"])
    est = [d for _, topic, _, d in msgs if topic == "/dock/estimate"]
    assert len(est) == int(np.sum(log["est_status"] > 0))
    tf_static = next(d for _, topic, _, d in msgs if topic == "/tf_static")
    frames = {(t.header.frame_id, t.child_frame_id): t for t in tf_static.transforms}
    assert frames[("map", "dock")].transform.translation.x == pytest.approx(10.0)
    assert ("base_link", "lidar") in frames
    tf = next(d for _, topic, _, d in msgs if topic == "/tf")
    assert tf.transforms[0].header.frame_id == "map"
    assert tf.transforms[0].child_frame_id == "base_link"
    world = next(d for _, topic, _, d in msgs if topic == "/markers/world")
    assert sum(m.ns == "walls" for m in world.markers) == 3
    roll = [(t, d) for _, topic, t, d in msgs if topic == "/markers/rollouts"]
    scan_times = {t for _, topic, t, _ in msgs if topic == "/scan"}
    assert roll and {t for t, _ in roll} <= scan_times  # with the scans, 5 Hz
    last = roll[-1][1]
    assert last.markers[0].action == 3 and len(last.markers) == 1 + 5  # delete-all, best 5
    assert len(last.markers[1].points) == 26  # every 2nd of the 51 poses, the last included


def test_recording_does_not_change_the_episode(recorded, tmp_path):
    plain = tmp_path / "plain"
    assert main(RUN + ["--out", str(plain)]) == 0
    assert (plain / "trajectory.csv").read_bytes() == (recorded / "trajectory.csv").read_bytes()
    a = json.loads((plain / "metrics.json").read_text())
    b = json.loads((recorded / "metrics.json").read_text())
    assert {k: v for k, v in a.items() if k not in SKIP} == \
        {k: v for k, v in b.items() if k not in SKIP}


def test_the_run_files_are_attached_to_the_mcap(recorded):
    att = read_attachments(recorded / "run.mcap")
    for name in RUN_FILES:
        assert att[name] == (recorded / name).read_bytes(), name


def test_replay_of_the_directory_and_of_the_mcap_redraws_the_same_figures(recorded, tmp_path,
                                                                          capsys):
    for src, name in ((recorded, "dir"), (recorded / "run.mcap", "mcap")):
        out = tmp_path / name
        assert main(["replay", str(src), "--animate", "--out", str(out)]) == 0
        for fig in ("trajectory.png", "run.gif"):
            assert (out / fig).read_bytes() == (recorded / fig).read_bytes(), (name, fig)
    assert "wrote" in capsys.readouterr().out


def test_replay_in_place_rewrites_the_figure_of_a_copied_run(recorded, tmp_path):
    copy = tmp_path / "copy"
    copy.mkdir()
    for name in RUN_FILES:
        shutil.copy(recorded / name, copy / name)
    assert main(["replay", str(copy)]) == 0
    assert (copy / "trajectory.png").read_bytes() == (recorded / "trajectory.png").read_bytes()
    assert not (copy / "run.gif").exists()


def test_replay_info_summarises_topics_types_counts_and_duration(recorded, capsys):
    assert main(["replay", "--info", str(recorded / "run.mcap")]) == 0
    text = capsys.readouterr().out
    assert text == mcap_info(recorded / "run.mcap")
    assert "profile:   ros2" in text and f"duration:  {DURATION:.3f} s" in text
    for topic, msg in TOPICS.items():
        line = next(ln for ln in text.splitlines() if f" {topic} " in ln)
        assert ros_msgs.schema_name(msg) in line
    assert re.search(r"/scan\s+21 msgs \(\s*5\.00 Hz\)", text)
    assert re.search(r"/odom\s+41 msgs \(\s*10\.00 Hz\)", text)
    assert "attachments: 3" in text


@pytest.mark.parametrize("argv, message", [
    (["replay", "--info", "somewhere"], "needs an .mcap"),
    (["replay", "no-such-dir"], "neither a run directory"),
    (["replay", "no-such.mcap"], "neither a run directory"),
    (["replay", "--info", "no-such.mcap"], "no MCAP file"),
    (["run", "--record", "run.bag"], "--record must end in .mcap"),
    (["run", "--gif-speed", "0"], "GIF speed"),
    (["run", "--backend", "pybullet", "--video", "run.gif"], "one of the files the run"),
])
def test_bad_input_exits_2_with_one_line(tmp_path, monkeypatch, capsys, argv, message):
    monkeypatch.chdir(tmp_path)
    rc = main(argv + (["--out", str(tmp_path / "never")] if argv[0] == "run" else []))
    err = capsys.readouterr().err.strip()
    assert rc == 2 and message in err and len(err.splitlines()) == 1
    assert not (tmp_path / "never").exists()


def test_replay_of_a_directory_without_metrics_exits_2(tmp_path, capsys):
    (tmp_path / "trajectory.csv").write_text("t,x\n0,0\n")
    assert main(["replay", str(tmp_path)]) == 2
    assert "no metrics.json" in capsys.readouterr().err
    assert not (tmp_path / "trajectory.png").exists()


def test_older_csv_without_the_new_columns_reads_them_as_nan():
    log = parse_csv("t,x,y\n0,1,2\n0.1,1.5,2\n")
    np.testing.assert_array_equal(log["x"], [1.0, 1.5])
    assert np.isnan(log["dist_est_fx"]).all() and len(log["psi"]) == 2


def test_eval_record_writes_one_readable_mcap_per_episode(tmp_path, capsys):
    out = tmp_path / "camp"
    assert main(["eval", "--episodes", "1", "--scenarios", "front", "--duration", "1",
                 "--workers", "1", "--record", "--quiet", "--out", str(out)]) == 0
    files = sorted((out / "episodes").glob("*.mcap"))
    assert len(files) == 1 and files[0].name.startswith("default_front_seed")
    rec = json.loads((out / "episodes.jsonl").read_text().splitlines()[0])
    run = read_run(files[0])
    assert run.metrics["seed"] == rec["seed"] == int(files[0].stem.split("seed")[1])
    assert {k: v for k, v in run.metrics.items() if k not in SKIP} == \
        {k: v for k, v in rec["metrics"].items() if k not in SKIP}
    counts = {}
    for _, topic, _, _ in _messages(files[0]):
        counts[topic] = counts.get(topic, 0) + 1
    assert counts["/odom"] == 11 and counts["/scan"] == 6


def test_foxglove_layout_names_only_recorded_topics_and_its_own_panels():
    from pathlib import Path

    layout = json.loads((Path(__file__).resolve().parents[1] / "examples"
                         / "foxglove_layout.json").read_text())
    panels = layout["configById"]

    def leaves(node):
        return [node] if isinstance(node, str) else leaves(node["first"]) + \
            leaves(node["second"])

    assert sorted(leaves(layout["layout"])) == sorted(panels)
    three_d = panels["3D!mppidock"]
    assert set(three_d["topics"]) <= set(TOPICS) and three_d["followTf"] == "base_link"
    paths = [p["value"] for k, v in panels.items() if k.startswith("Plot!") for p in v["paths"]]
    assert paths and all(p.split(".")[0] in TOPICS for p in paths)
    assert "/odom.twist.twist.linear.x" in paths and "/cmd/thrusters.data[3]" in paths
