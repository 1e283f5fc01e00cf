"""The MPPI controller with a second goal: a pose to go to (staging, undocking, station
keeping) as well as a berth to dock in.

:class:`ProcedureController` is a :class:`~mppidock.control.mppi.MPPIController`; with
:attr:`goal` ``None`` it is exactly that controller (the berth estimate it is given is the
target). With a :attr:`goal` pose it steers to that pose the way the search steers to its
waypoints (docs/costs.md, "Search"): the geodesic cost-to-go to the pose around the obstacle
cells of its LiDAR map, the obstacle clearance term, the hold and arrival terms about the
pose and the heading faded in toward the pose's yaw. While it has a goal, the map is given
the scans without the dock estimate, so that every berth, the one to be docked in included,
is an obstacle to keep clear of (docs/procedure.md, "Going to a pose"). Once a berth is the
target again, the map forgets the cells that berth's estimate explains
(:class:`~mppidock.control.obstacles.ObstacleMap`).
"""

from __future__ import annotations

import numpy as np

from mppidock.control.mppi import MPPIController


class _FixedGoal:
    """Stands in for the search planner: its waypoint is always the goal."""

    def __init__(self, goal: np.ndarray) -> None:
        self.goal = goal
        self.waypoint = goal

    def target(self, state, t, omap) -> np.ndarray:
        return self.goal


class ProcedureController(MPPIController):
    """:class:`~mppidock.control.mppi.MPPIController` that can also go to a pose.

    Parameters are those of :class:`~mppidock.control.mppi.MPPIController`, plus
    ``goal_avoid`` (an :class:`~mppidock.config.AvoidConfig`: the grid of the cost-to-go
    to a goal; default the ``avoid`` given, else ``AvoidConfig()``).

    Attributes
    ----------
    goal : ndarray (3,) or None
        World pose ``(x, y, yaw)`` to go to; ``None``: dock in the target berth.
    """

    def __init__(self, *args, goal_avoid=None, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        from mppidock.config import AvoidConfig

        self.goal_avoid = goal_avoid or (self.avoid if self.avoid is not None
                                         else AvoidConfig())
        self.goal: np.ndarray | None = None
        self._goal_field = None
        self._goal_key = None

    def set_goal(self, pose) -> None:
        """Steer to the world ``pose`` ``(x, y, yaw)`` from the next call; ``None``: dock."""
        if pose is None:
            self.goal = None
            return
        p = np.asarray(pose, dtype=float).reshape(-1)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ValueError(f"goal must be three finite numbers (x, y, yaw), got {p.tolist()}")
        self.goal = p

    def observe(self, scan, estimate) -> None:
        super().observe(scan, None if self.goal is not None else estimate)

    def _search_fields(self, goal):
        if self.map is not None:
            return super()._search_fields(goal)
        # no obstacle map (avoid disabled): the straight-line cost-to-go to the goal
        from mppidock.control.obstacles import search_cost_field

        key = tuple(goal)
        if self._goal_key != key:
            self._goal_field = search_cost_field(self.goal_avoid, goal, np.zeros((0, 2)))
            self._goal_key = key
        f = self._goal_field
        return f, f.meta(), self._no_obs, self._no_obs_meta, False

    def command(self, state, dock) -> np.ndarray:
        """Thrust ``(4,)`` [N]: to :attr:`goal` when set (``dock`` is then ignored), else
        :meth:`MPPIController.command` for the berth ``dock``."""
        if self.goal is None:
            return super().command(state, dock)
        saved = self.search
        self.search = _FixedGoal(self.goal)
        try:
            action = super().command(state, None)
        finally:
            self.search = saved
        self.phase = None  # not one of the docking controller's phases (search, ...)
        return action


__all__ = ["ProcedureController"]
