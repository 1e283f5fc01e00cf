"""U identification: wall lines -> dock pose hypotheses -> ray-consistency scores.

The nominal U (``DockConfig`` width, depth, wall thickness; never its pose) is fitted to the
wall lines of a candidate group:

* every seen face is moved half a wall thickness away from the sensor: the sensor sees the
  face of a wall that faces it, so this gives the wall's center line from any side;
* hypotheses: two parallel lines ``width`` apart plus a perpendicular back wall (``full``);
  the pair alone, one side wall + back wall (an ``L``), and a single wall (``partial``);
* orientation: weighted doubled-angle mean ``atan2(sum w sin 2a, sum w cos 2a) / 2`` of the
  walls' directions (the back wall's turned by pi/2), ``w = sum (t - mean t)^2 / sigma^2``
  (inverse variance of a TLS direction), the sign from where the back wall / open face is;
* center: weighted least squares on the known geometry (each wall's center line is
  ``width / 2`` or ``depth / 2`` from the center), never the centroid of the points; a
  direction no wall constrains (along the side walls without a back wall; along a back wall
  seen alone) comes from the seen segment's extent, with a large variance;
* score: each hypothesis is cast along the scan's own beams and scored by ray consistency
  (support, contradiction, returns in the open water or across the open face):
  :mod:`mppidock.perception.uscore`.

The model U and the scoring live in :mod:`mppidock.perception.uscore` (re-exported here).
"""

from __future__ import annotations

import math

import numpy as np

from mppidock.config import DockConfig
from mppidock.perception.config import PerceptionConfig
from mppidock.perception.lines import Line
from mppidock.perception.uscore import (  # noqa: F401 - re-exported
    Hypothesis,
    contradicted,
    crosses_structure,
    model_segments_local,
    place_segments,
    score_hypothesis,
)
from mppidock.world.frames import wrap_angle_scalar


# ----------------------------------------------------------------------------- geometry
def _wrap_pi_half(a: float) -> float:
    """Wrap an axial angle difference to ``[-pi/2, pi/2)``."""
    return (a + math.pi / 2) % math.pi - math.pi / 2


def _direction_weight(line: Line, config: PerceptionConfig) -> float:
    """Inverse variance [1/rad^2] of a TLS line direction: ``sum (t - mean t)^2 / sigma^2``
    over the inliers' positions ``t`` along the line (``n L^2 / 12 / sigma^2`` when evenly
    spread; a wall seen up close has its returns bunched near the sensor and counts less)."""
    sig = max(line.sigma, config.tls_sigma_floor)
    spread = line.spread if line.spread > 0 else line.count * line.length ** 2 / 12.0
    return max(spread, 1e-9) / (sig * sig)


def _offset_var(line: Line, config: PerceptionConfig) -> float:
    """Variance [m^2] of a line's offset at its centroid (plus a small model floor)."""
    sig = max(line.sigma, config.tls_sigma_floor)
    return sig * sig / line.count + 0.01 ** 2


def axis_angle(lines: list[Line], roles, config: PerceptionConfig) -> tuple[float, float]:
    """Doubled-angle weighted mean of the dock axis from its walls.

    Returns ``(axis angle in [-pi/2, pi/2), variance [rad^2])``; a back wall's direction is
    turned by pi/2 first (it is perpendicular to the axis). The variance is
    ``theta_var_scale / sum(w)``.
    """
    return _axis_of([(lines[k].angle, _direction_weight(lines[k], config), label)
                     for k, label in roles], config)


def _axis_of(walls, config: PerceptionConfig) -> tuple[float, float]:
    """:func:`axis_angle` of ``(angle, direction weight, label)`` per wall."""
    sx = sy = wsum = 0.0
    for angle, w, label in walls:
        a = angle + (math.pi / 2 if label == "back" else 0.0)
        sx += w * math.cos(2 * a)
        sy += w * math.sin(2 * a)
        wsum += w
    return 0.5 * math.atan2(sy, sx), config.theta_var_scale / max(wsum, 1e-12)


