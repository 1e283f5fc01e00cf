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

import numba
import numpy as np

from mppidock.config import AvoidConfig, DockConfig
from mppidock.perception.quality import isolated, local_residuals, sigma_from_residuals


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


@numba.njit(cache=True)
def _update_evidence(E, mark, seen, ox, oy, h, border, hx, hy, sx, sy, psi, angles, ranges,
                     max_range, every, margin, gain, max_level, free_factor):
    """One scan's evidence: the hit cells of the returns ``(hx, hy)`` gain ``gain`` (capped
    at ``max_level``), then every cell a freeing ray passes through and no return hit keeps
    ``free_factor`` of its evidence, each cell once per scan (the module docstring).

    ``mark`` ``(nx, ny)`` uint8 is scratch (0 untouched, 1 hit, 2 freed this scan). The
    rays only mark cells; the freed cells' evidence is scaled in one pass over the grid
    afterwards (a freed cell is never a hit cell of the same scan, so its evidence is the
    same number there as when its ray reached it): the rays' loop then reads the 1-byte
    marks alone, without a branch (measured: 1.6 -> 0.7 ms per harbour scan; the same
    evidence grid bit for bit)."""
    nx, ny = E.shape
    mark[:, :] = 0
    # v / h as v * (1 / h) where h is a power of two: the same number (both are the exact
    # quotient, rounded once), without a division in the ray loop
    inv = 1.0 / h
    pow2 = math.frexp(h)[0] == 0.5
    for q in range(hx.shape[0]):
        if pow2:
            i = int(math.floor((hx[q] - ox) * inv + 0.5))
            j = int(math.floor((hy[q] - oy) * inv + 0.5))
        else:
            i = int(math.floor((hx[q] - ox) / h + 0.5))
            j = int(math.floor((hy[q] - oy) / h + 0.5))
        if border <= i < nx - border and border <= j < ny - border:
            if mark[i, j] == 0:
                mark[i, j] = 1
                E[i, j] = min(max_level, E[i, j] + gain)
                seen[i, j] = True
    for b in range(0, angles.shape[0], every):
        r = ranges[b]
        if not math.isfinite(r):
            r = max_range
        length = r - margin
        if length <= 0.0:
            continue
        a = psi + angles[b]
        dx = math.cos(a)
        dy = math.sin(a)
        n = int(length / h)
        for m in range(n + 1):
            t = m * h
            if pow2:
                i = int(math.floor((sx + t * dx - ox) * inv + 0.5))
                j = int(math.floor((sy + t * dy - oy) * inv + 0.5))
            else:
                i = int(math.floor((sx + t * dx - ox) / h + 0.5))
                j = int(math.floor((sy + t * dy - oy) / h + 0.5))
            if i < 0 or j < 0 or i >= nx or j >= ny:
                break
            mark[i, j] |= 2 if mark[i, j] == 0 else 0
    Ef = E.ravel()
    Mf = mark.ravel()
    Vf = seen.ravel()
    for c in range(Ef.shape[0]):
        if Mf[c] == 2:
            Ef[c] *= free_factor
            Vf[c] = True


# the most removed cells for which ObstacleMap._publish updates the distance field in place
_MAX_REMOVED_INCREMENTAL = 64


@numba.njit(cache=True)
def _offset_table(h, cap):
    """``(reach, table)``: ``reach = ceil(cap / h)`` and the distance ``h sqrt(di^2 + dj^2)``
    of every offset ``(di, dj)`` within ``reach`` along each axis, ``table[di + reach,
    dj + reach]``."""
    reach = int(math.ceil(cap / h))
    w = 2 * reach + 1
    table = np.empty((w, w))  # the distance of every offset, computed once
    for a in range(w):
        for b in range(w):
            di = a - reach
            dj = b - reach
            table[a, b] = h * math.sqrt(di * di + dj * dj)
    return reach, table


@numba.njit(inline="always", cache=True)
def _stamp_window(D, table, reach, i0, j0):
    """``D = min(D, table)`` over the window of cell ``(i0, j0)`` (clipped to the grid)."""
    nx, ny = D.shape
    w = 2 * reach + 1
    a0 = max(0, reach - i0)
    a1 = min(w, nx + reach - i0)
    b0 = max(0, reach - j0)
    b1 = min(w, ny + reach - j0)
    for a in range(a0, a1):
        row = D[i0 + a - reach]
        t = table[a]
        off = j0 - reach
        for b in range(b0, b1):
            row[off + b] = min(row[off + b], t[b])


