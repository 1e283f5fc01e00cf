"""Wall lines after extraction: cut where one runs on into something else, joined where a
wall was seen in pieces, refit where a moored boat tilted one (docs/perception.md, "Walls
continued by something else", "Walls seen in pieces", "Side walls tilted by a moored
boat"). The lines themselves and their extraction: :mod:`mppidock.perception.lines`.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from mppidock.npsum import pairwise_sum
from mppidock.perception import npblas
from mppidock.perception.config import PerceptionConfig
from mppidock.perception.lines import Line, _make_line
from mppidock.perception.npblas import matvec2

# band_returns and the step search compiled with numpy's own products (npblas) where that
# gives numpy's numbers; the numpy code below otherwise
_COMPILED = npblas.AVAILABLE
_FNS = npblas.FNS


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
        # returns its fit leaves out: refine_lines), in order along it
        idx, t = band_returns(points, ln, config)
        gaps = np.diff(t)
        if gaps.size < 2:
            continue
        # two surfaces one beside the other (a boat's face flush with a wall's): its parts
        # too, whether or not a gap cuts it
        for new in step_parts(points, ln, origin, config, idx) or ():
            out.append(new)
            if new.length > max_len and depth < 1:
                todo.append((new, depth + 1))
        k = int(np.argmax(gaps))
        if gaps[k] < max(min_gap, 3.0 * float(np.median(gaps))):
            continue
        for part in (idx[:k + 1], idx[k + 1:]):
            if part.size < config.line_min_inliers:
                continue
            new = _make_line(points[part], part, origin)
            if new is None or new.length < config.line_min_length:
                continue
            out.append(new)
            if new.length > max_len and depth < 1:
                todo.append((new, depth + 1))
    return out


# -, the F statistic (two TLS lines against one, 3 more parameters) from which a line longer
# than any wall of the U is taken for two surfaces, one beside the other, and cut at the
# step (docs/perception.md, "A wall continued by a surface beside it"). Chosen: on the
# benchmark's lines longer than a wall (100 cases per condition) a straight surface's best
# split gives 1-8 (7-8 m walls of the no_dock_shapes Us <= 7.8, quays 2 m behind <= 7.1);
# back walls continued by flush boats 23-120
STEP_F = 20.0


def _tls_rss(n, sx, sy, sxx, sxy, syy):
    """TLS residual sums of squares (the scatter's smaller eigenvalue) from running sums."""
    mx, my = sx / n, sy / n
    a = sxx - n * mx * mx
    b = sxy - n * mx * my
    c = syy - n * my * my
    tr, det = a + c, a * c - b * b
    return np.maximum(0.5 * tr - np.sqrt(np.maximum(0.25 * tr * tr - det, 0.0)), 0.0)


def band_returns(points: np.ndarray, ln: Line, config: PerceptionConfig
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Indices of ``points`` in ``ln``'s inlier band between its ends, ordered along it
    (stable), and their positions along it."""
    if _COMPILED:
        return _band(_FNS, np.ascontiguousarray(points, dtype=np.float64),
                     np.ascontiguousarray(ln.ends, dtype=np.float64), ln.direction,
                     np.ascontiguousarray(ln.normal, dtype=np.float64), float(ln.offset),
                     float(config.ransac_threshold))
    band, t_all = band_of_numpy(points, ln, config.ransac_threshold)
    idx = band[np.argsort(t_all[band], kind="stable")]
    return idx, t_all[idx]


def band_of_numpy(points: np.ndarray, ln: Line, thr: float) -> tuple[np.ndarray, np.ndarray]:
    """:func:`band_of` in numpy (where npblas does not give numpy's products): ``(band,
    t_all)``, the ascending indices of ``points`` in ``ln``'s inlier band between its ends
    and every point's position along it (:func:`band_returns`, ``runon.unbroken``)."""
    te = ln.ends @ ln.direction
    t_all = points @ ln.direction
    band = np.flatnonzero((np.abs(points @ ln.normal - ln.offset) < thr)
                          & (t_all >= te.min() - 1e-9) & (t_all <= te.max() + 1e-9))
    return band, t_all


# the latest step_parts results, ``(points, line, origin, config, result)``, held (so that
# their identities stay theirs) and matched by identity: the detection asks it of a long
# line when it decides whether the line is an unbroken surface, then again when it cuts
# the line (cut_long_lines), on the same objects
_STEP_MEMO: list = []
_STEP_MEMO_SIZE = 4


def step_parts(points: np.ndarray, ln: Line, origin: np.ndarray, config: PerceptionConfig,
               idx: np.ndarray | None = None) -> tuple[Line, Line] | None:
    """The two lines ``ln``'s band returns make when they are two straight surfaces, one
    continuing the other slightly offset or turned, rather than one (docs/perception.md, "A
    wall continued by a surface beside it"): over every split along the line leaving
    ``line_min_inliers`` returns and ``line_min_length`` either side, the one where two TLS
    lines fit best; taken when its F statistic against the single line, ``((RSS1 - RSS2) /
    3) / (RSS2 / (K - 4))``, reaches ``STEP_F``. ``None`` otherwise. ``idx``: the band
    returns when the caller has them (``band_returns(points, ln, config)[0]``).

    The result depends on ``points``, ``ln``, ``origin`` and ``config`` alone; asked again of
    the same four objects it is returned as computed the first time."""
    for p, line, o, c, res in _STEP_MEMO:
        if p is points and line is ln and o is origin and c is config:
            return res
    res = _step_parts(points, ln, origin, config, idx)
    _STEP_MEMO.insert(0, (points, ln, origin, config, res))
    del _STEP_MEMO[_STEP_MEMO_SIZE:]
    return res


def _step_parts(points: np.ndarray, ln: Line, origin: np.ndarray, config: PerceptionConfig,
                idx: np.ndarray | None) -> tuple[Line, Line] | None:
    if idx is None:  # (the caller may have them: band_returns)
        idx = band_returns(points, ln, config)[0]
    m = config.line_min_inliers
    k_n = idx.size
    if k_n < 2 * m:
        return None
    q = np.ascontiguousarray(points[idx], dtype=np.float64)
    args = (q, ln.direction, m, float(config.line_min_length))
    s, f = _step_split(_FNS, *args) if _COMPILED else _step_split_numpy(*args)
    if s < 0 or f < STEP_F:
        return None
    return _parts(points, idx, s, origin)


def _step_split_numpy(q: np.ndarray, direction: np.ndarray, m: int, min_len: float
                      ) -> tuple[int, float]:
    """``(k, F)``: over the splits ``k`` of the band returns ``q`` ``(K, 2)`` (ordered along
    the line, ``K >= 2 m``) leaving ``m`` returns and ``min_len`` either side, the one of
    the largest F statistic (the first of equal ones, ``np.argmax``) and that statistic;
    ``(-1, -inf)`` where there is no such split."""
    k_n = q.shape[0]
    t = q @ direction
    x, y = q[:, 0] - q[:, 0].mean(), q[:, 1] - q[:, 1].mean()
    sums = [np.concatenate(([0.0], np.cumsum(v))) for v in (np.ones(k_n), x, y, x * x, x * y,
                                                             y * y)]
    k = np.arange(m, k_n - m + 1)
    ok = (t[k - 1] - t[0] >= min_len) & (t[-1] - t[k] >= min_len)
    if not ok.any():
        return -1, -math.inf
    left = [c[k] for c in sums]
    right = [c[-1] - c_k for c, c_k in zip(sums, left, strict=True)]
    rss2 = _tls_rss(*left) + _tls_rss(*right)
    rss1 = float(_tls_rss(*(c[-1] for c in sums)))
    f = np.where(ok, ((rss1 - rss2) / 3.0) / np.maximum(rss2 / (k_n - 4), 1e-12), -np.inf)
    j = int(np.argmax(f))
    return int(k[j]), float(f[j])


def _parts(points: np.ndarray, idx: np.ndarray, s: int, origin: np.ndarray
           ) -> tuple[Line, Line] | None:
    """The TLS lines of ``idx[:s]`` and ``idx[s:]`` (``None`` where one has none)."""
    a = _make_line(points[idx[:s]], idx[:s], origin)
    b = _make_line(points[idx[s:]], idx[s:], origin)
    if a is None or b is None:
        return None
    return a, b


@numba.njit(cache=True)
def band_of(fns, points, ends, direction, normal, offset, thr):  # pragma: no cover - compiled
    """``(band, t_all)``: the indices, ascending, of ``points (M, 2)`` in a line's inlier band
    between its ends (``|p . normal - offset| < thr``, ``t`` within the ends' ``t`` by
    ``1e-9``) and every point's ``t = p . direction``, each product numpy's (npblas) on the
    whole array, as the numpy code forms them (:func:`band_returns`,
    ``runon.unbroken``)."""
    te = matvec2(fns, ends, direction)
    t_all = matvec2(fns, points, direction)
    pn = matvec2(fns, points, normal)
    lo = min(te[0], te[1]) - 1e-9
    hi = max(te[0], te[1]) + 1e-9
    n = 0
    band = np.empty(points.shape[0], dtype=np.int64)
    for i in range(points.shape[0]):
        if abs(pn[i] - offset) < thr and t_all[i] >= lo and t_all[i] <= hi:
            band[n] = i
            n += 1
    return band[:n], t_all


@numba.njit(cache=True)
def _band(fns, points, ends, direction, normal, offset, thr):  # pragma: no cover - compiled
    """:func:`band_returns`' numpy code compiled: ``(idx, t)``, each product numpy's
    (npblas), the order along the line by a stable sort (the same permutation as numpy's
    stable argsort: ties keep the points' order)."""
    band, t_all = band_of(fns, points, ends, direction, normal, offset, thr)
    n = band.shape[0]
    tb = np.empty(n)
    for i in range(n):
        tb[i] = t_all[band[i]]
    order = np.argsort(tb, kind="mergesort")
    idx = np.empty(n, dtype=np.int64)
    t = np.empty(n)
    for i in range(n):
        idx[i] = band[order[i]]
        t[i] = tb[order[i]]
    return idx, t


@numba.njit(inline="always", cache=True)
def _np_max(a, b):  # pragma: no cover - compiled
    """``np.maximum`` of two floats (NaN propagates)."""
    return a if (a >= b or a != a) else b


@numba.njit(inline="always", cache=True)
def _rss(n, sx, sy, sxx, sxy, syy):  # pragma: no cover - compiled
    """:func:`_tls_rss` of one set of sums (the same operations)."""
    mx, my = sx / n, sy / n
    a = sxx - n * mx * mx
    b = sxy - n * mx * my
    c = syy - n * my * my
    tr, det = a + c, a * c - b * b
    return _np_max(0.5 * tr - math.sqrt(_np_max(0.25 * tr * tr - det, 0.0)), 0.0)


@numba.njit(cache=True)
def _step_split(fns, q, direction, m, min_len):  # pragma: no cover - compiled
    """:func:`_step_split_numpy` compiled, the same ``(k, F)`` (a NaN statistic taken
    first, as ``np.argmax`` takes it): ``q @ direction`` through npblas, the means as
    numpy's pairwise sums divided by ``K``, the running sums in order as ``np.cumsum``."""
    k_n = q.shape[0]
    t = matvec2(fns, q, direction)
    col = np.empty(k_n)
    for i in range(k_n):
        col[i] = q[i, 0]
    mx = (0.0 + pairwise_sum(col, 0, k_n)) / k_n
    for i in range(k_n):
        col[i] = q[i, 1]
    my = (0.0 + pairwise_sum(col, 0, k_n)) / k_n
    # the running sums of 1, x, y, x x, x y, y y with a 0 in front (np.cumsum's order)
    c = np.zeros((6, k_n + 1))
    for i in range(k_n):
        x = q[i, 0] - mx
        y = q[i, 1] - my
        v0, v1, v2, v3, v4, v5 = 1.0, x, y, x * x, x * y, y * y
        if i == 0:
            c[0, 1], c[1, 1], c[2, 1], c[3, 1], c[4, 1], c[5, 1] = v0, v1, v2, v3, v4, v5
        else:
            c[0, i + 1] = c[0, i] + v0
            c[1, i + 1] = c[1, i] + v1
            c[2, i + 1] = c[2, i] + v2
            c[3, i + 1] = c[3, i] + v3
            c[4, i + 1] = c[4, i] + v4
            c[5, i + 1] = c[5, i] + v5
    any_ok = False
    for k in range(m, k_n - m + 1):
        if t[k - 1] - t[0] >= min_len and t[k_n - 1] - t[k] >= min_len:
            any_ok = True
            break
    if not any_ok:
        return -1, -np.inf
    e = k_n
    rss1 = _rss(c[0, e], c[1, e], c[2, e], c[3, e], c[4, e], c[5, e])
    best, best_k = 0.0, -1
    for k in range(m, k_n - m + 1):
        f = -np.inf
        if t[k - 1] - t[0] >= min_len and t[k_n - 1] - t[k] >= min_len:
            rss2 = _rss(c[0, k], c[1, k], c[2, k], c[3, k], c[4, k], c[5, k]) + _rss(
                c[0, e] - c[0, k], c[1, e] - c[1, k], c[2, e] - c[2, k],
                c[3, e] - c[3, k], c[4, e] - c[4, k], c[5, e] - c[5, k])
            f = ((rss1 - rss2) / 3.0) / _np_max(rss2 / (k_n - 4), 1e-12)
        if best_k < 0 or f > best or (f != f and best == best):
            best, best_k = f, k
            if f != f:
                break  # np.argmax: the first NaN
    return best_k, best


def _short_pairs(lines: list[Line], max_len: float, across: int | None = None):
    """Every pair ``(i, j, line_i, line_j, da)``, ``i < j``, of lines no longer than
    ``max_len`` [m], with ``da`` their direction difference wrapped to ``[-pi/2, pi/2)``
    [rad] (a line has no sense). ``across``: only the pairs with ``i < across <= j``."""
    n = len(lines)
    for i in range(n if across is None else min(across, n)):
        li = lines[i]
        if li.length > max_len:
            continue
        for j in range(i + 1 if across is None else max(i + 1, across), n):
            lj = lines[j]
            if lj.length > max_len:
                continue
            yield i, j, li, lj, (li.angle - lj.angle + math.pi / 2) % math.pi - math.pi / 2


def join_collinear(points: np.ndarray, lines: list[Line], max_len: float, origin: np.ndarray,
                   config: PerceptionConfig, across: int | None = None) -> list[Line]:
    """``lines`` and one line through each pair of them that are pieces of one straight
    wall (docs/perception.md, "Walls seen in pieces").

    Something in front of a wall (a boat moored beside the berth, seen between the sensor
    and the side wall) hides part of it: the wall's returns fall apart into collinear runs
    split at the shadow, each shorter than the wall. Two lines are joined when they are
    parallel within ``parallel_tol``, each one's midpoint within ``ransac_threshold`` of the
    other's line, and together no longer than ``max_len`` [m] (a wall of the U); the joined
    line is the TLS fit of both runs' returns. The pieces stay in the list. ``across``: only
    pairs of a line before that index and one from it on are tried (each pair's join is
    made on its own: the others' are those of all pairs, less the rest).
    """
    out = list(lines)
    for _, _, li, lj, da in _short_pairs(lines, max_len, across):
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
                        max_len: float, origin: np.ndarray, config: PerceptionConfig,
                        across: int | None = None) -> list[tuple[int, int, Line, Line]]:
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
    ``across``: as :func:`join_collinear`'s.
    """
    out: list[tuple[int, int, Line, Line]] = []
    tol = config.parallel_tol
    ht = thickness / 2
    for i, j, li, lj, da in _short_pairs(lines, max_len, across):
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


__all__ = ["cut_long_lines", "join_collinear", "refit_near_parallel"]