def solve_center(lines: list[Line], roles, theta: float, var_theta: float, dock: DockConfig,
                 config: PerceptionConfig, priors=()) -> tuple[np.ndarray, np.ndarray]:
    """Weighted least squares for the center given the heading ``theta``.

    With ``u = (cos theta, sin theta)`` and ``v`` its left normal, a side wall's center line
    lies at ``v . p = v . c + s width/2`` (``s = +1`` port, ``-1`` starboard) and the back
    wall's at ``u . p = u . c + depth/2``; each wall gives one row through its seen segment's
    midpoint ``m``: ``v . c = v . m - s width/2`` or ``u . c = u . m - depth/2`` (the ideal
    normal, not the fitted one, so two nearly parallel walls do not fix the along-axis
    position through a spurious intersection).
    ``priors`` ``((axis (2,), value), ...)`` add ``axis . c = value`` rows with sigma
    ``extent_prior_sigma`` (positions taken from seen extents).

    Returns
    -------
    center : ndarray, shape (2,)
    covariance : ndarray, shape (3, 3)
        ``(cx, cy, theta)``; the heading's variance is ``var_theta`` (cross terms ignored).
    """
    return _center_of([(label, float(lines[k].midpoint[0]), float(lines[k].midpoint[1]),
                        1.0 / _offset_var(lines[k], config)) for k, label in roles],
                      theta, var_theta, dock, config, priors)


def _center_of(walls, theta: float, var_theta: float, dock: DockConfig,
               config: PerceptionConfig, priors=()) -> tuple[np.ndarray, np.ndarray]:
    """:func:`solve_center` of ``(label, midpoint x, midpoint y, 1 / offset variance)`` per
    wall."""
    ux, uy = math.cos(theta), math.sin(theta)
    vx, vy = -uy, ux
    hw, hd = dock.width / 2, dock.depth / 2
    # normal equations of the 2x2 weighted least squares, accumulated in scalars
    a11 = a12 = a22 = b1 = b2 = 0.0
    for label, mx, my, w in walls:
        # the wall's ideal normal (+-v for a side wall, +-u for the back wall) through the
        # seen segment's midpoint: two nearly parallel side walls must not "intersect"
        if label == "back":
            nx, ny = ux, uy
            rhs = nx * mx + ny * my - hd
        else:
            s = 1.0 if label == "side_port" else -1.0
            nx, ny = vx, vy
            rhs = nx * mx + ny * my - s * hw
        a11 += w * nx * nx
        a12 += w * nx * ny
        a22 += w * ny * ny
        b1 += w * nx * rhs
        b2 += w * ny * rhs
    pw = 1.0 / config.extent_prior_sigma ** 2
    for axis, value in priors:
        nx, ny = float(axis[0]), float(axis[1])
        a11 += pw * nx * nx
        a12 += pw * nx * ny
        a22 += pw * ny * ny
        b1 += pw * nx * value
        b2 += pw * ny * value
    a11 += 1e-9
    a22 += 1e-9
    det = a11 * a22 - a12 * a12
    center = np.array([(a22 * b1 - a12 * b2) / det, (a11 * b2 - a12 * b1) / det])
    cov = np.array([[a22 / det, -a12 / det, 0.0], [-a12 / det, a11 / det, 0.0],
                    [0.0, 0.0, var_theta]])
    return center, cov


def _sign_toward(theta_axis: float, hint: np.ndarray) -> float:
    """``theta_axis`` or ``theta_axis + pi``, whichever points along ``hint``."""
    u = np.array([math.cos(theta_axis), math.sin(theta_axis)])
    return theta_axis if float(u @ hint) >= 0 else theta_axis + math.pi


def _make(lines, roles, hint, dock, config, kind, priors=()):
    """Hypothesis from wall roles; ``hint`` picks the sign of the axis (into the berth)."""
    return _LineTable(lines, config, [k for k, _ in roles]).make(roles, hint, dock, config,
                                                                  kind, priors)


class _LineTable:
    """Per line of one :func:`enumerate_hypotheses` call, the numbers :func:`axis_angle` and
    :func:`solve_center` read of it (direction weight, angle, midpoint, offset weight),
    computed once; :meth:`make` is :func:`_make` on them, the same operations in the same
    order."""

    __slots__ = ("angle", "weight", "mid", "ow")

    def __init__(self, lines: list[Line], config: PerceptionConfig, only=None) -> None:
        """``only``: the indices of the lines to take (``None``: all)."""
        n = len(lines)
        self.angle, self.weight = [0.0] * n, [0.0] * n
        self.mid, self.ow = [(0.0, 0.0)] * n, [0.0] * n
        for k in range(n) if only is None else only:
            ln = lines[k]
            self.angle[k] = ln.angle
            self.weight[k] = _direction_weight(ln, config)
            self.mid[k] = (float(ln.midpoint[0]), float(ln.midpoint[1]))
            # (a line without returns has no offset weight: reading one fails, as before)
            self.ow[k] = 1.0 / _offset_var(ln, config) if ln.count else None

    def axis_angle(self, roles, config: PerceptionConfig) -> tuple[float, float]:
        return _axis_of([(self.angle[k], self.weight[k], label) for k, label in roles], config)

    def make(self, roles, hint, dock: DockConfig, config: PerceptionConfig, kind: str,
             priors=()) -> Hypothesis:
        """:func:`_make` of these lines."""
        ax, var_t = self.axis_angle(roles, config)
        theta = wrap_angle_scalar(_sign_toward(ax, hint))
        center, cov = _center_of([(label, *self.mid[k], self.ow[k]) for k, label in roles],
                                 theta, var_t, dock, config, priors)
        return Hypothesis(center=center, theta=theta, roles=tuple(roles), kind=kind,
                          covariance=cov)


