"""The procedure's state machines on synthetic inputs (no simulator): each transition, each
retry trigger and each error code."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from mppidock.procedure import codes
from mppidock.procedure.database import parse_docks
from mppidock.procedure.tasks import (
    DockingParams,
    DockingTask,
    StationKeepingTask,
    UndockingTask,
    vrx_score,
)

DB = parse_docks({"docks": [{"id": "A", "pose": [10.0, -5.0, 0.0]}]})
BERTH = DB.get("A")


def est(x, y, theta, status="full"):
    return SimpleNamespace(status=status, center=np.array([x, y]), theta=theta)


NONE = SimpleNamespace(status="none", center=np.array([np.nan, np.nan]), theta=np.nan)
STAGING = BERTH.staging_pose()  # (4, -5, 0)


def at(x, y, psi=0.0, u=0.0):
    return np.array([x, y, psi, u, 0.0, 0.0])


def states(task):
    return [e.state for e in task.events]


def to_approach(task, t=0.0):
    task.update(t, at(0.0, -5.0, u=0.5), NONE)  # far: stage
    task.update(t + 1, at(*STAGING[:2]), NONE)  # staged: detect
    task.update(t + 2, at(*STAGING[:2]), est(10.05, -5.0, 0.01))  # agrees: approach
    return t + 2


def test_stage_detect_approach_hold_docked():
    task = DockingTask(BERTH)
    goal = task.update(0.0, at(0.0, -5.0, u=0.5), NONE)
    assert task.state == "stage" and goal.mode == "pose"
    np.testing.assert_allclose(goal.pose, [4.0, -5.0, 0.0])
    t = to_approach(task)
    assert task.state == "approach"
    goal = task.update(t + 1, at(8.0, -5.0), est(10.05, -5.0, 0.01))
    assert goal.mode == "dock" and goal.pose[0] == pytest.approx(10.05)
    task.update(t + 2, at(10.0, -5.0), est(10.05, -5.0, 0.01))
    assert task.state == "hold"
    task.update(t + 8, at(10.0, -5.0), est(10.05, -5.0, 0.01))
    assert task.state == "hold"
    task.update(t + 12.1, at(10.0, -5.0), est(10.05, -5.0, 0.01))
    assert task.state == "docked" and task.success and task.error_code == codes.NONE
    assert states(task) == ["stage", "detect", "approach", "hold", "docked"]


def test_leaving_the_tolerance_during_hold_goes_back_to_approach():
    task = DockingTask(BERTH)
    t = to_approach(task)
    task.update(t + 1, at(10.0, -5.0), est(10.0, -5.0, 0.0))
    task.update(t + 2, at(10.5, -5.0), est(10.0, -5.0, 0.0))
    assert states(task)[-2:] == ["hold", "approach"]


def test_no_berth_in_view_fails_904_after_the_perception_timeout():
    task = DockingTask(BERTH)
    task.update(0.0, at(*STAGING[:2]), NONE)
    assert task.state == "detect"
    task.update(4.9, at(*STAGING[:2]), NONE)
    assert task.state == "detect"
    task.update(5.1, at(*STAGING[:2]), NONE)
    assert task.state == "failed" and task.error_code == codes.FAILED_TO_DETECT_DOCK


def test_a_berth_away_from_its_database_pose_is_not_accepted():
    task = DockingTask(BERTH)
    task.update(0.0, at(*STAGING[:2]), est(11.5, -5.0, 0.0))  # 1.5 m off
    task.update(5.1, at(*STAGING[:2]), est(11.5, -5.0, 0.0))
    assert task.error_code == 904 and "1.50 m" in task.events[-1].reason


def test_staging_not_reached_fails_903():
    task = DockingTask(BERTH, DockingParams(max_staging_time=10.0))
    task.update(0.0, at(-20.0, -5.0), NONE)
    task.update(10.5, at(-15.0, -5.0), NONE)
    assert task.error_code == codes.FAILED_TO_STAGE


@pytest.mark.parametrize("case, x, estimate, words", [
    ("jump", at(8.0, -5.0), est(10.0, -4.0, 0.0), "jumped 1.00 m"),
    ("clearance", at(10.0, -3.3), est(10.0, -5.0, 0.0), "clearance"),
    ("funnel-lateral", at(6.5, -3.4), est(10.0, -5.0, 0.0), "off the berth axis"),
    ("funnel-heading", at(7.0, -5.0, psi=1.2), est(10.0, -5.0, 0.0), "heading"),
])
def test_each_retry_trigger_sends_the_vessel_back_to_staging(case, x, estimate, words):
    task = DockingTask(BERTH)
    t = to_approach(task)
    goal = task.update(t + 1, x, estimate)
    assert task.state == "retry" and task.num_retries == 1, case
    assert words in task.events[-1].reason
    assert goal.mode == "pose"
    np.testing.assert_allclose(goal.pose, STAGING)


def test_far_from_the_berth_the_funnel_does_not_apply():
    task = DockingTask(BERTH)
    t = to_approach(task)
    task.update(t + 1, at(4.0, -3.0, psi=0.9), est(10.0, -5.0, 0.0))  # 6 m out, off axis
    assert task.state == "approach"


def test_approach_timeout_retries_and_retries_run_out_with_905():
    task = DockingTask(BERTH, DockingParams(max_retries=2, dock_approach_timeout=30.0))
    t = 0.0
    for _ in range(3):
        t = to_approach(task, t)
        task.update(t + 29.0, at(7.0, -5.0), est(10.0, -5.0, 0.0))
        assert task.state == "approach"
        task.update(t + 30.5, at(7.0, -5.0), est(10.0, -5.0, 0.0))
        t += 31.0
    assert task.state == "failed" and task.error_code == codes.FAILED_TO_CONTROL
    assert task.num_retries == 3
    assert states(task).count("retry") == 2
    assert "no retries left" in task.events[-1].reason


def test_retry_reaches_staging_then_detects_again():
    task = DockingTask(BERTH)
    t = to_approach(task)
    task.update(t + 1, at(8.0, -5.0), est(10.0, -4.0, 0.0))  # jump: retry
    task.update(t + 2, at(6.0, -5.0), est(10.0, -5.0, 0.0))
    assert task.state == "retry"
    task.update(t + 10, at(*STAGING[:2]), est(10.0, -5.0, 0.0))
    assert states(task)[-3:] == ["retry", "detect", "approach"]


def test_events_carry_time_state_reason_and_code():
    task = DockingTask(BERTH)
    task.update(0.0, at(*STAGING[:2]), NONE)
    task.update(6.0, at(*STAGING[:2]), NONE)
    d = task.events[-1].to_dict()
    assert d["t"] == 6.0 and d["state"] == "failed" and d["error_code"] == 904
    assert d["error_name"] == "FAILED_TO_DETECT_DOCK" and d["task"] == "dock"


def test_undocking_ends_at_the_staging_pose_within_its_tolerances():
    task = UndockingTask(BERTH)
    goal = task.update(0.0, at(10.0, -5.0), None)
    np.testing.assert_allclose(goal.pose, STAGING)
    task.update(5.0, at(4.3, -5.0), None)  # 0.3 m short: not yet
    assert task.state == "undock"
    task.update(6.0, at(4.1, -5.05, psi=0.05), None)
    assert task.state == "undocked" and task.success
    task2 = UndockingTask(BERTH)
    task2.update(0.0, at(10.0, -5.0), None)
    task2.update(61.0, at(8.0, -5.0), None)
    assert task2.error_code == codes.FAILED_TO_CONTROL


def test_station_keeping_scores_with_the_vrx_formula():
    task = StationKeepingTask(None, duration=2.0)
    task.update(0.0, at(1.0, 2.0, psi=0.3), None)
    task.update(1.0, at(2.0, 2.0, psi=0.5), None)  # d = 1, dpsi = 0.2
    task.update(2.0, at(1.0, 2.0, psi=0.3), None)
    assert task.state == "kept"
    s = task.scores()
    assert s["vrx_score"] == pytest.approx((0 + (1 + 0.75 * 0.2) + 0) / 3)
    assert s["mean_position_error_m"] == pytest.approx(1 / 3)
    assert float(vrx_score(2.0, -0.4)) == pytest.approx(2 + 0.5625 * 0.4)
    assert s["mean_heading_error_deg"] == pytest.approx(math.degrees(0.2 / 3))


def test_904_names_the_berth_seen_elsewhere():
    task = DockingTask(BERTH)
    elsewhere = SimpleNamespace(status="none", center=np.array([np.nan, np.nan]), theta=np.nan,
                                berths=((np.array([10.0, -2.0]), 0.0),))
    task.update(0.0, at(*STAGING[:2]), elsewhere)
    task.update(5.5, at(*STAGING[:2]), elsewhere)
    assert task.error_code == 904
    assert "nearest berth in view is 3.00 m from it" in task.events[-1].reason
