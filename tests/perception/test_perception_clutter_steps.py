"""Moored boats flush with the berth's walls (docs/perception.md, "A wall continued by a
surface beside it", "A short wall refit on its second wall"): views of the benchmark's
`clutter` misses, rebuilt with the project's LiDAR."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from _perception_helpers import angle_error, nominal, view

from mppidock.config import DockConfig
from mppidock.perception import PerceptionConfig, detect_dock, linejoin
from mppidock.perception.shortwall import _on_two_walls
from mppidock.perception.ufit import Hypothesis
from mppidock.world.geometry import Box, compose

DOCK = DockConfig(x=10.0, y=-5.0, yaw=0.4)


def _boxes(*local) -> list[Box]:
    """Boxes given in the dock frame as (x, y, yaw, length, width)."""
    out = []
    for x, y, yaw, length, width in local:
        p = compose(DOCK.pose, (x, y, yaw))
        out.append(Box(float(p[0]), float(p[1]), float(p[2]), length, width))
    return out


def _found(est) -> bool:
    return est.status != "none" and float(np.hypot(*(est.center - DOCK.pose[:2]))) < 0.5


# benchmark `clutter` case 200: two boats beside the port side wall, their ends flush with
# the back wall's line: the back wall and their faces make one line 6.7 m long (a "quay")
BESIDE = _boxes((0.283, 2.932, math.pi, 2.844, 1.071), (1.146, 4.087, math.pi, 1.411, 0.846))
# case 256: a boat's end face flush with the back wall, seen from behind the port corner
FLUSH = _boxes((0.257, 2.831, math.pi, 2.37, 0.846), (-2.739, 3.858, -math.pi / 2, 2.717, 0.903),
               (-1.713, 4.46, math.pi, 2.268, 0.954), (1.705, 2.803, math.pi, 1.11, 0.739))


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_a_back_wall_run_on_into_flush_boats_is_no_structure(seed, monkeypatch):
    scan = view(DOCK, (5.827, 9.331), seed=seed, obstacles=BESIDE, heading=-2.973)
    assert _found(detect_dock(scan, nominal(DOCK)))
    monkeypatch.setattr(linejoin, "STEP_F", math.inf)  # the rule off
    assert detect_dock(scan, nominal(DOCK)).status == "none"


@pytest.mark.parametrize("seed", [0, 3])
def test_a_back_wall_run_on_into_a_flush_boat_is_cut_at_the_step(seed, monkeypatch):
    scan = view(DOCK, (3.203, 3.022), seed=seed, obstacles=FLUSH, heading=-2.677)
    assert _found(detect_dock(scan, nominal(DOCK)))
    monkeypatch.setattr(linejoin, "STEP_F", math.inf)
    assert detect_dock(scan, nominal(DOCK)).status == "none"


def test_a_short_wall_reading_is_refit_on_its_second_wall():
    """A berth seen from afar past a boat (benchmark `clutter` case 202): 1.7 m of the
    starboard wall's outer face and 0.8 m of the port wall's inner face. A reading from the
    short line tilted 5 deg is fitted again on both walls' returns."""
    rng = np.random.default_rng(0)
    dock = DockConfig(x=0.0, y=0.0, yaw=0.0)
    starboard = np.column_stack([np.arange(0.4, 2.1, 0.04), np.full(43, -2.05)])
    port = np.column_stack([np.arange(-2.0, -1.2, 0.04), np.full(20, 1.95)])
    world = np.vstack([starboard, port]) + rng.normal(0.0, 0.03, (63, 2))
    pts = SimpleNamespace(world=world, origin=np.array([-5.47, -18.25]))
    tilt = math.radians(5.0)
    h = Hypothesis(center=np.array([-0.06, -0.14]), theta=tilt, roles=((0, "side_starboard"),),
                   kind="side", covariance=np.zeros((3, 3)))
    two, lines, thins = _on_two_walls(h, pts, dock, PerceptionConfig(), 0.05)
    # the pose from both walls; the reading is still its own wall's (ranked as before)
    assert two.kind == "side" and two.roles == ((0, "side_starboard"),)
    assert angle_error(two.theta, 0.0) < math.radians(1.0)
    assert abs(two.center[1]) < 0.05  # across the axis; along it the pair keeps h's place
    assert len(lines) == 1 and thins == [1]
    assert abs(float(lines[0].normal @ np.array([0.0, -2.0])) - lines[0].offset) < 0.03
    # no second wall with returns on it: nothing to fit on
    alone = SimpleNamespace(world=world[:43], origin=pts.origin)
    assert _on_two_walls(h, alone, dock, PerceptionConfig(), 0.05) is None