def _extent(line: Line, axis: np.ndarray) -> tuple[float, float]:
    t = line.ends @ axis
    return float(t.min()), float(t.max())


STAGES = (("full",), ("pair", "L"), ("back", "side"))


def enumerate_hypotheses(lines: list[Line], dock: DockConfig, config: PerceptionConfig,
                         kinds: tuple[str, ...] = ("full", "pair", "L", "back", "side"),
                         run_on: bool = False, alone=None, memo: dict | None = None
                         ) -> list[Hypothesis]:
    """U readings of the (center-line) ``lines`` of the given ``kinds``.

    ``run_on``: the scan shows a straight structure longer than any wall (a quay), into
    which a side wall's line can run on past the back wall: a side pair seen longer than
    the wall is then also placed flush with either end (docs/perception.md, "A wall's line
    that runs on past its end").

    ``"full"``: a parallel pair ``width`` apart plus a perpendicular back wall; ``"pair"``:
    the pair alone (both directions); ``"L"``: a side wall and the back wall meeting at a
    corner; ``"back"`` / ``"side"``: one wall alone, read every way it can be.

    ``alone``: optional per line a group number (``-1``: none); the readings all of whose
    walls are lines of one group are left out (the caller has read that group on its own),
    the others listed as without it, in the same order.

    ``memo``: optional dict the caller keeps across its calls on one list of lines with one
    berth and configuration (the stages of a group): the lines' table and the parallel
    pairs' geometry are made once and read again (the same numbers).
    """
    hw, hd = dock.width / 2, dock.depth / 2
    t = dock.wall_thickness
    max_len = max(dock.width, dock.depth) + t + config.length_tol
    ok = [ln.length <= max_len for ln in lines]
    # how far a wall's line may reach past the line of the wall it meets at a corner (its
    # face half a thickness beyond, and the line's own band)
    reach = t / 2 + config.ransac_threshold
    pair_run_on = config.ransac_threshold if run_on else math.inf
    out: list[Hypothesis] = []
    n = len(lines)
    grp = list(alone) if alone is not None else [-1] * n

    # a reading all of whose lines k have one group number grp[k] >= 0 is left out
    ptol, ptol_max = config.parallel_tol, 2.5 * config.parallel_tol
    half_pi = math.pi / 2
    if memo is not None and memo.get("of") == (id(lines), id(dock), id(config)):
        tab, inv_w, par_self, pairs = memo["tab"]
    else:
        tab = _LineTable(lines, config)
        inv_w = [1.0 / w for w in tab.weight]  # [rad^2] per line
        # par(k, k) of every line (the back wall's tolerance against itself, as par gives it)
        par_self = [min(max(ptol, 3.0 * math.sqrt(w + w)), ptol_max) for w in inv_w]
        pairs: dict = {}  # (i, j) -> the pair's geometry, or None where it is no pair
        if memo is not None:
            memo.clear()
            # (the objects are the caller's, alive while it keeps the memo)
            memo["of"] = (id(lines), id(dock), id(config))
            memo["tab"] = (tab, inv_w, par_self, pairs)
    ang = tab.angle

    def _make(lines, roles, hint, dock, config, kind, priors=()):  # noqa: F811 - the table's
        return tab.make(roles, hint, dock, config, kind, priors)

    def axis_angle(lines, roles, config):  # noqa: F811 - the table's
        return tab.axis_angle(roles, config)

    # par(a, b), the angle tolerance [rad] of lines a and b, is parallel_tol widened to 3
    # sigma of the two directions for short or sparse walls (at most 2.5 x parallel_tol):
    # min(max(ptol, 3 sqrt(inv_w[a] + inv_w[b])), 2.5 ptol), written out in the loops below
    # (as are one_group's tests and _wrap_pi_half: the same operations)

    def side_labels(i, j, v):
        """(label_i, label_j): the one further along +v is port."""
        if float(lines[i].midpoint @ v) >= float(lines[j].midpoint @ v):
            return "side_port", "side_starboard"
        return "side_starboard", "side_port"

    # --- parallel pairs (+ back wall); nothing to read of them without "full" or "pair"
    full = "full" in kinds
    for i in range(n if full or "pair" in kinds else 0):
        if not ok[i]:
            continue
        gi = grp[i]
        for j in range(i + 1, n):
            if not ok[j]:
                continue
            if not full and gi >= 0 and grp[j] == gi:
                continue  # every reading of this pair alone is left out
            geo = pairs.get((i, j), pairs)  # (the dict itself: not made yet)
            if geo is pairs:
                geo = pairs[(i, j)] = _pair_geometry(lines, i, j, inv_w, ang, ptol, ptol_max,
                                                     axis_angle, side_labels, dock, config)
            if geo is None:
                continue
            ax, dirp, perp, lo, hi, lab_i, lab_j, mid_lat = geo
            pair_group = gi >= 0 and grp[j] == gi
            for k in range(n if full else 0):
                if k == i or k == j or not ok[k] or (pair_group and grp[k] == gi):
                    continue
                if abs((ang[k] - ax - half_pi + half_pi) % math.pi - half_pi) > par_self[k]:
                    continue
                lk = lines[k]
                if abs(float(lk.midpoint @ perp) - mid_lat) > hw + config.corner_tol:
                    continue
                if _crosses(float(np.max(np.abs(lk.ends @ perp - mid_lat))) - hw, lk.length,
                            reach):
                    continue  # runs on past a side wall: not the back wall (a quay face)
                a_k = float(lk.midpoint @ dirp)
                if a_k >= 0.5 * (lo + hi):
                    sgn, near_end, far_end = 1.0, hi, lo
                else:
                    sgn, near_end, far_end = -1.0, lo, hi
                if abs(a_k - near_end) > config.corner_tol + hd or \
                        abs(a_k - far_end) > dock.depth + config.corner_tol:
                    continue
                roles = ((i, lab_i), (j, lab_j), (k, "back"))
                # the port/starboard labels hold for +dirp; flip them for -dirp
                if sgn < 0:
                    roles = ((i, lab_j), (j, lab_i), (k, "back"))
                out.append(_make(lines, roles, sgn * dirp, dock, config, "full"))
            # pair alone: both directions, along-axis position from the extents
            for sgn in ((1.0, -1.0) if "pair" in kinds and not pair_group else ()):
                roles = ((i, lab_i), (j, lab_j)) if sgn > 0 else ((i, lab_j), (j, lab_i))
                for a0 in _anchors(lo, hi, dock.depth, pair_run_on):
                    out.append(_make(lines, roles, sgn * dirp, dock, config, "pair",
                                     priors=((dirp, a0),)))

    # --- L: one side wall + the back wall meeting it at a corner
    for i in range(n if "L" in kinds else 0):
        if not ok[i]:
            continue
        gi = grp[i]
        for k in range(n):
            if i == k or not ok[k] or (gi >= 0 and grp[k] == gi):
                continue
            tol = min(max(ptol, 3.0 * math.sqrt(inv_w[i] + inv_w[k])), ptol_max)
            if abs((ang[i] - ang[k] - half_pi + half_pi) % math.pi - half_pi) > tol:
                continue
            li, lk = lines[i], lines[k]
            # the back's end nearest the side line, and the side's end nearest the back line
            db_end = np.abs(lk.ends @ li.normal - li.offset)
            ds_end = np.abs(li.ends @ lk.normal - lk.offset)
            if db_end.min() > config.corner_tol or ds_end.min() > config.corner_tol:
                continue
            # into the berth: along the side, toward the back line
            di = li.direction
            hint = di if float((lk.midpoint - li.midpoint) @ di) >= 0 else -di
            # the berth lies on the side of the side wall the back wall extends to
            far = lk.ends[int(np.argmax(db_end))]
            e = 1.0 if float(far @ li.normal - li.offset) >= 0 else -1.0
            # neither wall runs on past the other's line, on the side away from its own far
            # end (a quay face crossing a wall's end is not the U's corner)
            d_s = li.ends @ lk.normal - lk.offset
            f = 1.0 if d_s[int(np.argmax(np.abs(d_s)))] >= 0 else -1.0
            if _crosses(float(np.max(-f * d_s)), li.length, reach) or _crosses(
                    float(np.max(-e * (lk.ends @ li.normal - li.offset))), lk.length, reach):
                continue
            # port if the side wall is at +v from the center: v . (-e n) > 0
            v = np.array([-hint[1], hint[0]])
            label = "side_port" if float(v @ (-e * li.normal)) > 0 else "side_starboard"
            out.append(_make(lines, ((i, label), (k, "back")), hint, dock, config, "L"))

    if "back" in kinds or "side" in kinds:
        for k in range(n):
            lk = lines[k]
            if not ok[k] or lk.length < config.single_wall_min_length or grp[k] >= 0:
                continue
            nk, dk = lk.normal, lk.direction
            lo, hi = _extent(lk, dk)
            # as the back wall, berth toward the sensor (u = -n) or away (u = +n)
            for sgn in ((-1.0, 1.0) if "back" in kinds else ()):
                hint = sgn * nk
                for a0 in _anchors(lo, hi, dock.width + t):
                    out.append(_make(lines, ((k, "back"),), hint, dock, config, "back",
                                     priors=((dk, a0),)))
            # as a side wall: berth toward the sensor (e=+1) or away, back at either end
            for e in ((1.0, -1.0) if "side" in kinds else ()):
                for sgn in (1.0, -1.0):
                    hint = sgn * dk
                    v = np.array([-hint[1], hint[0]])
                    label = "side_port" if float(v @ (-e * nk)) > 0 else "side_starboard"
                    for a0 in _anchors(lo, hi, dock.depth):
                        out.append(_make(lines, ((k, label),), hint, dock, config, "side",
                                         priors=((dk, a0),)))
    return out


