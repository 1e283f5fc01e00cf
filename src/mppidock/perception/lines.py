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
import threading
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from mppidock.perception import npblas
from mppidock.perception.config import PerceptionConfig
from mppidock.perception.line_kernels import (
    _bands,
    _best_pair_line,
    _centred,
    _corner_clear,
    _drop,
    _fit_line,
    _largest_run,
    _nearest_inside,
    _ownership,
    _ransac_step,
    _refit_owned,
    _segment,
    _tls,
    _within,
)

# the fits compiled with numpy's own BLAS products where that gives numpy's numbers
# (mppidock.perception.npblas); the numpy code below otherwise
_COMPILED = npblas.AVAILABLE
_FNS = npblas.FNS
_NO_SUB = np.zeros(0, dtype=np.int64)
_RNGS = threading.local()  # per thread: seed -> (generator, its state when seeded)


def seeded_rng(seed: int) -> np.random.Generator:
    """``np.random.default_rng(seed)`` as it starts: a generator of this thread kept per
    seed, its state set back to the one seeding gave it (the same draws; seeding a new one
    takes ~30 us, a third of the line extraction on a clean scan). Valid until the next
    call with the same seed on this thread (the detection's generators are its own)."""
    kept = getattr(_RNGS, "kept", None)
    if kept is None:
        kept = _RNGS.kept = {}
    got = kept.get(seed)
    if got is None:
        rng = np.random.default_rng(seed)
        kept[seed] = (rng, rng.bit_generator.state)
        return rng
    rng, state = got
    rng.bit_generator.state = state
    return rng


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
        # (ends[1] - ends[0]) on Python floats: the same differences, less dispatch
        x0, y0, x1, y1 = self.ends.ravel().tolist()
        return float(np.hypot(x1 - x0, y1 - y0))

    @cached_property
    def midpoint(self) -> np.ndarray:
        """``(2,)`` ``0.5 (ends[0] + ends[1])`` (computed on Python floats: the same sums)."""
        x0, y0, x1, y1 = self.ends.ravel().tolist()
        return np.array([0.5 * (x0 + x1), 0.5 * (y0 + y1)])

    @cached_property
    def angle(self) -> float:
        """Direction angle [rad] in ``[0, pi)``."""
        return math.atan2(self.normal[0], -self.normal[1]) % math.pi

    def reindexed(self, by: int) -> Line:
        """The same line with ``by`` added to its inlier indices (its points placed after
        ``by`` others: ``dataclasses.replace(line, index=line.index + by)``)."""
        return Line(self.normal, self.offset, self.ends, self.count, self.sigma,
                    self.index + by, self.spread)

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
    if _COMPILED and points.shape[0] >= 2:
        n, d, sig = _tls(_FNS, np.ascontiguousarray(points, dtype=np.float64))
        return n, float(d), float(sig)
    # points.mean(axis=0) as numpy computes it (a running sum down each column, then / K)
    # and the centred points, compiled
    mean, q = _centred(np.ascontiguousarray(points, dtype=np.float64))
    # 2x2 scatter eigen-decomposition == SVD of q, cheaper
    sxx, syy, sxy = float(q[:, 0] @ q[:, 0]), float(q[:, 1] @ q[:, 1]), float(q[:, 0] @ q[:, 1])
    # direction of largest spread: angle 0.5 atan2(2 sxy, sxx - syy)
    phi = 0.5 * math.atan2(2.0 * sxy, sxx - syy)
    n = np.array([-math.sin(phi), math.cos(phi)])
    res = q @ n
    return n, float(n @ mean), float(math.sqrt(max(res @ res / len(points), 0.0)))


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
    if _COMPILED:
        return refine_lines(points, _extract_compiled(points, origin, config, rng, base, span),
                            origin, config)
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
        inl = _within(q @ nb, float(db), thr)
        if inl.size < 2:
            break
        for _refit in range(1):
            nb, db, _ = tls_fit(q[inl])
            new = _within(q @ nb, db, thr)
            if new.size < 2:
                break
            inl = new
        direction = np.array([-nb[1], nb[0]])
        run = inl[_largest_run(np.ascontiguousarray(q[inl] @ direction), config.line_max_gap)]
        q_run = q[run]
        if run.size >= 2:
            nb, db, sig = tls_fit(q_run)
        else:
            sig = 0.0
        direction = np.array([-nb[1], nb[0]])
        tt = q_run @ direction
        if run.size >= config.line_min_inliers and \
                _MAX(tt) - _MIN(tt) >= config.line_min_length:
            if nb @ origin - db < 0:  # orient the normal toward the sensor
                nb, db, direction, tt = -nb, -db, -direction, -tt
            # ends foot + min / max(tt) direction (foot = db nb) and the spread
            # sum (tt - mean)^2, numpy's numbers
            ends, spread = _segment(np.ascontiguousarray(tt), float(db * nb[0]),
                                    float(db * nb[1]), float(direction[0]),
                                    float(direction[1]))
            lines.append(Line(nb, float(db), ends, int(run.size), sig, pool[run],
                              float(spread)))
        # accepted or not, these points are spent (a rejected short run must not block others)
        pool = _drop(pool, run if run.size >= 2 else inl)
    return refine_lines(points, lines, origin, config)


