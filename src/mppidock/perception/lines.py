"""Wall lines in normal form ``n . p = d`` by vectorised RANSAC and a total-least-squares refit.

``y = m x + c`` cannot represent a wall parallel to the y axis (docs/perception.md); the normal
form can. Lines are extracted one after another: the best-supported hypothesis wins, its
inliers are refit by total least squares (the principal axis of the centred points, i.e. the
SVD, computed in closed form for 2-D), split at gaps along the line, and the largest
contiguous run is kept as a finite wall segment; its points leave the pool and the next line
is sought. Finally every line is refit on the points nearest to it, corners left out
(:func:`refine_lines`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numba
import numpy as np

from mppidock.perception.config import PerceptionConfig


class cached_property:  # noqa: N801 - named as the functools one it replaces
    """``functools.cached_property`` without its lock (Python 3.11 takes one on every first
    read, a large part of the cost of the many short-lived lines a scan makes): computed on
    first access, then found in the instance's ``__dict__``."""

    def __init__(self, fn):
        self.fn = fn
        self.name = fn.__name__
        self.__doc__ = fn.__doc__

    def __set_name__(self, owner, name):
        self.name = name

    def __get__(self, obj, cls=None):
        if obj is None:
            return self
        v = obj.__dict__[self.name] = self.fn(obj)
        return v


@dataclass(frozen=True)
class Line:
    """A fitted finite wall segment.

    Attributes
    ----------
    normal : ndarray, shape (2,)
        Unit normal, pointing toward the sensor.
    offset : float
        ``d`` in ``n . p = d`` [m].
    ends : ndarray, shape (2, 2)
        Segment end points on the line [m] (extreme inlier projections), ordered along
        ``direction``.
    count : int
        Inliers.
    sigma : float
        RMS perpendicular residual of the inliers [m].
    index : ndarray, shape (count,)
        Inlier indices into the points the line was fitted to.
    spread : float
        Sum of the inliers' squared deviations along the line [m^2]; ``spread / sigma^2`` is
        the information on the line's direction [1/rad^2].
    """

    normal: np.ndarray
    offset: float
    ends: np.ndarray
    count: int
    sigma: float
    index: np.ndarray
    spread: float = 0.0

    @cached_property
    def direction(self) -> np.ndarray:
        """``(2,)`` unit direction ``(-ny, nx)``."""
        return np.array([-self.normal[1], self.normal[0]])

    @cached_property
    def length(self) -> float:
        """Segment length [m]."""
        return float(np.hypot(*(self.ends[1] - self.ends[0])))

    @cached_property
    def midpoint(self) -> np.ndarray:
        return 0.5 * (self.ends[0] + self.ends[1])

    @cached_property
    def angle(self) -> float:
        """Direction angle [rad] in ``[0, pi)``."""
        return math.atan2(self.normal[0], -self.normal[1]) % math.pi

    def shifted(self, delta: float) -> Line:
        """The parallel line ``delta`` [m] along ``-normal`` (away from the sensor)."""
        return Line(self.normal, self.offset - delta, self.ends - delta * self.normal,
                    self.count, self.sigma, self.index, self.spread)


def tls_fit(points: np.ndarray) -> tuple[np.ndarray, float, float]:
    """Total-least-squares line through ``(K, 2)`` points (K >= 2).

    Returns
    -------
    normal : ndarray, shape (2,)
        Unit normal (smallest right-singular vector of the centred points).
    offset : float
        ``d = n . mean``.
    sigma : float
        RMS perpendicular residual [m].
    """
    # points.mean(axis=0), as numpy computes it (the sum over the axis, then / K)
    mean = np.add.reduce(points, axis=0) / points.shape[0]
    q = points - mean
    # 2x2 scatter eigen-decomposition == SVD of q, cheaper
    sxx, syy, sxy = float(q[:, 0] @ q[:, 0]), float(q[:, 1] @ q[:, 1]), float(q[:, 0] @ q[:, 1])
    # direction of largest spread: angle 0.5 atan2(2 sxy, sxx - syy)
    phi = 0.5 * math.atan2(2.0 * sxy, sxx - syy)
    n = np.array([-math.sin(phi), math.cos(phi)])
    res = q @ n
    return n, float(n @ mean), float(math.sqrt(max(res @ res / len(points), 0.0)))


