"""Shape checks against the berth's known size (docs/perception.md, "A wall of the U ends
at its corners"): a U of another size is not the berth."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from _perception_helpers import nominal, view

from mppidock.config import DockConfig
from mppidock.perception import PerceptionConfig, detect_dock, shape
from mppidock.perception.detector import prepare_scan
from mppidock.perception.lines import extract_lines
from mppidock.perception.runon import max_missing_run, unbroken

BERTH = DockConfig(x=30.0, y=-12.0, yaw=0.9)  # the nominal 4 x 4 m berth
OFF = PerceptionConfig(runon_min=1.0e6)  # the rule disabled


@pytest.mark.parametrize("width, depth, local", [
    (7.0, 4.0, (23.1, 30.4)),  # 7 m wide, from behind the port side: side + back wall
    (7.0, 4.0, (9.5, -18.3)),  # from behind the starboard side
    (4.0, 8.0, (10.1, 3.8)),  # 8 m deep, from behind: back wall + a side wall's outside
    (4.0, 8.0, (18.8, 17.8)),
])
def test_a_u_of_another_size_is_not_the_berth(width, depth, local):
    """Each of these views shows a wall of the nominal 4 m length beside a wall that runs
    on, unbroken, past where the nominal U's corner would be: without the rule a single
    wall reading of the nominal U on part of it is reported."""
    other = dataclasses.replace(BERTH, width=width, depth=depth)
    scan = view(other, local, seed=3)
    assert detect_dock(scan, nominal(BERTH), OFF).status != "none"
    assert detect_dock(scan, nominal(BERTH)).status == "none"


@pytest.mark.parametrize("local", [(23.1, 30.4), (9.5, -18.3), (10.1, 3.8), (-12.0, 3.0)])
def test_the_berth_itself_is_still_found_from_those_views(local):
    est = detect_dock(view(BERTH, local, seed=3), nominal(BERTH))
    assert est.status != "none"
    assert float(np.hypot(*(est.center - BERTH.pose[:2]))) < 0.5


def _long_line(scan):
    ctx = prepare_scan(scan, PerceptionConfig())
    lines = extract_lines(ctx.pts.world, ctx.pts.origin, ctx.config, np.random.default_rng(0))
    return ctx, max(lines, key=lambda ln: ln.length)


def test_a_wall_seen_whole_is_unbroken_and_a_run_of_missing_returns_breaks_it():
    wide = dataclasses.replace(BERTH, width=7.0)
    ctx, ln = _long_line(view(wide, (23.1, 30.4), seed=1))  # back wall, seen whole
    assert ln.length > 6.5
    assert unbroken(ctx.pts, ln, ctx.config, ctx.dropout)
    # the same wall with every 40th beam on it lost: 1 beam in a row is allowed ...
    world = ctx.pts
    on = world.beam[np.abs(world.world @ ln.normal - ln.offset) < 0.25]
    r = world.ranges.copy()
    r[on[::40]] = np.inf
    assert unbroken(dataclasses.replace(world, ranges=r), ln, ctx.config, 0.0)
    # ... a gap of 5 beams in a row is not, unless the scan's dropout explains it
    r[on[len(on) // 2:len(on) // 2 + 5]] = np.inf
    assert not unbroken(dataclasses.replace(world, ranges=r), ln, ctx.config, 0.0)
    assert unbroken(dataclasses.replace(world, ranges=r), ln, ctx.config, 0.3)


def test_missing_runs_allowed_follow_the_dropout():
    assert max_missing_run(0.0) == 2
    assert max_missing_run(0.3) == 6
    assert max_missing_run(0.5) == 10


THROUGH_OFF = PerceptionConfig(wall_through_min=10 ** 6)  # the see-through rule disabled


@pytest.mark.parametrize("local", [(6.5, 11.1), (3.3, -3.5), (3.3, 2.2), (7.1, 15.9)])
def test_a_narrower_u_seen_by_its_corner_is_not_the_berth(local, monkeypatch):
    """A U 2.5 m wide seen from behind one side shows a corner of a 4 m side wall and its
    2.5 m back wall: the nominal U's L on that corner has a back wall 1.5 m longer than the
    real one, and the beams past the real wall's end see open water through it (its free
    end is short of the model's too: perception/shape.py, switched off here as well)."""
    narrow = dataclasses.replace(BERTH, width=2.5)
    scan = view(narrow, local, seed=5)
    with monkeypatch.context() as m:
        m.setattr(shape, "END_SHORTFALL_M", 1.0e6)
        assert detect_dock(scan, nominal(BERTH), THROUGH_OFF).status != "none"
    assert detect_dock(scan, nominal(BERTH)).status == "none"
    est = detect_dock(view(BERTH, local, seed=5), nominal(BERTH))  # the berth itself
    assert est.status != "none"
    assert float(np.hypot(*(est.center - BERTH.pose[:2]))) < 0.5