def _pair_geometry(lines, i, j, inv_w, ang, ptol, ptol_max, axis_angle, side_labels,
                   dock: DockConfig, config: PerceptionConfig):
    """:func:`enumerate_hypotheses`' tests of lines ``i`` and ``j`` as a side pair (parallel
    within ``par(i, j)``, ``width`` apart, no longer together than the berth), and where
    they pass, ``(axis angle, axis (2,), its normal (2,), the pair's extent lo, hi along the
    axis, the labels of i and j, the pair's mid lateral position)``; ``None`` where not."""
    half_pi = math.pi / 2
    tol = min(max(ptol, 3.0 * math.sqrt(inv_w[i] + inv_w[j])), ptol_max)
    if abs((ang[i] - ang[j] + half_pi) % math.pi - half_pi) > tol:
        return None
    li, lj = lines[i], lines[j]
    sep = 0.5 * (abs(li.normal @ lj.midpoint - li.offset)
                 + abs(lj.normal @ li.midpoint - lj.offset))
    if abs(sep - dock.width) > config.width_tol:
        return None
    ax, _ = axis_angle(lines, ((i, "side"), (j, "side")), config)
    dirp = np.array([math.cos(ax), math.sin(ax)])
    perp = np.array([-dirp[1], dirp[0]])
    ei, ej = _extent(li, dirp), _extent(lj, dirp)
    lo, hi = min(ei[0], ej[0]), max(ei[1], ej[1])
    if hi - lo > dock.depth + dock.wall_thickness + config.length_tol:
        return None
    lab_i, lab_j = side_labels(i, j, perp)
    mid_lat = 0.5 * (li.midpoint @ perp + lj.midpoint @ perp)
    return ax, dirp, perp, lo, hi, lab_i, lab_j, mid_lat


