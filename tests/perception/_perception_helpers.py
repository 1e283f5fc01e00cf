"""Shared helpers for the perception tests: scans of known docks from known viewpoints."""

from __future__ import annotations

import math

import numpy as np

from mppidock.config import DockConfig, LidarConfig
from mppidock.sensors.lidar import Lidar, Scan
from mppidock.world.geometry import World, compose


def angle_error(a: float, b: float) -> float:
    """``|a - b|`` wrapped to ``[0, pi]`` [rad]."""
    return abs((a - b + math.pi) % (2.0 * math.pi) - math.pi)


def view(dock: DockConfig, local, sigma: float = 0.1, seed: int = 0, obstacles=(),
         stamp: float = 0.0, heading: float = 0.3) -> Scan:
    """A scan of ``dock`` taken from dock-frame position ``local = (x, y)``."""
    world = World(dock=dock, obstacles=tuple(obstacles))
    lidar = Lidar(world, LidarConfig(noise_sigma=sigma))
    pose = compose(dock.pose, (float(local[0]), float(local[1]), heading))
    return lidar.scan(pose, stamp, np.random.default_rng(seed))


def nominal(dock: DockConfig) -> DockConfig:
    """``dock``'s dimensions with a wrong pose: perception may read only the dimensions."""
    return DockConfig(x=-123.0, y=456.0, yaw=-2.0, width=dock.width, depth=dock.depth,
                      wall_thickness=dock.wall_thickness, entry_offset=dock.entry_offset)


def empty_scan(stamp: float = 0.0, pose=(0.0, 0.0, 0.0), n: int = 3600) -> Scan:
    """All beams without a return."""
    angles = -math.pi + np.arange(n) * (2 * math.pi / n)
    return Scan(ranges=np.full(n, np.inf), angles=angles, pose=np.asarray(pose, float),
                stamp=stamp, max_range=50.0)
