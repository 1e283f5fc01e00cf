"""The ``harbour`` scenario family: a berth in a quay between moored boats, pilings in the
approach, and a start 8-25 m out at any heading (line of sight not required).

Drawn in the dock frame (origin at the dock center, +x into the berth toward the back
wall, open face toward -x) and moved with the dock into the world frame, from one
``numpy.random.Generator`` (an episode's ``start`` stream), in this order
(docs/evaluation.md, "The harbour family"):

1. the quay: a 60 m x 2 m wall whose front face is :data:`QUAY_GAP` (0-1 m) behind the
   back wall's outer face;
2. the moored boats: 2-6 boxes (:data:`BOAT_LENGTH` 2-5 m along the quay,
   :data:`BOAT_WIDTH` 1-2 m out from it, 0-0.3 m off the quay face), split between the two
   sides of the berth (each side at least one), each side's row starting
   :data:`BOAT_GAP` (1-3 m) beyond the side wall and 1-3 m between boats;
3. the pilings: 0-3 circles of radius 0.2-0.5 m, centered in the approach area (2-14 m in
   front of the open face, within 9 m of the berth's axis), at least
   :data:`PILING_SPACING` m from the berth's opening, the boats and one another (redrawn
   otherwise, at most :data:`MAX_DRAWS` times);
4. the start: distance 8-25 m from the dock center, bearing within 75 deg of the -x axis,
   heading uniform; redrawn until the hull clears every wall and obstacle by
   :data:`MIN_START_CLEARANCE`.

Same seed, same harbour and start.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from mppidock.config import DockConfig, VesselParams
from mppidock.world.frames import compose
from mppidock.world.geometry import Box, Circle, World

HARBOUR = "harbour"  # the family's name (eval --scenarios, run --scenario)
QUAY_GAP = (0.0, 1.0)  # m, back wall outer face -> quay face
QUAY_LENGTH = 60.0  # m
QUAY_THICKNESS = 2.0  # m
N_BOATS = (2, 6)
BOAT_LENGTH = (2.0, 5.0)  # m, along the quay
BOAT_WIDTH = (1.0, 2.0)  # m, out from the quay
BOAT_OFF_QUAY = (0.0, 0.3)  # m, fenders
BOAT_GAP = (1.0, 3.0)  # m, side wall -> first boat, boat -> boat
N_PILINGS = (0, 3)
PILING_RADIUS = (0.2, 0.5)  # m
PILING_AREA_X = (2.0, 14.0)  # m in front of the open face
PILING_AREA_Y = 9.0  # m, |y| bound
PILING_SPACING = 1.5  # m, least gap piling -> opening / boat / piling
START_RANGE = (8.0, 25.0)  # m from the dock center
START_HALF_SECTOR = math.radians(75.0)  # about the -x axis
MIN_START_CLEARANCE = 0.5  # m, least hull gap to any wall or obstacle at the start
MAX_DRAWS = 1000


@dataclass(frozen=True)
class Harbour:
    """One drawn harbour: ``start`` world pose, ``local_start`` dock-frame pose,
    ``obstacles`` world-frame shapes (quay first, then boats, then pilings)."""

    start: tuple[float, float, float]
    local_start: tuple[float, float, float]
    obstacles: tuple


def _local(dock: DockConfig) -> DockConfig:
    return dataclasses.replace(dock, x=0.0, y=0.0, yaw=0.0)


def _to_world(ob, pose) -> Box | Circle:
    if isinstance(ob, Box):
        p = compose(pose, (ob.x, ob.y, ob.yaw))
        return Box(float(p[0]), float(p[1]), float(p[2]), ob.length, ob.width, ob.name)
    p = compose(pose, (ob.x, ob.y, 0.0))
    return Circle(float(p[0]), float(p[1]), ob.radius, ob.name)


def _gap(c: Circle, other) -> float:
    """Gap [m] between piling ``c`` and a box or another circle."""
    from mppidock.world.obstacles import obstacle_clearance

    if isinstance(other, Circle):
        return math.hypot(c.x - other.x, c.y - other.y) - c.radius - other.radius
    return obstacle_clearance(c, other.corners())


def _quay_and_boats(rng: np.random.Generator, dock: DockConfig, n_boats: int) -> list:
    hd, hw, t = dock.depth / 2, dock.width / 2, dock.wall_thickness
    face = hd + t / 2 + rng.uniform(*QUAY_GAP)
    obstacles = [Box(face + QUAY_THICKNESS / 2, 0.0, math.pi / 2, QUAY_LENGTH, QUAY_THICKNESS,
                     "quay")]
    n_port = int(rng.integers(1, n_boats)) if n_boats > 1 else n_boats
    for side, count in ((1.0, n_port), (-1.0, n_boats - n_port)):
        edge = hw + t / 2
        for _ in range(count):
            edge += rng.uniform(*BOAT_GAP)
            length = rng.uniform(*BOAT_LENGTH)
            width = rng.uniform(*BOAT_WIDTH)
            off = rng.uniform(*BOAT_OFF_QUAY)
            obstacles.append(Box(face - off - width / 2, side * (edge + length / 2), 0.0,
                                 width, length, "boat"))
            edge += length
    return obstacles


def _pilings(rng: np.random.Generator, dock: DockConfig, n: int, existing: list) -> list:
    from mppidock.world.obstacles import obstacle_clearance, opening_polygon

    opening = opening_polygon(dock)
    out: list = []
    for _ in range(n):
        for _ in range(MAX_DRAWS):
            r = rng.uniform(*PILING_RADIUS)
            x = -dock.depth / 2 - rng.uniform(*PILING_AREA_X)
            y = rng.uniform(-PILING_AREA_Y, PILING_AREA_Y)
            c = Circle(x, y, r, "piling")
            if obstacle_clearance(c, opening) < PILING_SPACING:
                continue
            if any(_gap(c, o) < PILING_SPACING for o in existing[1:] + out):
                continue
            out.append(c)
            break
    return out


def _start(rng: np.random.Generator, dock: DockConfig, vessel: VesselParams,
           obstacles: list) -> np.ndarray:
    from mppidock.world.collision import CollisionChecker

    checker = CollisionChecker(World(dock=dock, obstacles=tuple(obstacles)), vessel)
    for _ in range(MAX_DRAWS):
        r = rng.uniform(*START_RANGE)
        bearing = math.pi + rng.uniform(-START_HALF_SECTOR, START_HALF_SECTOR)
        psi = rng.uniform(-math.pi, math.pi)
        pose = np.array([r * math.cos(bearing), r * math.sin(bearing), psi])
        if checker.clearance(pose) >= MIN_START_CLEARANCE:
            return pose
    raise ValueError(f"no harbour start clears the obstacles by {MIN_START_CLEARANCE} m in "
                     f"{MAX_DRAWS} draws")


def draw_harbour(rng: np.random.Generator, dock: DockConfig, vessel: VesselParams | None = None,
                 n_obstacles: int | None = None) -> Harbour:
    """A harbour and a start for the berth ``dock`` (at its pose), drawn from ``rng``.

    ``n_obstacles`` (``run --obstacles-random N``): exactly ``N`` boats and pilings besides
    the quay (each a piling with probability 1/3, else a boat; all boats with ``N <= 1``);
    ``None``: the family's counts (2-6 boats, 0-3 pilings).
    """
    vessel = vessel or VesselParams()
    local_dock = _local(dock)
    if n_obstacles is None:
        n_boats = int(rng.integers(N_BOATS[0], N_BOATS[1] + 1))
        n_pilings = int(rng.integers(N_PILINGS[0], N_PILINGS[1] + 1))
    else:
        n_pilings = int((rng.uniform(size=n_obstacles) < 1 / 3).sum()) if n_obstacles > 1 else 0
        n_boats = n_obstacles - n_pilings
    local = _quay_and_boats(rng, local_dock, n_boats)
    local += _pilings(rng, local_dock, n_pilings, local)
    start = _start(rng, local_dock, vessel, local)
    world_start = compose(dock.pose, start)
    return Harbour(start=tuple(float(v) for v in world_start),
                   local_start=tuple(float(v) for v in start),
                   obstacles=tuple(_to_world(o, dock.pose) for o in local))


def draw_harbour_obstacles(rng: np.random.Generator, dock: DockConfig,
                           vessel: VesselParams | None, n_obstacles: int, start) -> tuple:
    """``run --obstacles-random N`` with a given start: the quay and ``N`` boats and pilings
    as :func:`draw_harbour` draws them, leaving out any that comes within
    :data:`MIN_START_CLEARANCE` of the hull at the world ``start`` pose."""
    from mppidock.world.collision import hull_polygon
    from mppidock.world.obstacles import obstacle_clearance

    h = draw_harbour(rng, dock, vessel, n_obstacles)
    hull = hull_polygon(start, vessel)
    return tuple(o for o in h.obstacles if obstacle_clearance(o, hull) >= MIN_START_CLEARANCE)


__all__ = ["HARBOUR", "Harbour", "draw_harbour", "draw_harbour_obstacles"]
