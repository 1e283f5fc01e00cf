"""Shape checks on a wall's seen ends (docs/perception.md, "Shape checks: a wall's seen ends
and its continuation"): perception/shape.py."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from _perception_helpers import nominal, view

from mppidock.config import DockConfig
from mppidock.perception import detect_dock, shape
from mppidock.perception.detector import prepare_scan
from mppidock.world.geometry import Box, compose

BERTH = DockConfig(x=30.0, y=-12.0, yaw=0.9)  # the nominal 4 x 4 m berth

# (width, depth, dock-frame view, the rule that rules it out)
VIEWS = [
    # a U 2.5 m wide: the nominal U reaches 1.5 m past its back wall's free end
    (2.5, 4.0, (-2.9, 17.2), "END_SHORTFALL_M"),
    (2.5, 4.0, (5.4, -23.8), "END_SHORTFALL_M"),
    # a U 8 m deep from behind: its side wall goes on, unbroken, past the nominal open face
    (4.0, 8.0, (19.5, 4.8), "RUN_MIN_RETURNS"),
    (4.0, 8.0, (22.2, -4.0), "RUN_MIN_RETURNS"),
]
OFF = {"END_SHORTFALL_M": 1.0e6, "RUN_MIN_RETURNS": 10 ** 6}  # each rule disabled


@pytest.mark.parametrize("width, depth, local, rule", VIEWS)
def test_a_u_of_another_size_is_ruled_out_by_its_walls_ends(width, depth, local, rule,
                                                              monkeypatch):
    scan = view(dataclasses.replace(BERTH, width=width, depth=depth), local, seed=3)
    assert detect_dock(scan, nominal(BERTH)).status == "none"
    monkeypatch.setattr(shape, rule, OFF[rule])
    assert detect_dock(scan, nominal(BERTH)).status != "none"  # read as the berth without


@pytest.mark.parametrize("local", sorted({v[2] for v in VIEWS}))
def test_the_berth_itself_is_found_from_those_views(local):
    est = detect_dock(view(BERTH, local, seed=3), nominal(BERTH))
    assert est.status != "none"
    assert float(np.hypot(*(est.center - BERTH.pose[:2]))) < 0.5


@pytest.mark.parametrize("local", [(-10.0, 0.0), (-8.0, 5.0), (-12.0, -7.0)])
def test_a_quay_flush_with_the_back_wall_does_not_run_it_on(local):
    """The quay's face lies on the back wall's line beyond the side walls; the side walls
    stand in front of it there, so it is no continuation of the back wall."""
    hd, ht = BERTH.depth / 2, BERTH.wall_thickness / 2
    q = compose(BERTH.pose, (hd + ht + 1.0, 0.0, math.pi / 2))
    quay = Box(float(q[0]), float(q[1]), float(q[2]), 30.0, 2.0)
    est = detect_dock(view(BERTH, local, seed=2, obstacles=(quay,)), nominal(BERTH))
    assert est.status != "none"
    assert float(np.hypot(*(est.center - BERTH.pose[:2]))) < 0.5


def test_nothing_is_checked_where_the_noise_is_unknown_or_too_large(monkeypatch):
    scan = view(dataclasses.replace(BERTH, width=2.5), (-2.9, 17.2), seed=3)
    with monkeypatch.context() as m:
        m.setattr(shape, "END_SHORTFALL_M", 1.0e6)
        est = detect_dock(scan, nominal(BERTH))  # the reading the rule rules out
    assert est.status != "none"
    ctx = prepare_scan(scan)
    args = (est.center, est.theta, ctx.pts, BERTH, ctx.config)
    assert shape.misfit(*args, ctx.noise_sigma)
    assert not shape.misfit(*args, float("nan"))
    assert not shape.misfit(*args, 0.3)  # 3 sigma reaches END_SHORTFALL_M


def test_a_side_wall_going_on_unbroken_past_its_end_runs_on():
    """Synthetic returns along a side wall's line (dock frame) from the back wall's corner
    on past the open face: a continuation of 3 m is a run-on, one behind a gap or one only
    0.5 m long is not."""
    from mppidock.perception.config import PerceptionConfig
    from mppidock.perception.segmentation import ScanPoints

    cfg = PerceptionConfig()
    along = np.concatenate([np.linspace(2.0, -2.0, 40), np.linspace(-2.1, -5.0, 30)])
    n = along.size
    off = np.zeros(n)
    world = np.column_stack([along, off])
    pts = ScanPoints(world=world, vessel=world, beam=np.arange(n), ranges=np.ones(n),
                     origin=np.array([0.0, -10.0]), psi=0.0)
    near = np.ones(n, dtype=bool)
    args = (pts, off, along, near, -2.0, 2.05, 0.3, 0.1, BERTH, cfg)
    assert shape.runs_past(*args)
    short = along > -2.5  # only 0.5 m past the end
    assert not shape.runs_past(pts, off, along, short, -2.0, 2.05, 0.3, 0.1, BERTH, cfg)
    gap = (along > -2.0) | (along < -3.2)  # 1.2 m gap after the end
    assert not shape.runs_past(pts, off, along, gap, -2.0, 2.05, 0.3, 0.1, BERTH, cfg)