@numba.njit(cache=True)
def _best_pair_line(q, u, base, span, min_pair, sub, thr):  # pragma: no cover - compiled
    """The RANSAC round of :func:`extract_lines`, compiled: hypothesis ``k`` is the line
    through points ``i = floor(u[0, k] m)`` and ``j = i + base[k] + floor(u[1, k] span[k])``
    (``j = i + floor(u[1, k] m)`` where ``base[k] < 0``), modulo ``m``; pairs closer than
    ``min_pair`` are invalid. Each is scored by the points of ``sub`` within ``thr`` of it.
    Returns ``(k, score, nx, ny, d)`` of the first best one (``k = -1``: none valid)."""
    m = q.shape[0]
    best = -1
    top = -1
    bx = by = bd = 0.0
    for k in range(u.shape[1]):
        i = np.int64(u[0, k] * m)
        step = np.int64(u[1, k] * span[k]) + base[k]
        if step < 0:
            step = np.int64(u[1, k] * m)
        j = (i + step) % m
        ex = q[j, 0] - q[i, 0]
        ey = q[j, 1] - q[i, 1]
        length = np.hypot(ex, ey)
        if not length >= min_pair:
            continue
        nx = -ey / length
        ny = ex / length
        d = nx * q[i, 0] + ny * q[i, 1]
        c = 0
        for p in range(sub.shape[0]):
            if abs(sub[p, 0] * nx + sub[p, 1] * ny - d) < thr:
                c += 1
        if c > top:
            best, top, bx, by, bd = k, c, nx, ny, d
    return best, top, bx, by, bd


@numba.njit(cache=True)
def _largest_run(t: np.ndarray, max_gap: float) -> np.ndarray:  # pragma: no cover - compiled
    """Positions (into ``t``) of the largest run of sorted-adjacent values without a gap
    (the first of equally long ones)."""
    order = np.argsort(t, kind="mergesort")  # stable
    best_start = 0
    best_len = 0
    start = 0
    for q in range(1, t.shape[0] + 1):
        if q == t.shape[0] or t[order[q]] - t[order[q - 1]] > max_gap:
            if q - start > best_len:
                best_start, best_len = start, q - start
            start = q
    return order[best_start:best_start + best_len]


def extract_lines(points: np.ndarray, origin: np.ndarray, config: PerceptionConfig,
                  rng: np.random.Generator) -> list[Line]:
    """Sequentially extract up to ``config.max_lines`` wall segments from ``(M, 2)`` points.

    Parameters
    ----------
    points : ndarray, shape (M, 2)
        Points in beam order (neighbouring beams are neighbours here; two thirds of the
        hypotheses pair a point with a nearby one in this order, which finds sparse grazing
        walls).
    origin : ndarray, shape (2,)
        Sensor position, to orient each normal toward the sensor.
    rng : numpy.random.Generator
        Source of the hypotheses (seeded by the caller: results are deterministic).

    Returns
    -------
    list of Line
        Best-supported first, each refit by :func:`refine_lines`.
    """
    thr = config.ransac_threshold
    pool = np.arange(points.shape[0])
    lines: list[Line] = []
    h = config.ransac_hypotheses
    base, span = _pair_layout(h)
    for _ in range(2 * config.max_lines + 2):
        if len(lines) >= config.max_lines or pool.size < config.line_min_inliers:
            break
        q = points[pool]
        m = q.shape[0]
        u = rng.random((2, h))
        if m > config.ransac_score_points:
            sub = q[_subsample(m, config.ransac_score_points)]
        else:
            sub = q
        best, top, nb0, nb1, db = _best_pair_line(q, u, base, span, config.ransac_min_pair,
                                                  sub, thr)
        if best < 0:
            break  # no pair far enough apart
        if top * (m / sub.shape[0]) < config.line_min_inliers:
            break  # nothing line-like left
        nb = np.array([nb0, nb1])
        inl = np.flatnonzero(np.abs(q @ nb - db) < thr)
        if inl.size < 2:
            break
        for _refit in range(1):
            nb, db, _ = tls_fit(q[inl])
            new = np.flatnonzero(np.abs(q @ nb - db) < thr)
            if new.size < 2:
                break
            inl = new
        direction = np.array([-nb[1], nb[0]])
        run = inl[_largest_run(np.ascontiguousarray(q[inl] @ direction), config.line_max_gap)]
        if run.size >= 2:
            nb, db, sig = tls_fit(q[run])
        else:
            sig = 0.0
        direction = np.array([-nb[1], nb[0]])
        tt = q[run] @ direction
        if run.size >= config.line_min_inliers and tt.max() - tt.min() >= config.line_min_length:
            if nb @ origin - db < 0:  # orient the normal toward the sensor
                nb, db, direction, tt = -nb, -db, -direction, -tt
            foot = db * nb
            ends = np.array([foot + tt.min() * direction, foot + tt.max() * direction])
            spread = float(np.sum((tt - tt.mean()) ** 2))
            lines.append(Line(nb, float(db), ends, int(run.size), sig, pool[run], spread))
        # accepted or not, these points are spent (a rejected short run must not block others)
        keep = np.ones(m, dtype=bool)
        keep[run if run.size >= 2 else inl] = False
        pool = pool[keep]
    return refine_lines(points, lines, origin, config)