def _crosses(past: float, length: float, reach: float) -> bool:
    """Whether a wall's line, ``length`` [m] long, that reaches ``past`` [m] beyond the line
    of the wall it meets (on the side away from its own far end), crosses that line rather
    than ending at it: by more than ``reach`` and a quarter of its length (a line's ends
    are its extreme returns, which the range noise spreads along a wall seen at a grazing
    angle by a few tenths of a metre; a surface that crosses the wall, a quay face beyond
    the wall's end, lies about as much on one side as on the other)."""
    return past > reach and past > 0.25 * length


def _anchors(lo: float, hi: float, nominal: float, run_on: float = math.inf) -> list[float]:
    """Center positions [m] along a seen extent ``[lo, hi]`` of a wall of ``nominal`` length:
    its middle, and when the extent is clearly short also flush with either seen end; so
    too when it is longer than the wall by more than ``run_on`` [m] (the line ran on into
    what stands beyond the wall's end, e.g. a quay's face just behind the back wall:
    docs/perception.md, "A wall's line that runs on past its end")."""
    out = [0.5 * (lo + hi)]
    if hi - lo < nominal - 0.5 or hi - lo > nominal + run_on:
        out += [lo + nominal / 2, hi - nominal / 2]
    return out


__all__ = ["Hypothesis", "model_segments_local", "place_segments", "score_hypothesis",
           "contradicted", "crosses_structure",
           "enumerate_hypotheses", "axis_angle", "solve_center", "STAGES"]
