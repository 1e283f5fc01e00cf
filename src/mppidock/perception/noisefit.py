"""Wall lines refit for range noise: total least squares without its tilt toward the beams
(docs/perception.md, "Noisy walls: the fit tilts toward the beams").

A LiDAR's error is along its beam (range noise), not isotropic. Total least squares takes the
principal axis of the returns' scatter; range noise ``sigma`` adds ``sigma^2 b b^T`` to it
(``b`` the unit beam direction), which turns the axis toward the beams: for a wall seen at
incidence ``phi`` the tilt is about ``sigma^2 sin(phi) cos(phi) / (L^2 / 12)`` [rad] (a 4 m
wall at 45 deg: 0.2 deg at sigma 0.1 m, 1.9 deg at 0.3 m; a 2 m stretch of it four times
that). The noise's own scatter is known once the noise is measured, so it is subtracted
before the principal axis is taken (the errors-in-variables correction of a known error
covariance: W. A. Fuller, *Measurement Error Models*, Wiley 1987, chapter 1).
"""

from __future__ import annotations

import math

import numpy as np

from mppidock.perception.lines import Line
from mppidock.world.frames import frame_xy

# -, the most of a line's spread along it the noise's own may be for the correction to be
# made: sigma^2 12 / L^2 <= 0.15, a stretch of 2.7 m or more at sigma 0.3 m (chosen: on
# shorter stretches the corrected axis scattered more than the tilt it removed)
NOISE_SHARE = 0.15


def debiased_line(points: np.ndarray, line: Line, origin: np.ndarray, sigma: float) -> Line:
    """``line`` refit on its own returns ``points[line.index]`` with the range noise's
    expected scatter, ``sigma^2 (1 - 1/k) sum b b^T`` [m^2] over its ``k`` returns' unit beam
    directions ``b`` from ``origin``, taken out of theirs.

    The offset stays ``n . mean`` (the mean is unbiased), the normal keeps pointing the way
    the old one did (toward the sensor), the ends are the old ends projected onto the new
    line and ``sigma`` / ``spread`` are recomputed along it. A line with fewer than 3
    returns, or whose corrected scatter is no longer elongated (noise as large as the
    wall's extent), is returned as it was.
    """
    q = points[line.index]
    k = q.shape[0]
    if k < 3 or not (sigma > 0.0):
        return line
    mean = np.add.reduce(q, axis=0) / k
    c = q - mean
    b = q - origin
    b = b / np.maximum(np.hypot(b[:, 0], b[:, 1]), 1e-9)[:, None]
    # return i is t_i + e_i b_i (e_i ~ N(0, sigma^2)): the centred scatter's expectation is
    # the wall's own plus sigma^2 (1 - 1/k) sum b_i b_i^T
    w = sigma * sigma * (1.0 - 1.0 / k)
    sxx = float(c[:, 0] @ c[:, 0]) - w * float(b[:, 0] @ b[:, 0])
    syy = float(c[:, 1] @ c[:, 1]) - w * float(b[:, 1] @ b[:, 1])
    sxy = float(c[:, 0] @ c[:, 1]) - w * float(b[:, 0] @ b[:, 1])
    half = math.sqrt(0.25 * (sxx - syy) ** 2 + sxy * sxy)
    lam1, lam2 = 0.5 * (sxx + syy) + half, 0.5 * (sxx + syy) - half
    if lam1 <= 0.0 or abs(lam2) > 0.25 * lam1 or w * k > NOISE_SHARE * lam1:  # (chosen)
        # not elongated once the noise is out, or noise a large part of the spread along
        # the wall (a short stretch): the correction itself is then too uncertain
        return line
    phi = 0.5 * math.atan2(2.0 * sxy, sxx - syy)
    n = np.array([-math.sin(phi), math.cos(phi)])
    if float(n @ line.normal) < 0.0:
        n = -n
    d = float(n @ mean)
    direction = np.array([-n[1], n[0]])
    res = c @ n
    tt = q @ direction
    te = line.ends @ direction
    if te[0] > te[1]:
        te = te[::-1]
    foot = d * n
    ends = np.array([foot + te[0] * direction, foot + te[1] * direction])
    return Line(n, d, ends, line.count, float(math.sqrt(max(res @ res / k, 0.0))),
                line.index, float(np.sum((tt - tt.mean()) ** 2)))



def debiased_lines(points: np.ndarray, lines: list[Line], origin: np.ndarray,
                   sigma: float) -> list[Line]:
    """:func:`debiased_line` of each of ``lines`` (their ``index`` into ``points``)."""
    return [debiased_line(points, ln, origin, sigma) for ln in lines]


__all__ = ["debiased_line", "debiased_lines"]


