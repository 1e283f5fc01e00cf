"""World description: the U-shaped berth and optional extra obstacles (boxes, circles,
convex polygons).

All geometry is 2D, in metres and radians. A box is a rectangle given by its center, yaw and
full length (along its own x) and width (along its own y); a polygon is a convex polygon given
by its vertices (stored counter-clockwise). The dock is described in its own
frame (origin at the dock center, +x into the berth toward the back wall, open face at -x) and
placed in the world at ``DockConfig.pose``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from mppidock.config import DockConfig
from mppidock.world.frames import (  # noqa: F401  (re-exported: geometry's public names)
    compose,
    entry_point_xy,
    inverse_transform_points,
    relative,
    rotation,
    transform_points,
    transform_segments,
    wrap_angle,
)


def _finite(name: str, *values: float) -> None:
    for v in values:
        if not math.isfinite(v):
            raise ValueError(f"{name} must be finite, got {v!r}")


@dataclass(frozen=True)
class Box:
    """Rectangle obstacle: center ``(x, y)`` [m], ``yaw`` [rad], ``length`` x ``width`` [m]."""

    x: float
    y: float
    yaw: float
    length: float
    width: float
    name: str = "box"

    def __post_init__(self) -> None:
        _finite(f"{self.name} pose", self.x, self.y, self.yaw)
        for dim in ("length", "width"):
            v = getattr(self, dim)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{self.name} {dim} must be a finite number > 0, got {v!r}")

    def corners(self) -> np.ndarray:
        """``(4, 2)`` corners, counter-clockwise."""
        hl, hw = self.length / 2, self.width / 2
        local = np.array([[hl, hw], [-hl, hw], [-hl, -hw], [hl, -hw]])
        return transform_points(local, (self.x, self.y, self.yaw))

    def edges(self) -> np.ndarray:
        """``(4, 4)`` edges ``[x0, y0, x1, y1]``."""
        c = self.corners()
        return np.hstack([c, np.roll(c, -1, axis=0)])


@dataclass(frozen=True)
class Circle:
    """Circular obstacle (a piling): center ``(x, y)`` [m], ``radius`` [m]."""

    x: float
    y: float
    radius: float
    name: str = "circle"

    def __post_init__(self) -> None:
        _finite(f"{self.name} center", self.x, self.y)
        if not (math.isfinite(self.radius) and self.radius > 0):
            raise ValueError(f"{self.name} radius must be a finite number > 0, got {self.radius!r}")


def _cross(o, a, b) -> float:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


@dataclass(frozen=True)
class Polygon:
    """Convex polygon obstacle: ``vertices`` ``((x, y), ...)`` [m], at least 3, in either
    winding (stored counter-clockwise). A non-convex or degenerate polygon raises
    ``ValueError`` (split it into convex ones)."""

    vertices: tuple[tuple[float, float], ...]
    name: str = "polygon"

    def __post_init__(self) -> None:
        try:
            v = [(float(x), float(y)) for x, y in self.vertices]
        except (TypeError, ValueError):
            raise ValueError(f"{self.name} vertices must be (x, y) pairs, got "
                             f"{self.vertices!r}") from None
        if len(v) < 3:
            raise ValueError(f"{self.name} needs at least 3 vertices, got {len(v)}")
        for x, y in v:
            _finite(f"{self.name} vertex", x, y)
        area = 0.5 * sum(v[i][0] * v[(i + 1) % len(v)][1] - v[(i + 1) % len(v)][0] * v[i][1]
                         for i in range(len(v)))
        if abs(area) < 1e-9:
            raise ValueError(f"{self.name} has zero area: {v!r}")
        if area < 0:
            v = v[::-1]
        n = len(v)
        for i in range(n):
            if _cross(v[i], v[(i + 1) % n], v[(i + 2) % n]) < -1e-12:
                raise ValueError(f"{self.name} must be convex (split a concave outline into "
                                 f"convex polygons), got {v!r}")
        object.__setattr__(self, "vertices", tuple(v))

    def corners(self) -> np.ndarray:
        """``(N, 2)`` vertices, counter-clockwise."""
        return np.array(self.vertices, dtype=float)

    def edges(self) -> np.ndarray:
        """``(N, 4)`` edges ``[x0, y0, x1, y1]``."""
        c = self.corners()
        return np.hstack([c, np.roll(c, -1, axis=0)])


Obstacle = Box | Circle | Polygon


def dock_wall_segments_local(dock: DockConfig) -> np.ndarray:
    """``(3, 4)`` wall center lines ``[x0, y0, x1, y1]`` in the dock frame.

    Rows: starboard side wall, port side wall, back wall (docs/model.md, "The berth").
    """
    hd, hw, ht = dock.depth / 2, dock.width / 2, dock.wall_thickness / 2
    return np.array([
        [-hd, -hw, hd, -hw],
        [-hd, hw, hd, hw],
        [hd, -hw - ht, hd, hw + ht],
    ])


def dock_walls(dock: DockConfig) -> tuple[Box, Box, Box]:
    """The berth's three wall boxes in the world frame (starboard, port, back)."""
    boxes = []
    names = ("starboard wall", "port wall", "back wall")
    for (x0, y0, x1, y1), name in zip(dock_wall_segments_local(dock), names, strict=True):
        # the wall is its center line (dock_wall_segments_local) thickened by wall_thickness
        local = ((x0 + x1) / 2, (y0 + y1) / 2, math.atan2(y1 - y0, x1 - x0))
        p = compose(dock.pose, local)
        boxes.append(Box(float(p[0]), float(p[1]), float(p[2]), math.hypot(x1 - x0, y1 - y0),
                         dock.wall_thickness, name))
    return tuple(boxes)


