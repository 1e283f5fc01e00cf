"""What the controller knows about obstacles: a local evidence map built from the LiDAR.

The controller is never given the obstacle list. Each scan, the returns that the dock
estimate does not explain (farther than ``AvoidConfig.explain_tol`` from its nominal wall
boxes) are evidence of an obstacle (docs/costs.md, "Obstacles"):

* **Evidence grid** (world frame, cells of ``cell`` m, a square of ``half_extent`` about the
  vessel's first scan): a cell a return falls in gains ``hit_gain`` (once per scan, capped
  at ``max_level``); a cell a ray passes through (sampled every cell length up to
  ``free_margin`` short of its return, every ``free_every``-th beam) keeps ``free_factor``
  of its evidence; all evidence halves every ``half_life_s``. A cell is an obstacle at
  ``occupied_level``: two scans' hits, so one stray return (noise, spray) never is, and a
  boat that leaves is forgotten within a few scans of seeing water where it was.
* **Distance field** :class:`ObstacleField`: at every cell center the distance [m] to the
  nearest obstacle cell center, capped at ``field_cap``; cells within the estimated berth's
  walls (``explain_tol``) are left out (and cleared), so returns taken before the dock was
  recognised do not stay as obstacles. Read bilinearly (:meth:`ObstacleField.lookup`, and
  the kernel's ``_obs_lookup``); off the grid it reads ``cap``. Hits are not recorded within
  ``cap`` of the grid's edge, so the field is continuous there.
* The rollouts pay ``w_obstacle_clear`` times the walls' clearance levels at the hull
  points' least field value (``obstacle_clear`` in :mod:`mppidock.control.terms`), and the
  cost-to-go is recomputed around the obstacle cells (:func:`obstacle_cost_field`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mppidock.config import AvoidConfig, DockConfig
from mppidock.control.obstacle_grid import (
    _dense,
    _disc_test,
    _distance_field,
    _distance_field_update,
    _occupied_among,
    _sorted_diff,
    _update_evidence,
    mark_seen,
)
from mppidock.perception.quality import isolated, local_residuals, sigma_from_residuals

# the most removed cells for which ObstacleMap._publish updates the distance field in place
_MAX_REMOVED_INCREMENTAL = 64
# the most empty-water scans whose ``seen`` cells ObstacleMap defers (9.6 kB each at 3600
# beams, every third a freeing ray): more are marked then, as a read would
_MAX_DEFERRED = 1024


@dataclass(frozen=True)
class ObstacleField:
    """Capped distance [m] to the nearest obstacle cell: ``data`` ``(nx, ny)`` at world points
    ``(x0 + i h, y0 + j h)``; ``cap`` off the grid and far from every obstacle."""

    data: np.ndarray
    x0: float
    y0: float
    h: float
    cap: float

    def meta(self) -> np.ndarray:
        """``(4,)`` ``[x0, y0, h, cap]`` for the kernel."""
        return np.array([self.x0, self.y0, self.h, self.cap])

    def lookup(self, points) -> np.ndarray:
        """Bilinear field values ``(N,)`` at world ``points`` ``(N, 2)``; ``cap`` off the grid
        (as the kernel's ``_obs_lookup`` reads it)."""
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        nx, ny = self.data.shape
        fx = (pts[:, 0] - self.x0) / self.h
        fy = (pts[:, 1] - self.y0) / self.h
        inside = (fx >= 0.0) & (fx <= nx - 1) & (fy >= 0.0) & (fy <= ny - 1)
        fxc = np.where(inside, fx, 0.0)
        fyc = np.where(inside, fy, 0.0)
        i = np.minimum(fxc.astype(np.intp), nx - 2)
        j = np.minimum(fyc.astype(np.intp), ny - 2)
        tx, ty = fxc - i, fyc - j
        d = self.data
        val = ((1.0 - tx) * (1.0 - ty) * d[i, j] + tx * (1.0 - ty) * d[i + 1, j]
               + (1.0 - tx) * ty * d[i, j + 1] + tx * ty * d[i + 1, j + 1])
        return np.where(inside, val, self.cap)


def hull_obstacle_distance(states, field: ObstacleField, hull: np.ndarray) -> np.ndarray:
    """``(N,)`` least field value over the body-frame ``hull`` points ``(H, 2)`` of world
    ``states`` ``(N, >=3)``."""
    X = np.asarray(states, dtype=float)
    c, s = np.cos(X[:, 2]), np.sin(X[:, 2])
    best = np.full(X.shape[0], np.inf)
    for hx, hy in hull:
        pts = np.column_stack([X[:, 0] + c * hx - s * hy, X[:, 1] + s * hx + c * hy])
        best = np.minimum(best, field.lookup(pts))
    return best


def explained(points: np.ndarray, dock_pose, dock: DockConfig, tol: float) -> np.ndarray:
    """``(N,)`` bool: world ``points`` the berth estimated at ``dock_pose`` explains: within
    ``tol`` [m] of its nominal wall boxes, or of the disc the U fills about the estimated
    center (:attr:`DockConfig.circumradius`: whatever its orientation, so a partial
    estimate turned the wrong way still explains its own walls). ``None``: nothing is
    explained."""
    from mppidock.control.field import wall_clearance

    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    if dock_pose is None or pts.shape[0] == 0:
        return np.zeros(pts.shape[0], dtype=bool)
    c, s = math.cos(dock_pose[2]), math.sin(dock_pose[2])
    # Every wall box lies within ``reach`` of the center, well inside the disc (its radius
    # takes the whole wall thickness beyond the corners, ``reach`` half of it): a point
    # outside the disc's tol band is then farther than tol from every wall box too, and only
    # the points of a shell thinner than that margin (none, but for rounding) need the
    # boxes' clearance; it is the same number for a point whichever others come with it.
    ht = dock.wall_thickness / 2
    reach = math.hypot(dock.depth / 2 + ht, dock.width / 2 + ht)
    # the disc and the shell in one compiled pass (np.hypot's numbers)
    x0, y0 = float(dock_pose[0]), float(dock_pose[1])
    near, cand = _disc_test(np.ascontiguousarray(pts[:, 0]), np.ascontiguousarray(pts[:, 1]),
                            x0, y0, dock.circumradius + tol, reach + tol + 1e-6)
    if cand.size == 0:
        return near
    ldx, ldy = pts[cand, 0] - x0, pts[cand, 1] - y0
    local = np.column_stack([c * ldx + s * ldy, -s * ldx + c * ldy])
    near[cand] = wall_clearance(local, dock) < tol
    return near


class ObstacleMap:
    """The evidence grid and its distance field (see the module docstring).

    Parameters
    ----------
    config : AvoidConfig
    dock : DockConfig
        The nominal berth (its dimensions: which returns the estimate explains).
    """

    def __init__(self, config: AvoidConfig, dock: DockConfig) -> None:
        self.config = config
        self.dock = dock
        self.reset()

    def reset(self) -> None:
        """Forget everything (the grid is placed at the next scan)."""
        self.E: np.ndarray | None = None
        self._mark: np.ndarray | None = None  # the evidence update's per-scan scratch
        self._t_last: float | None = None
        self.field: ObstacleField | None = None
        self.cells = np.zeros((0, 2))  # (M, 2) world centers of the obstacle cells
        self.mask: np.ndarray | None = None  # obstacle cells (bool grid)
        self._occ = np.zeros(0, dtype=np.int64)  # their flat indices, sorted
        self.version = 0  # bumps whenever the obstacle cells change
        self._seen: np.ndarray | None = None
        self._deferred: list = []  # empty-water scans not yet marked in seen (see seen)
        # the beams (every free_every-th angle) and max_range the deferred scans share
        self._deferred_angles = np.zeros(0)
        self._deferred_range = 0.0
        self.last_scan = None

    @property
    def seen(self) -> np.ndarray | None:
        """``(nx, ny)`` bool: the cells a freeing ray has crossed or a return has hit
        (read by the search, :mod:`mppidock.control.search`); ``None`` before the first
        scan.

        A scan in empty water (no return ever a hit, none in this scan: the map's other
        grids stay all 0) changes only these cells, and nothing but the search reads them,
        so the map keeps such scans' freeing rays (:data:`_MAX_DEFERRED` at most) and marks
        them here, when read, with :func:`~mppidock.control.obstacle_grid.mark_seen`:
        ``seen`` only gains cells, so the grid is the one marking each scan as it came
        gives (docs/costs.md, "Speed round 10"). An episode that docks without a search
        never marks them."""
        if self._deferred:
            self._mark_deferred()
        return self._seen

    def _defer_seen(self, scan, pose: np.ndarray) -> None:
        """Keep ``scan``'s freeing rays (every ``free_every``-th beam) for :attr:`seen`."""
        every = self.config.free_every
        angles = np.asarray(scan.angles, float)[::every]
        max_range = float(scan.max_range)
        if self._deferred and (max_range != self._deferred_range
                               or not np.array_equal(angles, self._deferred_angles)):
            self._mark_deferred()  # (the kept scans share their beams and range)
        if not self._deferred:
            self._deferred_angles = angles.copy()
            self._deferred_range = max_range
        self._deferred.append((float(pose[0]), float(pose[1]), float(pose[2]),
                               np.asarray(scan.ranges, float)[::every].copy()))
        if len(self._deferred) >= _MAX_DEFERRED:
            self._mark_deferred()

    def _mark_deferred(self) -> None:
        cfg = self.config
        for sx, sy, psi, ranges in self._deferred:
            mark_seen(self._seen, self.x0, self.y0, cfg.cell, sx, sy, psi,
                      self._deferred_angles, ranges, self._deferred_range, 1, cfg.free_margin)
        self._deferred = []

    @property
    def occupied(self) -> bool:
        """True when the map holds at least one obstacle cell."""
        return self.cells.shape[0] > 0

    def _place(self, x: float, y: float) -> None:
        cfg = self.config
        n = int(round(2 * cfg.half_extent / cfg.cell)) + 1
        # np.full, not np.zeros: every page written now (docs/costs.md, "Speed round 5")
        self.E = np.full((n, n), 0.0)
        self._blank = True  # every evidence value 0 (no hit yet): _update_evidence's shortcut
        self._mark = np.zeros((n, n), dtype=np.uint8)
        self.x0 = x - cfg.half_extent
        self.y0 = y - cfg.half_extent
        self.mask = np.zeros((n, n), dtype=bool)
        self._occ = np.zeros(0, dtype=np.int64)
        self._seen = np.zeros((n, n), dtype=bool)  # cells a ray has crossed or hit (search)
        self._deferred = []
        self._border = int(math.ceil(cfg.field_cap / cfg.cell)) + 1

    def recenter(self, x: float, y: float) -> bool:
        """Move the grid (by whole cells) so that it is centred on the world point
        ``(x, y)``, keeping the evidence of the cells the old and new grids share; the
        cells within the field's cap of the new edges are cleared (hits are never recorded
        there, see the module docstring). A map not yet placed stays so. Returns True when
        the grid moved (the obstacle cells are then rebuilt and :attr:`version` bumps).
        The docking controller's grid never moves; the procedure's does
        (:class:`~mppidock.procedure.controller.ProcedureController`)."""
        if self.E is None:
            return False
        cfg = self.config
        di = int(round((x - cfg.half_extent - self.x0) / cfg.cell))
        dj = int(round((y - cfg.half_extent - self.y0) / cfg.cell))
        if di == 0 and dj == 0:
            return False
        n = self.E.shape[0]

        def shifted(a, fill):
            out = np.full_like(a, fill)
            si, sj = slice(max(0, di), min(n, n + di)), slice(max(0, dj), min(n, n + dj))
            ti, tj = slice(max(0, -di), min(n, n - di)), slice(max(0, -dj), min(n, n - dj))
            if si.start < si.stop and sj.start < sj.stop:
                out[ti, tj] = a[si, sj]
            return out

        self.E = shifted(self.E, 0.0)
        self._seen = shifted(self.seen, False)  # (the deferred scans marked first)
        b = self._border
        a = self.E
        a[:b, :] = 0.0
        a[-b:, :] = 0.0
        a[:, :b] = 0.0
        a[:, -b:] = 0.0
        self.x0 += di * cfg.cell
        self.y0 += dj * cfg.cell
        return self._publish(self.E >= cfg.occupied_level)

    def _explain_tol(self, scan, estimate=None) -> tuple[float, float]:
        """``(explain_tol, sigma)``: the range noise ``sigma`` [m] measured on ``scan``
        (:mod:`mppidock.perception.quality`; NaN with too few returns) and ``explain_tol``
        widened to 3 sigma, so that a noisy wall's returns are still the dock's. Perception
        has measured it already when ``estimate`` comes from the same scan
        (``estimate.noise_stamp == scan.stamp``): that value is taken as it is."""
        stamp = getattr(estimate, "noise_stamp", float("nan"))
        if math.isfinite(stamp) and stamp == float(scan.stamp):
            sigma = float(estimate.noise_sigma)
        else:
            sigma, _ = sigma_from_residuals(local_residuals(np.asarray(scan.ranges, float)))
        tol = self.config.explain_tol
        return (max(tol, 3.0 * sigma) if math.isfinite(sigma) else tol), sigma

    def update(self, scan, estimate) -> bool:
        """Add one scan (a :class:`~mppidock.sensors.lidar.Scan`) with the dock estimate of
        the same instant; returns True when the obstacle cells changed."""
        cfg = self.config
        pose = np.asarray(scan.pose, dtype=float)
        if self.E is None:
            self._place(float(pose[0]), float(pose[1]))
        dt = 0.0 if self._t_last is None else max(0.0, float(scan.stamp) - self._t_last)
        self._t_last = float(scan.stamp)
        # the evidence fades by this since the last scan, in _update_evidence's pass over
        # the grid (nothing reads the grid before it)
        decay = 0.5 ** (dt / cfg.half_life_s) if dt > 0.0 else 1.0
        from mppidock.control.mppi import dock_pose as pose_of

        dock_pose = pose_of(estimate)
        pts = scan.points_world()
        tol, sigma = self._explain_tol(scan, estimate)
        keep = ~explained(pts, dock_pose, self.dock, tol)
        # spray: a return with no return of a similar range on the beams beside it
        ranges = np.asarray(scan.ranges, float)
        keep &= ~isolated(ranges, sigma)[np.isfinite(ranges)]
        if cfg.min_neighbors > 0 and keep.any():
            # neighbours among all of the scan's returns (the point itself counts once):
            # more than min_neighbors of them
            q = np.flatnonzero(keep)
            dense = _dense(np.ascontiguousarray(pts[:, 0]), np.ascontiguousarray(pts[:, 1]),
                           q, float(cfg.neighbor_radius), int(cfg.min_neighbors) + 1)
            keep[q[~dense]] = False
        pts = np.ascontiguousarray(pts[keep])
        self.last_scan = scan
        # an empty-water scan's seen cells are deferred (see seen)
        hits = _update_evidence(self.E, self._mark, self._seen, self.x0, self.y0, cfg.cell,
                                self._border, pts[:, 0].copy(), pts[:, 1].copy(),
                                float(pose[0]), float(pose[1]), float(pose[2]),
                                np.asarray(scan.angles, float), np.asarray(scan.ranges, float),
                                float(scan.max_range), cfg.free_every, cfg.free_margin,
                                cfg.hit_gain, cfg.max_level, cfg.free_factor, decay,
                                self._blank, True)
        if self._blank and hits.size == 0:
            self._defer_seen(scan, pose)
        self._blank = self._blank and hits.size == 0
        # The occupied cells: E >= occupied_level. The mask held exactly those before this
        # scan (the explained ones were zeroed), and only the hit cells gained evidence (the
        # decay and the freeing keep a fraction of at most 1, AvoidConfig), so only those
        # and the cells of the mask can be occupied now.
        flat = _occupied_among(self.E, float(cfg.occupied_level), self._occ, hits)
        ny = self.E.shape[1]
        if dock_pose is not None and flat.size:
            ii, jj = flat // ny, flat % ny
            centers = np.column_stack([self.x0 + ii * cfg.cell, self.y0 + jj * cfg.cell])
            mine = explained(centers, dock_pose, self.dock, tol + cfg.cell / 2)
            if mine.any():
                self.E[ii[mine], jj[mine]] = 0.0
                flat = flat[~mine]
        added, removed = _sorted_diff(flat, self._occ)
        if added.size + removed.size == 0:
            return False
        occ = self.mask.copy()
        occ.flat[removed] = False
        occ.flat[added] = True
        diff = (added // ny, added % ny, removed // ny, removed % ny)
        return self._publish(occ, idx=(flat // ny, flat % ny), diff=diff)

    def _publish(self, occ: np.ndarray, *, idx=None, diff=None) -> bool:
        """Make the occupied cells ``occ`` the map's: its mask, cell centers, version and
        distance field (``idx``: ``(ii, jj)`` ``np.nonzero(occ)`` when the caller has it;
        ``diff``: ``(ai, aj, ri, rj)``, the cells added to and removed from the current
        mask, each in C order (as ``np.nonzero`` gives them), given when the field may be
        updated from the current one, in its buffer).
        Returns True."""
        cfg = self.config
        self.mask = occ
        ii, jj = np.nonzero(occ) if idx is None else idx
        self._occ = (ii * occ.shape[1] + jj).astype(np.int64)
        self.cells = np.column_stack([self.x0 + ii * cfg.cell, self.y0 + jj * cfg.cell])
        self.version += 1
        if ii.size == 0:
            self.field = None
            return True
        ci, cj = ii.astype(np.int64), jj.astype(np.int64)
        ri = None
        if diff is not None and self.field is not None:
            ai, aj, ri, rj = diff
        # The current field is that of the previous cells (self.field is None whenever there
        # were none): only the windows of the cells that changed are redone, while few were
        # removed (a scan changes a few cells; the update's search for the cells around a
        # removed one takes a pass over all cells per removed cell).
        if ri is not None and ri.size <= _MAX_REMOVED_INCREMENTAL:
            D = self.field.data
            _distance_field_update(D, ci, cj, ai, aj, ri, rj, cfg.cell, cfg.field_cap)
        else:
            D = np.empty_like(self.E)
            _distance_field(D, ci, cj, cfg.cell, cfg.field_cap)
        self.field = ObstacleField(data=D, x0=self.x0, y0=self.y0, h=cfg.cell,
                                   cap=cfg.field_cap)
        return True


__all__ = ["ObstacleField", "ObstacleMap", "explained", "hull_obstacle_distance"]
