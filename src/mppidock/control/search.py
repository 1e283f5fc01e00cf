"""Search while no dock estimate exists: waypoints toward open, unexplored water.

The LiDAR covers 360 degrees every scan, so turning on the spot shows nothing new; what
hides a berth is an obstacle (or range). The planner therefore moves (docs/costs.md,
"Search"): every time it needs a waypoint (none yet, the last one reached within
``search_reached``, given up after ``search_timeout_s``, or blocked by a new obstacle cell)
it scores :data:`N_BEARINGS` directions from the vessel:

* the free length ``F`` along each direction is the least LiDAR range within
  :data:`BEAM_HALF_WIDTH` of it (no return: the maximum range), also cut where the obstacle
  map's distance field comes within the hull radius; the waypoint sits
  ``min(search_step, F - search_margin)`` out (directions with less than
  :data:`MIN_STEP` m are skipped);
* its score is the number of map cells within :data:`LOOK_RADIUS` of the waypoint no ray
  has crossed yet (the shadows behind obstacles, the water beyond range), plus
  :data:`KEEP_HEADING` times that count's scale for keeping the current course, minus the
  same for heading back to where the vessel has been (its waypoints so far).

The vessel steers to the waypoint with the MPPI controller (the geodesic cost-to-go to the
waypoint around mapped obstacles, :func:`mppidock.control.obstacle_costs.search_cost_field`, and
the obstacle clearance term), at the far speed limit (``CostConfig.v_max_far``). The search
ends as soon as perception reports a dock.
"""

from __future__ import annotations

import math

import numpy as np

from mppidock.config import AvoidConfig

N_BEARINGS = 24
BEAM_HALF_WIDTH = math.radians(4.0)
MIN_STEP = 2.0  # m
LOOK_RADIUS = 8.0  # m
KEEP_HEADING = 0.3  # weight of the course-keeping and visited terms, in unseen-count scale


class SearchPlanner:
    """Chooses search waypoints from the obstacle map (see the module docstring)."""

    def __init__(self, config: AvoidConfig, hull_radius: float) -> None:
        self.config = config
        self.hull_radius = float(hull_radius)
        self.reset()

    def reset(self) -> None:
        self.waypoint: np.ndarray | None = None  # (3,) world (x, y, heading toward it)
        self._since = 0.0
        self._visited: list[np.ndarray] = []
        self._version = -1

    def target(self, state: np.ndarray, t: float, omap) -> np.ndarray | None:
        """The waypoint pose ``(3,)`` to steer to at time ``t`` [s] from ``state``, or
        ``None`` when there is nothing to go on yet (no scan)."""
        cfg = self.config
        if omap is None or omap.last_scan is None or omap.seen is None:
            return None
        wp = self.waypoint
        need = wp is None
        if wp is not None:
            if math.hypot(wp[0] - state[0], wp[1] - state[1]) < cfg.search_reached:
                need = True
            elif t - self._since > cfg.search_timeout_s:
                need = True
            elif omap.version != self._version and omap.field is not None:
                # a new obstacle where the waypoint is: choose again
                d = omap.field.lookup(wp[None, :2])[0]
                need = d < self.hull_radius + cfg.inflation
        self._version = omap.version
        if need:
            new = self._choose(state, omap)
            if new is not None:
                if self.waypoint is not None:
                    self._visited.append(self.waypoint[:2].copy())
                self._visited.append(np.asarray(state[:2], float).copy())
                self.waypoint = new
                self._since = t
        return self.waypoint

    def _free_length(self, scan, bearing: float, omap) -> float:
        rel = np.remainder(scan.angles + scan.pose[2] - bearing + math.pi, 2 * math.pi) - math.pi
        near = np.abs(rel) <= BEAM_HALF_WIDTH
        r = scan.ranges[near]
        r = np.where(np.isfinite(r), r, scan.max_range)
        free = float(r.min()) if r.size else float(scan.max_range)
        if omap.field is not None:
            steps = np.arange(0.5, free, 0.5)
            pts = np.column_stack([scan.pose[0] + steps * math.cos(bearing),
                                   scan.pose[1] + steps * math.sin(bearing)])
            close = omap.field.lookup(pts) < self.hull_radius
            if close.any():
                free = min(free, float(steps[np.argmax(close)]))
        return free

    def _unseen(self, omap, x: float, y: float) -> int:
        h = omap.config.cell
        n = omap.seen.shape[0]
        ci = int(round((x - omap.x0) / h))
        cj = int(round((y - omap.y0) / h))
        r = int(LOOK_RADIUS / h)
        i0, i1 = max(0, ci - r), min(n, ci + r + 1)
        j0, j1 = max(0, cj - r), min(n, cj + r + 1)
        if i0 >= i1 or j0 >= j1:
            return 0
        ii, jj = np.meshgrid(np.arange(i0, i1), np.arange(j0, j1), indexing="ij")
        disc = (ii - ci) ** 2 + (jj - cj) ** 2 <= r * r
        return int(np.count_nonzero(~omap.seen[i0:i1, j0:j1] & disc))

    def _choose(self, state: np.ndarray, omap) -> np.ndarray | None:
        cfg = self.config
        scan = omap.last_scan
        x, y, psi = float(state[0]), float(state[1]), float(state[2])
        area = math.pi * (LOOK_RADIUS / omap.config.cell) ** 2
        best, best_score = None, -math.inf
        for k in range(N_BEARINGS):
            b = -math.pi + 2 * math.pi * k / N_BEARINGS
            step = min(cfg.search_step, self._free_length(scan, b, omap) - cfg.search_margin)
            if step < MIN_STEP:
                continue
            wx, wy = x + step * math.cos(b), y + step * math.sin(b)
            score = self._unseen(omap, wx, wy) + KEEP_HEADING * area * math.cos(b - psi)
            for v in self._visited:
                if math.hypot(wx - v[0], wy - v[1]) < LOOK_RADIUS:
                    score -= KEEP_HEADING * area
            if score > best_score:
                best, best_score = np.array([wx, wy, b]), score
        return best


__all__ = ["SearchPlanner"]