@lru_cache(maxsize=8)
def _pair_layout(h: int) -> tuple[np.ndarray, np.ndarray]:
    """``(base, span)`` of :func:`extract_lines`' ``h`` hypotheses (read-only): a third of
    the pairs are beam-order neighbours 1-6 apart (sparse grazing walls), a third 2-40 apart
    (dense walls), a third anywhere in the pool: offset = base + floor(u span), base -1
    marking "anywhere"."""
    third = h // 3
    base = np.concatenate([np.full(h - 2 * third, 1), np.full(third, 2), np.full(third, -1)])
    span = np.concatenate([np.full(h - 2 * third, 6), np.full(third, 39), np.zeros(third)])
    base.flags.writeable = False
    span.flags.writeable = False
    return base, span


@lru_cache(maxsize=1024)
def _subsample(m: int, k: int) -> np.ndarray:
    """``(k,)`` the indices of ``k`` points spread evenly over ``m`` (read-only)."""
    idx = np.linspace(0, m - 1, k).astype(np.int64)
    idx.flags.writeable = False
    return idx


def _make_line(q: np.ndarray, index: np.ndarray, origin: np.ndarray) -> Line | None:
    """TLS line through points ``q (K, 2)`` (their indices ``index``), normal toward
    ``origin``."""
    if q.shape[0] < 2:
        return None
    nb, db, sig = tls_fit(q)
    if nb @ origin - db < 0:
        nb, db = -nb, -db
    direction = np.array([-nb[1], nb[0]])
    tt = q @ direction
    foot = db * nb
    ends = np.array([foot + _MIN(tt) * direction, foot + _MAX(tt) * direction])
    # tt.mean() and np.sum as numpy computes them (sum, then / K), without their dispatch
    return Line(nb, float(db), ends, int(q.shape[0]), sig, index,
                float(_SUM((tt - _SUM(tt) / tt.shape[0]) ** 2)))


_MIN, _MAX, _SUM = np.minimum.reduce, np.maximum.reduce, np.add.reduce


@numba.njit(cache=True)
def _ownership(dist, along, lo, hi, thr):  # pragma: no cover - compiled
    """:func:`refine_lines`' bands: ``inside (M, L)`` (within ``thr`` of line ``k`` and
    between ``lo[k]`` and ``hi[k]`` along it) and, per point, the nearest line it is inside
    (the first of equally near ones; 0 when none) and whether there is one, as
    ``np.argmin(np.where(inside, dist, inf), axis=1)`` and ``isfinite`` of that minimum."""
    m_n, l_n = dist.shape
    inside = np.empty((m_n, l_n), dtype=np.bool_)
    for p in range(m_n):
        for k in range(l_n):
            inside[p, k] = dist[p, k] < thr and along[p, k] >= lo[k] and along[p, k] <= hi[k]
    owner, owned = _nearest_inside(dist, inside)
    return inside, owner, owned


