"""Wilson interval, spreads and group summaries of mppidock.evaluation.stats."""

from __future__ import annotations

import math

import pytest
from scipy.stats import binomtest

from mppidock.evaluation.stats import spread, summarize_group, wilson_interval
from mppidock.sim.episode import METRIC_KEYS, OUTCOMES


@pytest.mark.parametrize("k, n", [(0, 1), (1, 1), (0, 10), (10, 10), (3, 7), (1, 20),
                                  (19, 20), (50, 100), (0, 1000), (999, 1000), (17, 60)])
def test_wilson_matches_scipy(k, n):
    ci = binomtest(k, n).proportion_ci(method="wilson")
    lo, hi = wilson_interval(k, n)
    assert lo == pytest.approx(ci.low, abs=1e-12)
    assert hi == pytest.approx(ci.high, abs=1e-12)
    assert 0.0 <= lo <= k / n <= hi <= 1.0


def test_wilson_edges_are_exact():
    assert wilson_interval(0, 5)[0] == 0.0
    assert wilson_interval(5, 5)[1] == 1.0


@pytest.mark.parametrize("k, n", [(-1, 5), (6, 5), (0, 0)])
def test_wilson_rejects_bad_counts(k, n):
    with pytest.raises(ValueError):
        wilson_interval(k, n)


def test_spread_skips_none_and_nonfinite():
    s = spread([1.0, None, 3.0, float("nan"), 2.0, float("inf")])
    # values 1, 2, 3: median 2; p95 = 2 + 0.9 * (3 - 2) = 2.9 (linear interpolation)
    assert s == {"n": 3, "median": 2.0, "p95": pytest.approx(2.9)}
    assert spread([None]) == {"n": 0, "median": None, "p95": None}


def _rec(outcome, **kw):
    m = {k: None for k in METRIC_KEYS}
    m.update(outcome=outcome, success=outcome == "docked", strict_success=False,
             collided=outcome == "collided")
    m.update(kw)
    return {"metrics": m}


def test_group_counts_errors_as_failures():
    recs = [_rec("docked", position_error_m=0.1, docked_at_s=30.0, max_speed_in_zone_mps=0.2,
                 strict_success=True),
            _rec("docked", position_error_m=0.2, docked_at_s=50.0, max_speed_in_zone_mps=0.4),
            _rec("collided", position_error_m=3.0, min_clearance_m=-0.05),
            _rec("timeout", position_error_m=5.0, docked_at_s=None),
            _rec("error", error="RuntimeError: x")]
    g = summarize_group(recs)
    assert g["episodes"] == 5 and g["successes"] == 2 and g["failures"] == 3
    assert g["success_rate"] == pytest.approx(0.4)
    assert g["success_ci95"] == pytest.approx(list(wilson_interval(2, 5)))
    assert g["strict_successes"] == 1 and g["strict_success_rate"] == pytest.approx(0.2)
    assert g["collisions"] == 1 and g["errors"] == 1
    assert g["outcomes"] == {"docked": 2, "collided": 1, "timeout": 1, "error": 1,
                             "aborted": 0}
    assert set(g["outcomes"]) == set(OUTCOMES)
    # position error over the 4 episodes with a value: 0.1 0.2 3 5 -> median (0.2 + 3) / 2
    assert g["position_error_m"]["n"] == 4
    assert g["position_error_m"]["median"] == pytest.approx(1.6)
    assert g["docked_at_s"] == {"n": 2, "median": 40.0, "p95": pytest.approx(49.0)}
    zone = g["max_speed_in_zone_mps"]
    assert zone["n"] == 2 and zone["fraction_le_0.33"] == 0.5
    assert zone["p95"] == pytest.approx(0.39)  # 0.2 + 0.95 * 0.2
    assert "left_berth" not in g  # nobody reported it


def test_group_left_berth_and_empty():
    g = summarize_group([_rec("docked", left_berth=True), _rec("docked", left_berth=False),
                         _rec("timeout")])
    assert g["left_berth"] == {"n": 2, "count": 1}
    empty = summarize_group([])
    assert empty["episodes"] == 0 and empty["success_rate"] is None
    assert empty["success_ci95"] is None and empty["position_error_m"]["median"] is None
    assert not any(isinstance(v, float) and math.isnan(v) for v in empty.values())


def _table(groups_by_config):
    from mppidock.evaluation.report import summary_table

    summary = {"campaign": {"scenarios": ["front"], "configs": list(groups_by_config)},
               "results": {name: {"front": {**summarize_group(recs), "planned": len(recs)}}
                           for name, recs in groups_by_config.items()}}
    lines = summary_table(summary).splitlines()
    head = [c.strip() for c in lines[0].strip("|").split("|")]
    rows = {r[1]: r for r in ([c.strip() for c in ln.strip("|").split("|")]
                              for ln in lines[2:])}
    return head, rows


def test_summary_table_shows_aborted_episodes_when_there_are_any():
    head, rows = _table({"a": [_rec("docked"), _rec("aborted"), _rec("aborted"),
                               _rec("collided"), _rec("timeout")],
                         "b": [_rec("docked"), _rec("docked")]})
    assert head[head.index("timeout") + 1] == "aborted"
    assert all(len(r) == len(head) for r in rows.values())
    col = {k: head.index(k) for k in ("collided", "timeout", "aborted", "error")}
    assert [rows["a"][col[k]] for k in col] == ["1", "1", "2", "0"]
    assert [rows["b"][col[k]] for k in col] == ["0", "0", "0", "0"]
    # without an abort the table keeps its columns
    head, rows = _table({"a": [_rec("docked"), _rec("timeout")]})
    assert "aborted" not in head and len(rows["a"]) == len(head)
