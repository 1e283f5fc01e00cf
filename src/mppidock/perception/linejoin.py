"""Wall lines after extraction: cut where one runs on into something else, joined where a
wall was seen in pieces, refit where a moored boat tilted one (docs/perception.md, "Walls
continued by something else", "Walls seen in pieces", "Side walls tilted by a moored
boat"). The lines themselves and their extraction: :mod:`mppidock.perception.lines`.
"""

from __future__ import annotations

import math

import numpy as np

from mppidock.perception.config import PerceptionConfig
from mppidock.perception.lines import Line, _make_line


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
    te = ln.ends @ ln.direction
    t_all = points @ ln.direction
    band = np.flatnonzero((np.abs(points @ ln.normal - ln.offset) < config.ransac_threshold)
                          & (t_all >= te.min() - 1e-9) & (t_all <= te.max() + 1e-9))
    idx = band[np.argsort(t_all[band], kind="stable")]
    return idx, t_all[idx]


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
    q = points[idx]
    t = q @ ln.direction
    x, y = q[:, 0] - q[:, 0].mean(), q[:, 1] - q[:, 1].mean()
    sums = [np.concatenate(([0.0], np.cumsum(v))) for v in (np.ones(k_n), x, y, x * x, x * y,
                                                             y * y)]
    k = np.arange(m, k_n - m + 1)
    ok = (t[k - 1] - t[0] >= config.line_min_length) & (t[-1] - t[k] >= config.line_min_length)
    if not ok.any():
        return None
    left = [c[k] for c in sums]
    right = [c[-1] - c_k for c, c_k in zip(sums, left, strict=True)]
    rss2 = _tls_rss(*left) + _tls_rss(*right)
    rss1 = float(_tls_rss(*(c[-1] for c in sums)))
    f = np.where(ok, ((rss1 - rss2) / 3.0) / np.maximum(rss2 / (k_n - 4), 1e-12), -np.inf)
    j = int(np.argmax(f))
    if f[j] < STEP_F:
        return None
    a = _make_line(points[idx[:k[j]]], idx[:k[j]], origin)
    b = _make_line(points[idx[k[j]:]], idx[k[j]:], origin)
    if a is None or b is None:
        return None
    return a, b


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