@numba.njit(cache=True)
def _distance_field(D, ci, cj, h, cap):
    """``D`` ``(nx, ny)``: at every cell the least of ``cap`` and ``h sqrt(di^2 + dj^2)``
    over the cells ``(ci, cj)`` within ``ceil(cap / h)`` cells along each axis."""
    D[:, :] = cap
    reach, table = _offset_table(h, cap)
    for q in range(ci.shape[0]):
        _stamp_window(D, table, reach, ci[q], cj[q])


@numba.njit(cache=True)
def _distance_field_update(D, ci, cj, ai, aj, ri, rj, h, cap):
    """:func:`_distance_field` of the cells ``(ci, cj)`` from ``D``, that of an earlier set
    of cells, where ``(ai, aj)`` are the cells added since and ``(ri, rj)`` those removed
    (the same numbers: a value is the least of the same offsets' distances). A removed
    cell's window is reset to ``cap`` and stamped again by every cell within twice the
    reach of it (all that reach into that window); the added cells are stamped."""
    nx, ny = D.shape
    reach, table = _offset_table(h, cap)
    for q in range(ri.shape[0]):
        i0 = ri[q]
        j0 = rj[q]
        for i in range(max(0, i0 - reach), min(nx, i0 + reach + 1)):
            for j in range(max(0, j0 - reach), min(ny, j0 + reach + 1)):
                D[i, j] = cap
    if ri.shape[0]:
        for q in range(ci.shape[0]):
            for r in range(ri.shape[0]):
                if abs(ci[q] - ri[r]) <= 2 * reach and abs(cj[q] - rj[r]) <= 2 * reach:
                    _stamp_window(D, table, reach, ci[q], cj[q])
                    break
    for q in range(ai.shape[0]):
        _stamp_window(D, table, reach, ai[q], aj[q])


@numba.njit(cache=True)
def _occupied(E, level, occ):
    """``occ[:] = E >= level``; returns the indices of the occupied cells in C order (as
    ``np.nonzero(occ)`` orders them)."""
    nx, ny = E.shape
    n = 0
    for i in range(nx):
        for j in range(ny):
            v = E[i, j] >= level
            occ[i, j] = v
            if v:
                n += 1
    ii = np.empty(n, dtype=np.int64)
    jj = np.empty(n, dtype=np.int64)
    k = 0
    for i in range(nx):
        for j in range(ny):
            if occ[i, j]:
                ii[k] = i
                jj[k] = j
                k += 1
    return ii, jj


@numba.njit(cache=True)
def _mask_diff(new, old):
    """The cells set in ``new`` and not ``old`` ``(ai, aj)`` and those set in ``old`` and not
    ``new`` ``(ri, rj)``, each in C order (as ``np.nonzero`` orders them), of two C-ordered
    bool grids of one shape. The grids are compared 8 cells (one 64-bit word) at a time and
    only the words that differ are looked into (a scan changes a few cells of 130 000)."""
    nf = new.ravel()
    of = old.ravel()
    n = nf.shape[0]
    ny = new.shape[1]
    nw = n // 8
    w_new = nf[: 8 * nw].view(np.uint64)
    w_old = of[: 8 * nw].view(np.uint64)
    # The cells to look at, as ranges: the differing words, then the cells past the last
    # whole word.
    starts = np.empty(nw + 1, dtype=np.int64)
    m = 0
    for w in range(nw):
        starts[m] = 8 * w
        m += w_new[w] != w_old[w]
    starts[m] = 8 * nw
    # at most every cell looked at differs
    bound = min(n, 8 * m + (n - 8 * nw))
    ai = np.empty(bound, dtype=np.int64)
    aj = np.empty(bound, dtype=np.int64)
    ri = np.empty(bound, dtype=np.int64)
    rj = np.empty(bound, dtype=np.int64)
    a = 0
    r = 0
    for q in range(m + 1):
        for c in range(starts[q], starts[q] + 8 if q < m else n):
            if nf[c] != of[c]:
                if nf[c]:
                    ai[a] = c // ny
                    aj[a] = c % ny
                    a += 1
                else:
                    ri[r] = c // ny
                    rj[r] = c % ny
                    r += 1
    return ai[:a].copy(), aj[:a].copy(), ri[:r].copy(), rj[:r].copy()