def _extract_compiled(points: np.ndarray, origin: np.ndarray, config: PerceptionConfig,
                      rng: np.random.Generator, base: np.ndarray, span: np.ndarray
                      ) -> list[Line]:
    """:func:`extract_lines`' rounds, each after its draw in one compiled call
    (:func:`mppidock.perception.line_kernels._ransac_step`: the same steps and numbers)."""
    pts = np.ascontiguousarray(points, dtype=np.float64)
    org = np.ascontiguousarray(origin, dtype=np.float64)
    pool = np.arange(pts.shape[0])
    lines: list[Line] = []
    h, k = config.ransac_hypotheses, config.ransac_score_points
    for _ in range(2 * config.max_lines + 2):
        if len(lines) >= config.max_lines or pool.size < config.line_min_inliers:
            break
        u = rng.random((2, h))
        m = pool.shape[0]
        state, nb, db, ends, sig, spread, index, pool = _ransac_step(
            _FNS, pts, pool, u, base, span, config.ransac_min_pair,
            _subsample(m, k) if m > k else _NO_SUB, config.ransac_threshold,
            config.line_max_gap, config.line_min_inliers, config.line_min_length, org)
        if state == 0:
            break
        if state == 1:
            lines.append(Line(nb, float(db), ends, int(index.shape[0]), float(sig), index,
                              float(spread)))
    return lines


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
    if _COMPILED:
        nb, db, ends, sig, spread = _fit_line(_FNS, np.ascontiguousarray(q, dtype=np.float64),
                                              np.ascontiguousarray(origin, dtype=np.float64))
        return Line(nb, float(db), ends, int(q.shape[0]), float(sig), index, float(spread))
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


def _solve(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.linalg.solve(a, b)`` of a ``(2, 2)`` float matrix the caller knows to be far from
    singular and a ``(2,)`` vector: the LAPACK solve numpy's function calls, without its
    argument checks and error-state context (most of its time on a 2 x 2)."""
    return _SOLVE1(a, b, signature="dd->d")


try:  # numpy's own gufunc behind np.linalg.solve for a vector right-hand side
    from numpy.linalg import _umath_linalg

    _SOLVE1 = _umath_linalg.solve1
except (ImportError, AttributeError):  # pragma: no cover - another numpy layout

    def _SOLVE1(a, b, signature=None):  # noqa: N802 - stands in for the gufunc
        return np.linalg.solve(a, b)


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
    if _COMPILED and points.shape[0] >= 2:
        # the same products and extents, and the nearest line each point is inside, in one
        # compiled call
        points = np.ascontiguousarray(points, dtype=np.float64)
        dist, _, lo, hi, inside, owner_all, owned_all = _bands(
            _FNS, points, n, d, np.array([ln.direction for ln in lines]),
            np.array([ln.ends for ln in lines]), float(config.ransac_threshold))
    else:
        dist = np.abs(points @ n.T - d)  # (M, L)
        along = points @ np.array([ln.direction for ln in lines]).T  # (M, L)
        ends_t = [ln.ends @ ln.direction for ln in lines]
        lo = np.array([_MIN(t) for t in ends_t]) - config.ransac_threshold
        hi = np.array([_MAX(t) for t in ends_t]) + config.ransac_threshold
        # the nearest line each point is inside, corners included (for the ends)
        inside, owner_all, owned_all = _ownership(dist, along, lo, hi,
                                                  float(config.ransac_threshold))
    # near a corner (two crossing lines) the walls' returns mix: leave them out
    for i in range(len(lines)):
        for j in range(i + 1, len(lines)):
            c = float(n[i] @ n[j])
            if abs(c) > 0.7:  # closer than ~45 deg to parallel: no corner
                continue
            x = _solve(np.array([n[i], n[j]]), np.array([d[i], d[j]]))
            ti, tj = float(x @ lines[i].direction), float(x @ lines[j].direction)
            m = config.corner_tol  # the first line took the corner: the other stops short
            if lo[i] - m <= ti <= hi[i] + m and lo[j] - m <= tj <= hi[j] + m:
                _corner_clear(points, float(x[0]), float(x[1]),
                              float(config.corner_exclusion), inside, i, j)
    owner, owned = _nearest_inside(dist, inside)
    if _COMPILED:
        refit, nrm, off, ends, sig, spread, index, start = _refit_owned(
            _FNS, np.ascontiguousarray(points, dtype=np.float64), owner, owned, owner_all,
            owned_all, len(lines), config.line_min_inliers,
            np.ascontiguousarray(origin, dtype=np.float64))
        return [Line(nrm[k], float(off[k]), ends[k], int(start[k + 1] - start[k]),
                     float(sig[k]), index[start[k]:start[k + 1]], float(spread[k]))
                if refit[k] else ln for k, ln in enumerate(lines)]
    out = []
    for k, ln in enumerate(lines):
        idx = (owned & (owner == k)).nonzero()[0]
        new = (_make_line(points[idx], idx, origin)
               if idx.size >= config.line_min_inliers else None)
        if new is None:
            out.append(ln)
            continue
        # the segment still reaches into the corner: ends from all the points it owns
        ends_idx = (owned_all & (owner_all == k)).nonzero()[0]
        tt = points[ends_idx] @ new.direction
        foot = new.offset * new.normal
        ends = np.array([foot + _MIN(tt) * new.direction, foot + _MAX(tt) * new.direction])
        out.append(Line(new.normal, new.offset, ends, new.count, new.sigma, new.index,
                        new.spread))
    return out


__all__ = ["Line", "tls_fit", "extract_lines", "refine_lines", "seeded_rng"]