@numba.njit(cache=True)
def _nearest_inside(dist, inside):  # pragma: no cover - compiled
    m_n, l_n = dist.shape
    owner = np.zeros(m_n, dtype=np.int64)
    owned = np.zeros(m_n, dtype=np.bool_)
    for p in range(m_n):
        best = np.inf
        for k in range(l_n):
            if inside[p, k] and dist[p, k] < best:
                best = dist[p, k]
                owner[p] = k
        owned[p] = best < np.inf
    return owner, owned


def refine_lines(points: np.ndarray, lines: list[Line], origin: np.ndarray,
                 config: PerceptionConfig) -> list[Line]:
    """Refit every line on the points nearer to it than to any other line.

    Sequential extraction lets the first line keep the points of its neighbours near a
    corner (they are inside its band); up close those are many and tilt the fit. Here each
    point inside a line's band and along its segment (plus the gap allowance) goes to the
    nearest line only, returns within ``corner_exclusion`` of where two crossing lines meet go
    to neither, and each line is refit by TLS on its share.
    """
    if not lines:
        return lines
    n = np.array([ln.normal for ln in lines])  # (L, 2)
    d = np.array([ln.offset for ln in lines])
    dist = np.abs(points @ n.T - d)  # (M, L)
    along = points @ np.array([ln.direction for ln in lines]).T  # (M, L)
    lo = np.array([min(ln.ends @ ln.direction) for ln in lines]) - config.ransac_threshold
    hi = np.array([max(ln.ends @ ln.direction) for ln in lines]) + config.ransac_threshold
    # the nearest line each point is inside, corners included (for the ends)
    inside, owner_all, owned_all = _ownership(dist, along, lo, hi,
                                              float(config.ransac_threshold))
    # near a corner (two crossing lines) the walls' returns mix: leave them out
    for i in range(len(lines)):
        for j in range(i + 1, len(lines)):
            c = float(n[i] @ n[j])
            if abs(c) > 0.7:  # closer than ~45 deg to parallel: no corner
                continue
            x = np.linalg.solve(np.array([n[i], n[j]]), np.array([d[i], d[j]]))
            ti, tj = float(x @ lines[i].direction), float(x @ lines[j].direction)
            m = config.corner_tol  # the first line took the corner: the other stops short
            if lo[i] - m <= ti <= hi[i] + m and lo[j] - m <= tj <= hi[j] + m:
                near = np.hypot(*(points - x).T) < config.corner_exclusion
                inside[near, i] = inside[near, j] = False
    owner, owned = _nearest_inside(dist, inside)
    out = []
    for k, ln in enumerate(lines):
        idx = np.flatnonzero(owned & (owner == k))
        new = (_make_line(points[idx], idx, origin)
               if idx.size >= config.line_min_inliers else None)
        if new is None:
            out.append(ln)
            continue
        # the segment still reaches into the corner: ends from all the points it owns
        ends_idx = np.flatnonzero(owned_all & (owner_all == k))
        tt = points[ends_idx] @ new.direction
        foot = new.offset * new.normal
        ends = np.array([foot + _MIN(tt) * new.direction, foot + _MAX(tt) * new.direction])
        out.append(Line(new.normal, new.offset, ends, new.count, new.sigma, new.index,
                        new.spread))
    return out