@numba.njit(cache=True)
def _neighbor_counts(px, py, query, radius):
    """For every ``k`` in ``query``: the points ``(px, py)`` (itself included) at squared
    distance ``(px - px[k])^2 + (py - py[k])^2 <= radius^2``, summed in that order (as
    scipy's ``cKDTree.query_ball_point(..., return_length=True)`` counts them, p = 2).
    Points are binned in square cells a little wider than ``radius``, so every point within
    ``radius`` lies in the 3 x 3 cells about the query's."""
    n = px.shape[0]
    out = np.zeros(query.shape[0], dtype=np.int64)
    if n == 0:
        return out
    r2 = radius * radius
    size = radius * 1.001
    xmin = px.min()
    ymin = py.min()
    nbx = int((px.max() - xmin) / size) + 1
    nby = int((py.max() - ymin) / size) + 1
    cell = np.empty(n, dtype=np.int64)
    for k in range(n):
        cell[k] = int((px[k] - xmin) / size) * nby + int((py[k] - ymin) / size)
    start = np.zeros(nbx * nby + 1, dtype=np.int64)
    for k in range(n):
        start[cell[k] + 1] += 1
    for c in range(nbx * nby):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    order = np.empty(n, dtype=np.int64)
    for k in range(n):
        order[fill[cell[k]]] = k
        fill[cell[k]] += 1
    for qi in range(query.shape[0]):
        k = query[qi]
        cx = int((px[k] - xmin) / size)
        cy = int((py[k] - ymin) / size)
        c = 0
        for bx in range(max(0, cx - 1), min(nbx, cx + 2)):
            for by in range(max(0, cy - 1), min(nby, cy + 2)):
                b = bx * nby + by
                for p in range(start[b], start[b + 1]):
                    m = order[p]
                    dx = px[m] - px[k]
                    dy = py[m] - py[k]
                    if dx * dx + dy * dy <= r2:
                        c += 1
        out[qi] = c
    return out


def dock_radius(dock: DockConfig) -> float:
    """[m] the nominal U's circumradius about its center (to the outer wall corners)."""
    t = dock.wall_thickness
    return math.hypot(dock.depth / 2 + t, dock.width / 2 + t)


