"""Start-pose families of an evaluation campaign, defined in the dock frame.

Dock frame: origin at the dock center, +x into the berth toward the back wall, open face
toward -x (docs/model.md, "The berth"). A family draws the distance from the dock center
uniformly in ``[r_min, r_max]``, the bearing uniformly in its sector and the heading uniformly
in ``[-pi, pi)``:

========  ===========  ==========================================
family    distance     bearing sector
========  ===========  ==========================================
front     6 - 15 m     +-30 deg about the -x axis (open face)
side      5 - 12 m     +-30 deg about +y or -y (side drawn first,
                       each with probability 1/2)
behind    6 - 15 m     +-45 deg about the +x axis (behind the back
                       wall)
========  ===========  ==========================================

A start whose hull is closer than :data:`MIN_START_CLEARANCE` (0.3 m) to a wall, or overlaps
one, is redrawn from the same stream. World poses are ``compose(dock_pose, local_pose)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mppidock.config import DockConfig, VesselParams
from mppidock.world.frames import wrap_angle

MIN_START_CLEARANCE = 0.3  # m, least hull-to-wall gap of an accepted start
MAX_DRAWS = 1000  # attempts before a family is declared impossible for a dock geometry
RANDOM_DOCK_RADIUS = 50.0  # m, --random-dock: dock center uniform in this disc about the origin


@dataclass(frozen=True)
class Family:
    """A start-pose family (dock frame).

    Attributes
    ----------
    name : str
    r_min, r_max : float
        Distance range from the dock center [m].
    axes : tuple of float
        Sector center bearings [rad]; with several, one is drawn uniformly first.
    half_width : float
        Sector half width [rad].
    """

    name: str
    r_min: float
    r_max: float
    axes: tuple[float, ...]
    half_width: float

    def contains(self, local_pose, tol: float = 1e-9) -> bool:
        """True when ``local_pose = (x, y, psi)`` (dock frame) lies in this family's region."""
        x, y, psi = (float(v) for v in local_pose[:3])
        r = math.hypot(x, y)
        if not (self.r_min - tol <= r <= self.r_max + tol):
            return False
        if not (-math.pi - tol <= psi < math.pi + tol):
            return False
        bearing = math.atan2(y, x)
        return any(abs(wrap(bearing - a)) <= self.half_width + tol for a in self.axes)


FAMILIES: dict[str, Family] = {
    "front": Family("front", 6.0, 15.0, (math.pi,), math.radians(30.0)),
    "side": Family("side", 5.0, 12.0, (math.pi / 2, -math.pi / 2), math.radians(30.0)),
    "behind": Family("behind", 6.0, 15.0, (0.0,), math.radians(45.0)),
}
FAMILY_NAMES = tuple(FAMILIES)  # the empty-water families (eval's default)
# Every scenario eval accepts: the families above, the harbour family (its obstacles and
# starts are drawn by mppidock.evaluation.harbour) and the mission family (a whole mission
# over a drawn harbour of berths, mppidock.evaluation.missions).
SCENARIO_NAMES = FAMILY_NAMES + ("harbour", "mission")


def wrap(angle: float) -> float:
    """Angle wrapped into ``[-pi, pi)`` (:func:`mppidock.world.frames.wrap_angle`)."""
    return float(wrap_angle(angle))


def _local_dock(dock: DockConfig) -> DockConfig:
    from dataclasses import replace

    return replace(dock, x=0.0, y=0.0, yaw=0.0)


class StartSampler:
    """Draws family starts for one dock geometry and hull (the wall check is cached).

    Parameters
    ----------
    dock : DockConfig
        Berth dimensions (its pose is ignored: starts are drawn in the dock frame).
    vessel : VesselParams
        Hull dimensions for the wall-clearance check.
    min_clearance : float
        Least accepted hull-to-wall gap [m].
    """

    def __init__(self, dock: DockConfig | None = None, vessel: VesselParams | None = None,
                 min_clearance: float = MIN_START_CLEARANCE) -> None:
        from mppidock.world.collision import CollisionChecker
        from mppidock.world.geometry import World

        self.dock = _local_dock(dock or DockConfig())
        self.vessel = vessel or VesselParams()
        self.min_clearance = float(min_clearance)
        self._checker = CollisionChecker(World(dock=self.dock), self.vessel)

    def clearance(self, local_pose) -> float:
        """Hull-to-wall gap [m] of a dock-frame pose (<= 0 when overlapping)."""
        return self._checker.clearance(local_pose)

    def sample(self, family: str, rng: np.random.Generator) -> np.ndarray:
        """``(3,)`` dock-frame start ``(x, y, psi)`` of ``family`` drawn from ``rng``.

        Each attempt draws, in this order: the side (families with two axes only), the
        distance, the bearing offset, the heading. Attempts repeat until the hull clears
        every wall by ``min_clearance``.

        Raises
        ------
        ValueError
            Unknown family, or no acceptable start in :data:`MAX_DRAWS` attempts.
        """
        fam = FAMILIES.get(family)
        if fam is None:
            raise ValueError(f"unknown scenario {family!r}; choose from {', '.join(FAMILIES)}")
        for _ in range(MAX_DRAWS):
            axis = fam.axes[int(rng.integers(len(fam.axes)))] if len(fam.axes) > 1 \
                else fam.axes[0]
            r = rng.uniform(fam.r_min, fam.r_max)
            bearing = axis + rng.uniform(-fam.half_width, fam.half_width)
            psi = rng.uniform(-math.pi, math.pi)
            pose = np.array([r * math.cos(bearing), r * math.sin(bearing), psi])
            if self.clearance(pose) >= self.min_clearance:
                return pose
        raise ValueError(
            f"no {family} start clears the walls by {self.min_clearance} m in {MAX_DRAWS} "
            f"draws for a {self.dock.width} x {self.dock.depth} m berth")


def sample_start(family: str, rng: np.random.Generator, dock: DockConfig | None = None,
                 vessel: VesselParams | None = None) -> np.ndarray:
    """``(3,)`` dock-frame start of ``family`` (see :meth:`StartSampler.sample`)."""
    return StartSampler(dock, vessel).sample(family, rng)


def sample_dock_pose(rng: np.random.Generator,
                     radius: float = RANDOM_DOCK_RADIUS) -> np.ndarray:
    """``(3,)`` world dock pose: center uniform over the disc of ``radius`` [m] about the
    origin (area-uniform), yaw uniform in ``[-pi, pi)``. Draws radius, angle, yaw in order."""
    rho = radius * math.sqrt(rng.uniform(0.0, 1.0))
    theta = rng.uniform(-math.pi, math.pi)
    yaw = rng.uniform(-math.pi, math.pi)
    return np.array([rho * math.cos(theta), rho * math.sin(theta), yaw])
