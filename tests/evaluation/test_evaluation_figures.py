"""Campaign figures (summary.png, mppidock report's report.png) checked on the figure objects:
bar heights and error bars, box data, axis ranges, markers, labels; and the report command."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

sys.path.insert(0, str(Path(__file__).parent))
import _evalfakes  # noqa: E402

import mppidock.commands.eval as eval_cmd  # noqa: E402
from mppidock.cli import main  # noqa: E402
from mppidock.config import DockConfig  # noqa: E402
from mppidock.evaluation import figures as F  # noqa: E402
from mppidock.evaluation.compare import compare, comparison_markdown  # noqa: E402
from mppidock.evaluation.stats import summarize_group  # noqa: E402


def _record(config, scenario, i, *, success, t=None, pos=0.05, head=1.0, outcome=None):
    return {"config": config, "scenario": scenario, "index": i, "seed": i,
            "start_dock": [-8.0 - i, 0.5 * i, 0.1],
            "metrics": {"success": success, "strict_success": success and i % 2 == 0,
                        "outcome": outcome or ("docked" if success else "timeout"),
                        "collided": outcome == "collided",
                        "docked_at_s": t if success else None,
                        "position_error_m": pos, "heading_error_deg": head}}


@pytest.fixture
def records():
    a = [_record("A", "front", i, success=True, t=30.0 + i, pos=0.01 * (i + 1),
                 head=0.2 * (i + 1)) for i in range(4)]
    a += [_record("A", "side", i, success=i < 2, t=40.0 + i, pos=0.02, head=0.5)
          for i in range(4)]
    b = [_record("B", "front", i, success=i < 1, t=50.0, pos=2.0, head=40.0,
                 outcome=None if i < 1 else "collided") for i in range(4)]
    return a + b


def _groups(records, families):
    out = {}
    for cfg in sorted({r["config"] for r in records}):
        mine = [r for r in records if r["config"] == cfg]
        out[cfg] = {f: summarize_group([r for r in mine if r["scenario"] == f])
                    for f in families if any(r["scenario"] == f for r in mine)}
    return out


def test_success_bars_are_rates_with_wilson_error_bars_side_by_side(records):
    groups = _groups(records, ["front", "side"])
    fig, ax = plt.subplots()
    F.success_bars(ax, groups, ["front", "side"])
    bars = [p for p in ax.patches]
    heights = sorted(round(b.get_height(), 6) for b in bars)
    # A: front 4/4, side 2/4; B: front 1/4 (B ran no side: no bar)
    assert heights == [25.0, 50.0, 100.0]
    a_front = [b for b in bars if b.get_height() == 100.0][0]
    b_front = [b for b in bars if b.get_height() == 25.0][0]
    assert a_front.get_x() < b_front.get_x() < 0.5  # side by side within "front"
    lo, hi = groups["A"]["side"]["success_ci95"]
    caps = np.concatenate([line.get_ydata() for line in ax.lines])
    assert np.any(np.isclose(caps, 100 * lo)) and np.any(np.isclose(caps, 100 * hi))
    from matplotlib.collections import PathCollection

    scat = [c for c in ax.collections if isinstance(c, PathCollection)]
    # strict: A front 2/4, side 1/4; B front 1/4 (index 0 of B is strict)
    strict = np.concatenate([c.get_offsets()[:, 1] for c in scat])
    assert sorted(np.round(strict, 6)) == [25.0, 25.0, 50.0]
    assert [t.get_text() for t in ax.get_xticklabels()] == ["front", "side"]
    plt.close(fig)


def test_time_boxes_hold_the_successes_docking_times(records):
    by = {c: [r for r in records if r["config"] == c] for c in ("A", "B")}
    fig, ax = plt.subplots()
    F.time_boxes(ax, by, ["front", "side"])
    # one box per (family, label) with successes: A front, B front, A side
    medians = sorted(float(np.mean(m.get_ydata())) for m in ax.lines
                     if m.get_color() == "k" and len(m.get_ydata()) == 2
                     and m.get_ydata()[0] == m.get_ydata()[1])
    assert 31.5 in medians and 40.5 in medians and 50.0 in medians
    plt.close(fig)


def test_error_axes_span_the_data_not_the_limit(records):
    small = [r for r in records if r["config"] == "A"]
    fig, ax = plt.subplots()
    F.error_boxes(ax, {"A": small}, ["front", "side"], "heading_error_deg")
    top = ax.get_ylim()[1]
    assert 0.8 < top < 2.0  # data up to 0.8 deg; the 15 deg limit is off scale ...
    assert "15 deg, off scale" in ax.get_ylabel()  # ... and said so
    plt.close(fig)
    fig, ax = plt.subplots()
    F.error_hist(ax, records, ["front", "side"], "heading_error_deg", "t")
    assert ax.get_xlim()[1] == pytest.approx(40.0 * 1.15)  # B's 40 deg errors are on it
    assert any(np.allclose(line.get_xdata(), 15.0) for line in ax.lines)  # limit dashed
    assert "dashed" in ax.get_xlabel()
    plt.close(fig)
    fig, ax = plt.subplots()
    F.error_boxes(ax, {"A": small}, ["front", "side"], "position_error_m")
    assert ax.get_yscale() == "log"
    plt.close(fig)


def test_starts_are_coloured_by_family_and_marked_by_outcome(records):
    fig, ax = plt.subplots()
    F.starts_map(ax, records, ["front", "side"], DockConfig(), "starts")
    from matplotlib.collections import PathCollection

    scat = [c for c in ax.collections if isinstance(c, PathCollection)]
    front_rgb = matplotlib.colors.to_rgb(F.colour(0))
    fronts = [c for c in scat if np.allclose(c.get_facecolor()[0][:3], front_rgb)]
    assert sum(len(c.get_offsets()) for c in fronts) == 8  # every front start, palette colour 0
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "front (8)" in labels and "side (4)" in labels
    assert "collided (3)" in labels and "docked (7)" in labels and "timeout (2)" in labels
    plt.close(fig)


def _campaign(tmp_path, name, *configs, monkeypatch):
    monkeypatch.setattr(eval_cmd, "EPISODE_FN", _evalfakes.fake_episode)
    out = tmp_path / name
    argv = ["eval", "--scenarios", "front,side", "--episodes", "4", "--workers", "1",
            "--out", str(out), "--quiet"]
    for c in configs:
        argv += ["--config", c]
    assert main(argv) == 0
    return out


def test_report_compares_two_campaigns(tmp_path, monkeypatch, capsys):
    toml = tmp_path / "slow.toml"
    toml.write_text('name = "slow"\n[cost]\nw_back = 0.2\n')
    a = _campaign(tmp_path, "a", "default", monkeypatch=monkeypatch)
    b = _campaign(tmp_path, "b", "default", str(toml), monkeypatch=monkeypatch)
    capsys.readouterr()
    before = {p: p.read_bytes() for d in (a, b) for p in d.iterdir()}
    out = tmp_path / "cmp"
    assert main(["report", str(a), str(b), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert {p: p.read_bytes() for d in (a, b) for p in d.iterdir()} == before  # read only
    # "default" repeats, so it is labelled by folder; "slow" is unique
    assert "| front | a/default |" in text and "| front | b/default |" in text
    assert "| side | slow |" in text
    assert (out / "report.md").read_text().count("| all |") == 3
    assert (out / "report.png").stat().st_size > 0
    cmp = compare([a, b])
    assert list(cmp.groups) == ["a/default", "b/default", "slow"]
    summary_a = json.loads((a / "summary.json").read_text())
    assert cmp.groups["a/default"] == summary_a["results"]["default"]
    # same configuration, same starts, same fake outcomes in both campaigns
    assert cmp.groups["a/default"]["front"]["successes"] == \
        cmp.groups["b/default"]["front"]["successes"]
    assert comparison_markdown(cmp) in (out / "report.md").read_text()


def test_report_bad_input_exits_2_and_writes_nothing(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    for argv, words in ((["report", str(tmp_path / "nope")], "not a folder"),
                        (["report", str(tmp_path / "empty")], "no campaign.json"),
                        (["report"], "DIR")):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and words in err[0], err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["empty"]