def explained(points: np.ndarray, dock_pose, dock: DockConfig, tol: float) -> np.ndarray:
    """``(N,)`` bool: world ``points`` the berth estimated at ``dock_pose`` explains: within
    ``tol`` [m] of its nominal wall boxes, or of the disc the U fills about the estimated
    center (:func:`dock_radius`: whatever its orientation, so a partial estimate turned the
    wrong way still explains its own walls). ``None``: nothing is explained."""
    from mppidock.control.field import wall_clearance

    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    if dock_pose is None or pts.shape[0] == 0:
        return np.zeros(pts.shape[0], dtype=bool)
    c, s = math.cos(dock_pose[2]), math.sin(dock_pose[2])
    dx, dy = pts[:, 0] - dock_pose[0], pts[:, 1] - dock_pose[1]
    r = np.hypot(dx, dy)
    near = r < dock_radius(dock) + tol
    # Every wall box lies within ``reach`` of the center, well inside the disc (its radius
    # takes the whole wall thickness beyond the corners, ``reach`` half of it): a point
    # outside the disc's tol band is then farther than tol from every wall box too, and only
    # the points of a shell thinner than that margin (none, but for rounding) need the
    # boxes' clearance; it is the same number for a point whichever others come with it.
    ht = dock.wall_thickness / 2
    reach = math.hypot(dock.depth / 2 + ht, dock.width / 2 + ht)
    cand = np.flatnonzero(~near & (r < reach + tol + 1e-6))
    if cand.size == 0:
        return near
    ldx, ldy = dx[cand], dy[cand]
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
        self.version = 0  # bumps whenever the obstacle cells change
        self.seen: np.ndarray | None = None
        self.last_scan = None

    @property
    def occupied(self) -> bool:
        """True when the map holds at least one obstacle cell."""
        return self.cells.shape[0] > 0

    def _place(self, x: float, y: float) -> None:
        cfg = self.config
        n = int(round(2 * cfg.half_extent / cfg.cell)) + 1
        self.E = np.zeros((n, n))
        self._mark = np.zeros((n, n), dtype=np.uint8)
        self.x0 = x - cfg.half_extent
        self.y0 = y - cfg.half_extent
        self.mask = np.zeros((n, n), dtype=bool)
        self.seen = np.zeros((n, n), dtype=bool)  # cells a ray has crossed or hit (search)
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
        self.seen = shifted(self.seen, False)
        b = self._border
        a = self.E
        a[:b, :] = 0.0
        a[-b:, :] = 0.0
        a[:, :b] = 0.0
        a[:, -b:] = 0.0
        self.x0 += di * cfg.cell
        self.y0 += dj * cfg.cell
        return self._publish(self.E >= cfg.occupied_level, reuse=False)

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
        if dt > 0.0:
            self.E *= 0.5 ** (dt / cfg.half_life_s)
        from mppidock.control.mppi import dock_pose as pose_of

        dock_pose = pose_of(estimate)
        pts = scan.points_world()
        tol, sigma = self._explain_tol(scan, estimate)
        keep = ~explained(pts, dock_pose, self.dock, tol)
        # spray: a return with no return of a similar range on the beams beside it
        ranges = np.asarray(scan.ranges, float)
        keep &= ~isolated(ranges, sigma)[np.isfinite(ranges)]
        if cfg.min_neighbors > 0 and keep.any():
            # neighbours among all of the scan's returns (the point itself counts once)
            q = np.flatnonzero(keep)
            near = _neighbor_counts(np.ascontiguousarray(pts[:, 0]),
                                    np.ascontiguousarray(pts[:, 1]), q,
                                    float(cfg.neighbor_radius))
            keep[q[near <= cfg.min_neighbors]] = False
        pts = np.ascontiguousarray(pts[keep])
        self.last_scan = scan
        _update_evidence(self.E, self._mark, self.seen, self.x0, self.y0, cfg.cell,
                         self._border, pts[:, 0].copy(), pts[:, 1].copy(), float(pose[0]),
                         float(pose[1]), float(pose[2]), np.asarray(scan.angles, float),
                         np.asarray(scan.ranges, float), float(scan.max_range),
                         cfg.free_every, cfg.free_margin, cfg.hit_gain, cfg.max_level,
                         cfg.free_factor)
        occ = np.empty(self.E.shape, dtype=bool)
        ii, jj = _occupied(self.E, float(cfg.occupied_level), occ)
        if dock_pose is not None and ii.size:
            centers = np.column_stack([self.x0 + ii * cfg.cell, self.y0 + jj * cfg.cell])
            mine = explained(centers, dock_pose, self.dock, tol + cfg.cell / 2)
            if mine.any():
                self.E[ii[mine], jj[mine]] = 0.0
                occ[ii[mine], jj[mine]] = False
                ii, jj = ii[~mine], jj[~mine]
        diff = _mask_diff(occ, self.mask)
        if diff[0].size + diff[2].size == 0:
            return False
        return self._publish(occ, reuse=True, idx=(ii, jj), diff=diff)

    def _publish(self, occ: np.ndarray, *, reuse: bool, idx=None, diff=None) -> bool:
        """Make the occupied cells ``occ`` the map's: its mask, cell centers, version and
        distance field (``reuse``: from the current field, in its buffer; ``idx``:
        ``(ii, jj)`` ``np.nonzero(occ)`` and ``diff``: :func:`_mask_diff` of ``occ`` and the
        current mask, when the caller has them). Returns True."""
        cfg = self.config
        old = self.mask
        self.mask = occ
        ii, jj = np.nonzero(occ) if idx is None else idx
        self.cells = np.column_stack([self.x0 + ii * cfg.cell, self.y0 + jj * cfg.cell])
        self.version += 1
        if ii.size == 0:
            self.field = None
            return True
        ci, cj = ii.astype(np.int64), jj.astype(np.int64)
        ri = None
        if reuse and self.field is not None:
            ai, aj, ri, rj = _mask_diff(occ, old) if diff is None else diff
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
