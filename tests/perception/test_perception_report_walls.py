"""``PerceptionConfig.report_min_walls``: readings fitted to fewer walls of the U are not
reported unless they confirm the caller's pose (docs/perception.md, "Single-wall readings")."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from _perception_helpers import nominal, view

from mppidock.config import DockConfig
from mppidock.perception import DockPerception, PerceptionConfig, detect_dock

BERTH = DockConfig(x=30.0, y=-12.0, yaw=0.9)
U25 = dataclasses.replace(BERTH, width=2.5)  # a U 2.5 m wide, 4 m deep (issue 11)
TWO = PerceptionConfig(report_min_walls=2)
BEHIND = (10.0, 0.0)  # dock frame: behind the back wall, the side walls hidden by it


def test_the_option_is_validated():
    assert PerceptionConfig().report_min_walls == 1
    for bad in (0, 4, 1.5, True):
        with pytest.raises(ValueError, match="report_min_walls"):
            PerceptionConfig(report_min_walls=bad)


def test_a_single_wall_view_is_read_from_one_wall_by_default():
    est = detect_dock(view(BERTH, BEHIND, seed=2), nominal(BERTH))
    assert est.status == "partial"
    assert len(est.wall_labels) == 1


def test_with_two_walls_required_a_single_wall_view_gives_none():
    assert detect_dock(view(BERTH, BEHIND, seed=2), nominal(BERTH), TWO).status == "none"


@pytest.mark.parametrize("local", [(0.0, 10.0), (-1.0, 9.0)])
def test_a_wrong_size_u_seen_from_beside_gives_none(local):
    """The 2.5 m U's 4 m side wall seen from outside: one wall of the berth's length, read
    as the berth (its back wall seen from behind) by default."""
    scan = view(U25, local, seed=3)
    assert detect_dock(scan, nominal(BERTH)).status == "partial"
    assert detect_dock(scan, nominal(BERTH), TWO).status == "none"


def test_a_single_wall_reading_that_confirms_the_held_pose_is_reported():
    scan = view(BERTH, BEHIND, seed=2)
    ref = detect_dock(scan, nominal(BERTH))
    readings = [(ref.center, ref.theta)] + list(ref.hypotheses)
    for c, th in readings:
        prefer = (float(c[0]), float(c[1]), float(th))
        est = detect_dock(scan, nominal(BERTH), TWO, prefer=prefer)
        assert est.status == "partial"  # as without the option, the held reading first
        assert np.allclose(est.center, c) and abs(est.theta - th) < 1e-9
        assert len(est.hypotheses) == len(ref.hypotheses)
    far = (float(ref.center[0]) + 5.0, float(ref.center[1]), float(ref.theta))
    assert detect_dock(scan, nominal(BERTH), TWO, prefer=far).status == "none"


@pytest.mark.parametrize("local", [(-10.0, 3.0), (-6.0, -8.0), (4.0, 9.0)])
def test_views_of_two_or_three_walls_are_read_as_before(local):
    scan = view(BERTH, local, seed=1)
    a = detect_dock(scan, nominal(BERTH))
    b = detect_dock(scan, nominal(BERTH), TWO)
    assert len(a.wall_labels) >= 2
    assert b.status == a.status
    assert np.allclose(b.center, a.center) and b.theta == a.theta
    assert float(np.hypot(*(b.center - BERTH.pose[:2]))) < 0.5


def test_the_tracker_starts_on_two_walls_and_keeps_the_track_on_single_wall_views():
    per = DockPerception(nominal(BERTH), TWO)
    assert per.update(view(BERTH, BEHIND, seed=0, stamp=0.0)).status == "none"
    est = per.update(view(BERTH, (8.0, 6.0), seed=1, stamp=0.2))  # back + port side wall
    assert est.status == "partial"
    for k, local in enumerate([(10.0, 0.5), (10.0, 1.0), (10.0, -1.0)], start=2):
        est = per.update(view(BERTH, local, seed=k, stamp=0.2 * k))
        assert per.last_measurement.status == "partial"  # the single wall confirms the track
        assert len(per.last_measurement.wall_labels) == 1
        assert not est.stale
        assert float(np.hypot(*(est.center - BERTH.pose[:2]))) < 0.1
