"""A U of another width seen from inside (docs/perception.md, "Seventh round: a U of another
width seen from inside"): perception/wrongu.py."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from _perception_helpers import nominal, view

from mppidock.config import DockConfig
from mppidock.perception import detect_dock, wrongu
from mppidock.world.geometry import compose, dock_walls

BERTH = DockConfig(x=30.0, y=-12.0, yaw=0.9)  # the nominal 4 x 4 m berth
U7 = dataclasses.replace(BERTH, width=7.0)  # a U 7 m wide, 4 m deep

# dock-frame views of the U 7 m wide that were read as the berth (the benchmark's
# no_dock_shapes cases 21, 30, 214 and 332, 400 cases): from in front and beside (its back
# wall seen partly, the rest behind a side wall), from 33 m, from inside
VIEWS = [(-8.47, 7.38), (-5.55, 6.38), (-28.17, 17.92), (-0.89, -2.99)]


@pytest.mark.parametrize("local", VIEWS)
def test_a_u_7_m_wide_seen_from_inside_is_not_the_berth(local, monkeypatch):
    scan = view(U7, local, seed=1)
    assert detect_dock(scan, nominal(BERTH)).status == "none"
    monkeypatch.setattr(wrongu, "WIDTH_OFF_M", 1.0e6)  # the rule off
    est = detect_dock(scan, nominal(BERTH))
    assert est.status == "partial"  # one of its walls read as the berth seen from behind


@pytest.mark.parametrize("local", VIEWS)
def test_the_berth_itself_is_found_from_those_views(local):
    est = detect_dock(view(BERTH, local, seed=1), nominal(BERTH))
    assert est.status != "none"
    assert float(np.hypot(*(est.center - BERTH.pose[:2]))) < 0.5


def test_two_berths_side_by_side_are_no_wide_u():
    """Two berths 12 m apart, seen from in front of the farther one with its near side wall
    end-on: the farther berth's back wall and the nearer berth's side wall do not make a U
    (the back wall ends in view, not behind the nearer berth's wall), so both readings
    stay (the benchmark's two_berths case 144)."""
    o = compose(BERTH.pose, (0.0, 12.0, 0.0))
    other = dataclasses.replace(BERTH, x=float(o[0]), y=float(o[1]))
    scan = view(BERTH, (-10.32, 10.09), seed=1, obstacles=tuple(dock_walls(other)))
    est = detect_dock(scan, nominal(BERTH))
    centers = [est.center] + [c for c, _ in est.hypotheses]
    for berth in (BERTH, other):
        assert min(float(np.hypot(*(c - berth.pose[:2]))) for c in centers) < 0.5