def cut_long_lines(points: np.ndarray, lines: list[Line], max_len: float, origin: np.ndarray,
                   config: PerceptionConfig, min_gap: float = 0.2) -> list[Line]:
    """``lines`` and, for each line longer than ``max_len`` [m], its parts on either side of
    its widest gap along the line (docs/perception.md, "Walls continued by something
    else").

    A wall's line picks up whatever lies within the inlier band beyond its end, across any
    gap narrower than ``line_max_gap``: the end face of a boat moored beside the berth, a
    quay's face just behind a side wall. The line is then longer than any wall of the U and
    no reading may use it. Cut where its returns leave the widest gap (at least ``min_gap``
    and 3 times the median spacing of its returns, so a wall's own beam spacing, wide at a
    grazing view, is not taken for one), each part with ``line_min_inliers`` returns and
    ``line_min_length`` is a wall candidate of its own (refit by TLS, at most two cuts
    deep); the long line stays in the list (no reading uses it).
    """
    out = list(lines)
    todo = [(ln, 0) for ln in lines if ln.length > max_len]
    while todo:
        ln, depth = todo.pop()
        # the returns in the line's band between its ends (its ends reach into corners whose
        # returns its fit leaves out: refine_lines)
        te = ln.ends @ ln.direction
        t_all = points @ ln.direction
        band = np.flatnonzero((np.abs(points @ ln.normal - ln.offset) < config.ransac_threshold)
                              & (t_all >= te.min() - 1e-9) & (t_all <= te.max() + 1e-9))
        q = points[band]
        t = t_all[band]
        order = np.argsort(t, kind="stable")
        gaps = np.diff(t[order])
        if gaps.size < 2:
            continue
        k = int(np.argmax(gaps))
        if gaps[k] < max(min_gap, 3.0 * float(np.median(gaps))):
            continue
        for part in (order[:k + 1], order[k + 1:]):
            if part.size < config.line_min_inliers:
                continue
            new = _make_line(q[part], band[part], origin)
            if new is None or new.length < config.line_min_length:
                continue
            out.append(new)
            if new.length > max_len and depth < 1:
                todo.append((new, depth + 1))
    return out


def _short_pairs(lines: list[Line], max_len: float):
    """Every pair ``(i, j, line_i, line_j, da)``, ``i < j``, of lines no longer than
    ``max_len`` [m], with ``da`` their direction difference wrapped to ``[-pi/2, pi/2)``
    [rad] (a line has no sense)."""
    n = len(lines)
    for i in range(n):
        li = lines[i]
        if li.length > max_len:
            continue
        for j in range(i + 1, n):
            lj = lines[j]
            if lj.length > max_len:
                continue
            yield i, j, li, lj, (li.angle - lj.angle + math.pi / 2) % math.pi - math.pi / 2


def join_collinear(points: np.ndarray, lines: list[Line], max_len: float, origin: np.ndarray,
                   config: PerceptionConfig) -> list[Line]:
    """``lines`` and one line through each pair of them that are pieces of one straight
    wall (docs/perception.md, "Walls seen in pieces").

    Something in front of a wall (a boat moored beside the berth, seen between the sensor
    and the side wall) hides part of it: the wall's returns fall apart into collinear runs
    split at the shadow, each shorter than the wall. Two lines are joined when they are
    parallel within ``parallel_tol``, each one's midpoint within ``ransac_threshold`` of the
    other's line, and together no longer than ``max_len`` [m] (a wall of the U); the joined
    line is the TLS fit of both runs' returns. The pieces stay in the list.
    """
    out = list(lines)
    for _, _, li, lj, da in _short_pairs(lines, max_len):
        if abs(da) > config.parallel_tol:
            continue
        if abs(float(li.normal @ lj.midpoint) - li.offset) > config.ransac_threshold or \
                abs(float(lj.normal @ li.midpoint) - lj.offset) > config.ransac_threshold:
            continue
        t = np.concatenate([li.ends @ li.direction, lj.ends @ li.direction])
        if float(t.max() - t.min()) > max_len:
            continue
        idx = np.unique(np.concatenate([li.index, lj.index]))
        new = _make_line(points[idx], idx, origin)
        if new is not None:
            out.append(new)
    return out


def _direction_var(line: Line, config: PerceptionConfig) -> float:
    """Variance [rad^2] of a TLS line's direction: ``sigma^2 / sum (t - mean t)^2`` over its
    returns' positions ``t`` along it (the residual at least ``tls_sigma_floor``)."""
    sig = max(line.sigma, config.tls_sigma_floor)
    return sig * sig / max(line.spread, 1e-9)


