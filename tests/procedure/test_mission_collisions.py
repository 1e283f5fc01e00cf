"""Regression tests of the mission campaign's collisions (docs/procedure.md, "Mission
campaigns"): each test fails without the fix of its cause."""

from __future__ import annotations

import numpy as np

from mppidock.config import AvoidConfig, Config, DockConfig, LidarConfig, VesselParams
from mppidock.control.obstacles import ObstacleMap
from mppidock.procedure.controller import MAP_RECENTER_M, ProcedureController
from mppidock.sim.simulator import Simulator
from mppidock.world.geometry import Box, Circle, World


def _scans(world, pose, n, seed=0):
    sim = Simulator(world, VesselParams(), LidarConfig(), seed)
    first = sim.reset(pose).scan
    return [first] + [sim._scan() for _ in range(n - 1)]


def test_recenter_keeps_the_evidence_where_it_was():
    pile = Circle(6.0, 2.0, 0.4)
    world = World(dock=DockConfig(), obstacles=(pile,))
    omap = ObstacleMap(AvoidConfig(), DockConfig())
    for s in _scans(world, (0.0, 2.0, 0.0), 3):
        omap.update(s, None)
    before = omap.cells[np.hypot(omap.cells[:, 0] - 6.0, omap.cells[:, 1] - 2.0) < 1.0]
    assert len(before)
    v = omap.version
    assert omap.recenter(13.3, -7.9) and omap.version > v
    assert abs(omap.x0 + omap.config.half_extent - 13.3) <= omap.config.cell / 2
    after = omap.cells[np.hypot(omap.cells[:, 0] - 6.0, omap.cells[:, 1] - 2.0) < 1.0]
    assert sorted(map(tuple, np.round(after, 6))) == sorted(map(tuple, np.round(before, 6)))
    probe = np.array([[6.0 - 1.2, 2.0]])
    assert omap.field.lookup(probe)[0] < 1.0
    assert not omap.recenter(13.3, -7.9)  # already there


def test_the_procedure_map_follows_the_vessel_to_a_far_berth():
    # Campaign episodes 8, 9, 14 and 15 (mission --random 30 --seed 0): the LiDAR map's
    # grid (45 m half size about the first scan) did not reach a berth ~45 m from the start,
    # its walls were never obstacles and the vessel drove into them on its way to a staging
    # pose. The procedure's map now moves with the vessel.
    cfg = Config()
    wall = Box(50.0, 0.0, 0.0, 0.2, 6.0)  # 50 m from the start: off the first grid
    world = World(dock=DockConfig(x=-20.0, y=-20.0), obstacles=(wall,))
    ctrl = ProcedureController(cfg.vessel, cfg.mppi, cfg.cost, cfg.dock,
                               np.random.default_rng(0), avoid=AvoidConfig())
    ctrl.set_goal((60.0, 0.0, 0.0))
    for s in _scans(world, (0.0, 0.0, 0.0), 1):
        ctrl.observe(s, None)
    assert MAP_RECENTER_M < 44.0
    for s in _scans(world, (44.0, 0.0, 0.0), 3, seed=1):
        ctrl.observe(s, None)
    cells = ctrl.map.cells
    near = cells[(np.abs(cells[:, 0] - 50.0) < 0.5) & (np.abs(cells[:, 1]) < 3.0)]
    assert len(near) > 5, "the wall 6 m ahead of the vessel is not in its map"
    d = ctrl.map.field.lookup(np.array([[48.5, 0.0]]))[0]
    assert d < 2.0
