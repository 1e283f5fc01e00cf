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
(:class:`~mppidock.control.obstacles.ObstacleMap`). The map moves with the vessel
(:data:`MAP_RECENTER_M`), so that berths far from the start are mapped too.
"""

from __future__ import annotations

import numpy as np

from mppidock.control.mppi import MPPIController

# m, the goal's cost-to-go grid reaches this far beyond the vessel (and at most
# MAX_GOAL_GRID_M about the goal: 640 000 cells at 0.25 m); mppidock's choice.
GOAL_GRID_MARGIN_M = 10.0
MAX_GOAL_GRID_M = 100.0
# m, the LiDAR obstacle map is moved to be centred on the vessel once the vessel is this far
# (in x or y) from its center. The map's grid (AvoidConfig.half_extent, 45 m about the first
# scan) is smaller than a mission's harbour (a 60 m square, 85 m across): without the move a
# berth far from the start lies off the grid, is never an obstacle, and the vessel drove into
# its walls (docs/procedure.md, "Going to a pose"); mppidock's choice, a quarter of the grid.
MAP_RECENTER_M = 10.0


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
        self._goal_call = -(10 ** 9)
        self._goal_reach = 0.0  # m, vessel-to-goal distance when the goal was set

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
        m = self.map
        if m is not None and scan is not None and m.E is not None:
            x, y = float(scan.pose[0]), float(scan.pose[1])
            half = m.config.half_extent
            if max(abs(x - m.x0 - half), abs(y - m.y0 - half)) > MAP_RECENTER_M:
                m.recenter(x, y)
        super().observe(scan, None if self.goal is not None else estimate)

    def _search_fields(self, goal):
        """The cost-to-go to ``goal`` around the map's obstacle cells, on a grid about the
        goal large enough to hold the vessel when the goal was set (at least
        ``goal_avoid.grid_half_extent``, at most :data:`MAX_GOAL_GRID_M`): off the grid the
        cost-to-go is the straight-line distance, and a berth between the vessel and a far
        goal, open toward the vessel, then traps it (docs/procedure.md, "Going to a pose")."""
        import dataclasses

        from mppidock.control.obstacle_costs import search_cost_field

        m = self.map
        cells = m.cells if m is not None else np.zeros((0, 2))
        version = m.version if m is not None else 0
        key = self._goal_key
        new_goal = key is None or not np.array_equal(key[0], goal)
        due = (self._calls - self._goal_call) * self.mppi.dt >= self.goal_avoid.replan_period_s
        if new_goal or (key[1] != version and due):
            half = min(MAX_GOAL_GRID_M, max(self.goal_avoid.grid_half_extent,
                                            self._goal_reach + GOAL_GRID_MARGIN_M))
            cfg = dataclasses.replace(self.goal_avoid, grid_half_extent=half)
            self._goal_field = search_cost_field(cfg, goal, cells)
            self._goal_key = (goal.copy(), version)
            self._goal_call = self._calls
        f = self._goal_field
        of = m.field if m is not None else None
        if of is None:
            return f, f.meta(), self._no_obs, self._no_obs_meta, False
        obs_meta = np.array([of.x0, of.y0, of.h, of.cap, self._obs_gate])
        return f, f.meta(), of.data, obs_meta, True

    def command(self, state, dock) -> np.ndarray:
        """Thrust ``(4,)`` [N]: to :attr:`goal` when set (``dock`` is then ignored), else
        :meth:`MPPIController.command` for the berth ``dock``."""
        if self.goal is None:
            return super().command(state, dock)
        x = np.asarray(state, dtype=float).reshape(-1)
        if self._goal_key is None or not np.array_equal(self._goal_key[0], self.goal):
            self._goal_reach = float(np.hypot(x[0] - self.goal[0], x[1] - self.goal[1]))
        saved = self.search
        self.search = _FixedGoal(self.goal)
        try:
            action = super().command(state, None)
        finally:
            self.search = saved
        self.phase = None  # not one of the docking controller's phases (search, ...)
        return action


__all__ = ["ProcedureController"]