@dataclass(frozen=True)
class World:
    """The berth plus optional obstacles, all in the world frame."""

    dock: DockConfig = field(default_factory=DockConfig)
    obstacles: tuple[Box | Circle | Polygon, ...] = ()

    def __post_init__(self) -> None:
        for ob in self.obstacles:
            if not isinstance(ob, (Box, Circle, Polygon)):
                raise ValueError("obstacles must be Box, Circle or Polygon, got "
                                 f"{type(ob).__name__}")

    @property
    def walls(self) -> tuple[Box, Box, Box]:
        """The dock's wall boxes (starboard, port, back)."""
        return dock_walls(self.dock)

    @property
    def boxes(self) -> tuple[Box, ...]:
        """Every box: dock walls first, then box obstacles."""
        return self.walls + tuple(o for o in self.obstacles if isinstance(o, Box))

    @property
    def circles(self) -> tuple[Circle, ...]:
        return tuple(o for o in self.obstacles if isinstance(o, Circle))

    @property
    def polygons(self) -> tuple[Polygon, ...]:
        """The polygon obstacles (boxes are in :attr:`boxes`)."""
        return tuple(o for o in self.obstacles if isinstance(o, Polygon))

    def segment_array(self) -> np.ndarray:
        """``(S, 4)`` all box and polygon edges ``[x0, y0, x1, y1]`` (4 per box, walls
        first, then the polygons' edges)."""
        shapes = self.boxes + self.polygons
        if not shapes:
            return np.zeros((0, 4))
        return np.vstack([b.edges() for b in shapes])

    def circle_array(self) -> np.ndarray:
        """``(C, 3)`` circles ``[x, y, radius]``."""
        return np.array([[c.x, c.y, c.radius] for c in self.circles]).reshape(-1, 3)

    def polygon_array(self) -> np.ndarray:
        """``(B, V, 2)`` convex outlines: box corners (walls first), then the polygons;
        ``V`` is the most vertices of any (4 with boxes only), shorter outlines repeat their
        last vertex (a zero-length edge, which the collision code skips)."""
        outlines = [b.corners() for b in self.boxes] + [p.corners() for p in self.polygons]
        nv = max([4] + [len(o) for o in outlines])
        out = np.empty((len(outlines), nv, 2))
        for i, o in enumerate(outlines):
            out[i, : len(o)] = o
            out[i, len(o):] = o[-1]
        return out

    def docked_pose(self) -> np.ndarray:
        """``(3,)`` world pose of a vessel docked at the center, bow to the back wall."""
        return self.dock.pose.copy()

    def entry_point(self) -> np.ndarray:
        """``(2,)`` world entry point: ``entry_offset`` out from the center (paper)."""
        d = self.dock
        return np.array(entry_point_xy(d.x, d.y, d.yaw, d.entry_offset))

