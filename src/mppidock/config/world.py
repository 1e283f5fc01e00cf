"""The berth's dimensions and pose, and the obstacles besides it.

Part of :mod:`mppidock.config` (import from there)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mppidock import bounds
from mppidock.config.checks import _check_finite, _check_positive


def u_circumradius(width: float, depth: float, wall_thickness: float) -> float:
    """[m] the circumradius of a U of ``width`` x ``depth`` [m] (wall center lines) and walls
    ``wall_thickness`` [m] thick, about its center: to the outer wall corners."""
    t = wall_thickness
    return math.hypot(depth / 2 + t, width / 2 + t)


@dataclass(frozen=True)
class DockConfig:
    """U-shaped berth (paper "Physical Environment"; mppidock's default berth, dock frame:
    origin at the dock center, +x into the berth toward the back wall, open face at -x)."""

    x: float = 10.0  # m, world frame (paper)
    y: float = -5.0  # m, world frame (paper)
    yaw: float = 0.0  # rad, world frame
    width: float = 4.0  # m, between side-wall center lines (paper "Dock width")
    depth: float = 4.0  # m, open face to back-wall center line (ref code dockbay.urdf)
    wall_thickness: float = 0.1  # m (paper)
    entry_offset: float = 2.0  # m, entry point out from the center through the open face (paper)
    safety_zone: float = 3.5  # m, safety clearance zone radius from the center (paper)

    def __post_init__(self) -> None:
        for name in ("x", "y", "yaw"):
            _check_finite(name, getattr(self, name))
        if max(abs(self.x), abs(self.y)) > bounds.POSE_LIMIT_M:
            raise ValueError(f"x, y ({self.x:g}, {self.y:g}) must be at most "
                             f"{bounds.POSE_LIMIT_M:g} m from the origin in each")
        if abs(self.yaw) > bounds.YAW_LIMIT_RAD:
            raise ValueError(f"yaw must be within +-{bounds.YAW_LIMIT_RAD:.4g} rad (four "
                             f"turns), got {self.yaw!r}")
        for name in ("width", "depth", "wall_thickness", "safety_zone"):
            _check_positive(name, getattr(self, name))
        _check_positive("entry_offset", self.entry_offset, allow_zero=True)
        if self.wall_thickness >= self.width / 2:
            raise ValueError(
                f"wall_thickness ({self.wall_thickness}) must be below half the width "
                f"({self.width / 2})"
            )

    @property
    def pose(self) -> np.ndarray:
        """``(3,)`` world pose ``[x, y, yaw]`` of the dock center."""
        return np.array([self.x, self.y, self.yaw])

    @property
    def circumradius(self) -> float:
        """[m] the U's circumradius about its center (to the outer wall corners)."""
        return u_circumradius(self.width, self.depth, self.wall_thickness)


@dataclass(frozen=True)
class WorldConfig:
    """Obstacles besides the berth (world frame), as TOML ``[[world.obstacles]]`` tables:
    ``shape = "box"`` with ``x, y, yaw, length, width``; ``"circle"`` with ``x, y, radius``;
    ``"polygon"`` with ``vertices = [[x, y], ...]`` (convex, >= 3); an optional ``name``
    (docs/model.md, "Obstacles"). Stored as canonical tables (numbers as floats)."""

    obstacles: tuple = ()  # of dicts, see mppidock.world.obstacles

    def __post_init__(self) -> None:
        from mppidock.world.obstacles import obstacle_to_table, obstacles_from_tables

        tables = tuple(obstacle_to_table(ob) for ob in obstacles_from_tables(self.obstacles))
        object.__setattr__(self, "obstacles", tables)

    def shapes(self) -> tuple:
        """The obstacles as :mod:`mppidock.world.geometry` shapes (Box, Circle, Polygon)."""
        from mppidock.world.obstacles import obstacles_from_tables

        return obstacles_from_tables(self.obstacles)