def _trimmed_refits(points: np.ndarray, line: Line, ref: Line, origin: np.ndarray,
                    config: PerceptionConfig) -> list[Line]:
    """``line`` refit on the runs of its returns, from either end along it, that lie along
    ``ref``'s direction: ordered along ``ref``, the longest prefix and the longest suffix
    whose offsets along ``ref``'s normal scatter (RMS about their mean) by at most 1.5 x
    ``ref``'s own residual (at least ``tls_sigma_floor``); the TLS line through each that
    has at least ``line_min_inliers`` returns and leaves out at least as many, which lie off
    it across ``ref`` by more than ``ransac_threshold / 2`` on average (a second surface, not
    a wall's own scatter or a corner's last returns)."""
    p = points[line.index]
    order = np.argsort(p @ ref.direction, kind="stable")
    r = (p @ ref.normal)[order]
    m = r.shape[0]
    lim = (1.5 * max(ref.sigma, config.tls_sigma_floor)) ** 2
    k = np.arange(1, m + 1)
    out: list[Line] = []
    for flip in (False, True):
        rr = r[::-1] if flip else r
        c1, c2 = np.cumsum(rr), np.cumsum(rr * rr)
        ok = np.nonzero(c2 / k - (c1 / k) ** 2 <= lim)[0]
        n_keep = int(ok[-1]) + 1 if ok.size else 0
        if n_keep < config.line_min_inliers or m - n_keep < config.line_min_inliers:
            continue
        keep = order[m - n_keep:] if flip else order[:n_keep]
        kept, dropped = (rr[:n_keep], rr[n_keep:])
        if abs(float(dropped.mean()) - float(kept.mean())) <= config.ransac_threshold / 2:
            continue  # the rest drifts off gradually: no second surface beyond the wall
        idx = np.sort(line.index[keep])
        new = _make_line(points[idx], idx, origin)
        if new is not None:
            out.append(new)
    return out


def refit_near_parallel(points: np.ndarray, lines: list[Line], width: float, thickness: float,
                        max_len: float, origin: np.ndarray, config: PerceptionConfig
                        ) -> list[tuple[int, int, Line, Line]]:
    """Side-wall pairs that miss the parallel test narrowly, refit on their overlap
    (docs/perception.md, "Side walls tilted by a moored boat").

    A boat moored just past the berth's open face, in line with a side wall, is in that
    wall's inlier band: the wall's line takes the boat's returns and tilts toward it, and the
    two side walls then miss ``parallel_tol``. For two lines (each no longer than
    ``max_len`` [m]) whose directions differ by more than ``parallel_tol`` but at most twice
    it, whose center lines (faces moved ``thickness / 2`` [m] away from the sensor) are
    ``width`` [m] apart within ``width_tol``, each is refit by TLS on only its own returns
    that lie along the stretch both lines cover (the walls' common extent along their mean
    direction; a boat past the open face lies beyond the other wall's end). The pair is
    returned, as ``(i, j, line_i, line_j)``, when both refits keep ``line_min_inliers``
    returns and are then parallel within ``parallel_tol``. The original lines stay.
    """
    out: list[tuple[int, int, Line, Line]] = []
    tol = config.parallel_tol
    ht = thickness / 2
    for i, j, li, lj, da in _short_pairs(lines, max_len):
        if abs(da) > 2.0 * tol or abs(da) <= 3.0 * math.sqrt(
                _direction_var(li, config) + _direction_var(lj, config)):
            continue
        ci, cj = li.shifted(ht), lj.shifted(ht)
        sep = 0.5 * (abs(float(ci.normal @ cj.midpoint) - ci.offset)
                     + abs(float(cj.normal @ ci.midpoint) - cj.offset))
        if abs(sep - width) > config.width_tol:
            continue
        pairs = [(a, lj) for a in _trimmed_refits(points, li, lj, origin, config)]
        pairs += [(li, b) for b in _trimmed_refits(points, lj, li, origin, config)]
        for a, b in pairs:
            db = (a.angle - b.angle + math.pi / 2) % math.pi - math.pi / 2
            if abs(db) <= tol:
                out.append((i, j, a, b))
    return out


__all__ = ["Line", "tls_fit", "refit_near_parallel", "extract_lines", "refine_lines",
           "cut_long_lines", "join_collinear"]