# ----------------------------------------------------------------------------- readings
# the model walls in ufit's order: label -> index
WALL_INDEX = {"side_starboard": 0, "side_port": 1, "back": 2}


def wall_returns(points: np.ndarray, origin: np.ndarray, center, theta: float, label: str,
                 dock, band: float, corner: float) -> np.ndarray:
    """Indices of the returns ``points (M, 2)`` (world) on the model wall ``label`` of the
    U at ``(center, theta)``: within ``band`` [m] of either face of the wall, and whose beam
    (from ``origin``) meets the wall's center line between its ends and more than
    ``corner`` [m] from the faces of the walls it meets, so that no return of a neighbouring
    wall is taken for one of its own. The ends are tested where the beam meets the wall,
    not at the return: the range noise moves a return along its beam, and a cut across the
    wall at the noisy positions would keep the returns pushed one way more often than the
    others near the cut, turning the fit."""
    hd, hw, ht = dock.depth / 2, dock.width / 2, dock.wall_thickness / 2
    x, y = frame_xy(points, center, theta)
    (ox,), (oy,) = frame_xy(np.asarray(origin, dtype=float)[None, :2], center, theta)
    if label == "back":
        across_c, along, o_across, o_along = x, y, ox, oy
        at, lo, hi = hd, -hw + ht + corner, hw - ht - corner
    else:
        across_c, along, o_across, o_along = y, x, oy, ox
        at = hw if label == "side_port" else -hw
        lo, hi = -hd - ht, hd - ht - corner
    # where each return's beam meets the wall's center line (along it)
    den = across_c - o_across
    safe = np.abs(den) > 1e-9
    f = np.where(safe, (at - o_across) / np.where(safe, den, 1.0), 1.0)
    hit = np.where(safe, o_along + f * (along - o_along), along)
    return np.flatnonzero((np.abs(across_c - at) <= ht + band) & (hit >= lo) & (hit <= hi))


def refit_walls(points: np.ndarray, origin: np.ndarray, lines: list, roles, center,
                theta: float, dock, config, sigma: float) -> list | None:
    """``lines`` with the line of each of ``roles`` refit on the returns the reading at
    ``(center, theta)`` puts on that wall (:func:`wall_returns`, ``ransac_threshold`` band,
    ``corner_exclusion`` from the corners), by the noise-corrected fit
    (:func:`debiased_line`), and moved to the wall's center line (half a wall thickness
    away from the sensor) as the readings' lines are. ``None`` when a wall keeps fewer
    than ``line_min_inliers`` returns or no line can be fitted."""
    from mppidock.perception.lines import _make_line

    out = list(lines)
    for k, label in roles:
        idx = wall_returns(points, origin, center, theta, label, dock,
                           config.ransac_threshold, config.corner_exclusion)
        if idx.size < config.line_min_inliers:
            return None
        ln = _make_line(points[idx], idx, origin)
        if ln is None:
            return None
        ln = debiased_line(points, ln, origin, sigma)
        out[k] = ln.shifted(dock.wall_thickness / 2)
    return out


def refit_reading(h, lines: list, thin: list, points: np.ndarray, origin: np.ndarray,
                  dock, config, sigma: float, score):
    """The reading ``h`` (its wall ``lines``, ``thin`` their thinning) refit on a noisy scan
    (docs/perception.md, "Noisy walls: the fit tilts toward the beams"): its walls' lines
    refit on the returns it puts on each wall (:func:`refit_walls`), its heading and center
    solved again from them as :func:`mppidock.perception.ufit.enumerate_hypotheses` does
    (a direction its walls leave open, along the side walls of a pair or a side wall alone,
    along a back wall alone, kept where it was), and scored with ``score``. Returns
    ``(h, lines, thin)``: the refit reading when it is accepted and scores at least as
    well, else the ones given."""
    from mppidock.perception.ufit import _make
    from mppidock.perception.uscore import accepted

    new_lines = refit_walls(points, origin, lines, h.roles, h.center, h.theta, dock, config,
                            sigma)
    if new_lines is None:
        return h, lines, thin
    u = np.array([math.cos(h.theta), math.sin(h.theta)])
    v = np.array([-u[1], u[0]])
    labels = {label for _, label in h.roles}
    priors = ()
    if "back" not in labels:
        priors = ((u, float(u @ h.center)),)
    elif len(labels) == 1:
        priors = ((v, float(v @ h.center)),)
    new = _make(new_lines, list(h.roles), u, dock, config, h.kind, priors)
    score(new)
    if accepted(new, config) and new.score >= h.score:
        new_thin = list(thin)
        for k, _ in h.roles:
            new_thin[k] = 1
        return new, new_lines, new_thin
    return h, lines, thin
