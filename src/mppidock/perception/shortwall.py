"""Readings from a wall seen too short to stand alone, kept where the scan shows a second
wall of the U (docs/perception.md, "A short wall and a second wall seen by the scan").

A wall seen alone must show ``single_wall_min_length`` (3 m of the 4 m) to be read as one:
boxes and boats in a harbour show straight faces up to 3 m long. Beside moored boats the
berth's walls are often seen only in part (a boat hides the rest, or pulls the rest of the
line off the wall), and no reading is made at all although the berth is plainly there. So
when a scan gives no reading, each shorter wall line (``SHORT_MIN_LENGTH``, 1 m, or more) is read
as a single wall in every way it can be, and such a reading is kept only when the scan
supports it on a second wall of the U as well (``min_support`` beams or more on each of two
model walls, the line's own wall on at least half as many beams as the line has returns),
besides passing every test a reading must pass. A box face alone gives no second wall.
"""

from __future__ import annotations

import dataclasses
import math

import numba
import numpy as np

from mppidock.config import DockConfig
from mppidock.perception.across import walls_supported
from mppidock.perception.config import PerceptionConfig
from mppidock.perception.lines import Line, _make_line
from mppidock.perception.noisefit import WALL_INDEX, wall_returns
from mppidock.perception.ufit import Hypothesis, _make, enumerate_hypotheses
from mppidock.perception.uscore import accepted
from mppidock.world.geometry import dock_wall_segments_local

# m, the shortest wall line read this way (chosen: a quarter of the wall; the benchmark's
# clutter views it recovers show 1.3-3 m of a wall, and the many shorter faces of boxes and
# pilings in a cluttered scan cost time for nothing)
SHORT_MIN_LENGTH = 1.0


def short_wall_readings(examined: list[tuple[list[Line], np.ndarray, int]], dock: DockConfig,
                        config: PerceptionConfig, half_t: float, score, returns: np.ndarray,
                        stride: int = 1, pts=None
                        ) -> list[tuple[Hypothesis, list[Line], list[int]]]:
    """The single-wall readings of the examined groups' lines shorter than
    ``single_wall_min_length`` (and at least ``SHORT_MIN_LENGTH``) that are accepted and
    supported on two walls (see the module docstring). ``examined`` holds each group's
    wall lines as fitted, the points they index and their thinning; ``score(h)`` fills in a
    reading's counts; ``returns (M, 2)`` are the scan's returns (world; every ``stride``-th
    one), from which a reading with too few returns near two of its walls to be supported
    on both is passed over before it is scored."""
    short = dataclasses.replace(config, single_wall_min_length=config.line_min_length)
    out: list[tuple[Hypothesis, list[Line], list[int]]] = []
    for lines, _, thin in examined:
        keep = [ln for ln in lines
                if SHORT_MIN_LENGTH <= ln.length < config.single_wall_min_length]
        if not keep:
            continue
        center = [ln.shifted(half_t) for ln in keep]
        thins = [thin] * len(center)
        hyps = enumerate_hypotheses(center, dock, short, ("back", "side"))
        for h, near in zip(hyps, _walls_near(hyps, returns, dock, config), strict=True):
            if near * stride < config.min_support // 2:
                continue  # no second wall's returns where the reading has one: cheap test
            score(h)
            if _kept(h, center, thins, config):
                out.append((h, center, thins))
            elif pts is not None and _near_miss(h, config):
                two = _on_two_walls(h, pts, dock, config, half_t)
                if two is not None:
                    score(two[0])
                    if _kept(*two, config):
                        out.append(two)
    return out


def _kept(h: Hypothesis, lines: list[Line], thins: list[int], config: PerceptionConfig
          ) -> bool:
    return accepted(h, config) and int(np.sum(h.wall_support >= config.min_support)) >= 2 \
        and walls_supported(h, lines, thins)


def narrowly_refused(h: Hypothesis, config: PerceptionConfig) -> bool:
    """The ray counts of a reading refused only narrowly, by its contradictions: enough
    support, at most twice ``max_contra_ratio``, not blocked or seen through. (The detector
    makes the structure and run-on tests on such a reading too, which :func:`_near_miss`
    reads, though ``accepted`` refuses it.)"""
    return (h.support >= config.min_support
            and h.contra_ratio <= 2.0 * config.max_contra_ratio
            and h.blocked < config.max_blocked and not h.seen_through)


def _near_miss(h: Hypothesis, config: PerceptionConfig) -> bool:
    """A reading refused only narrowly, by its contradictions: :func:`narrowly_refused` and
    no long structure across it or wall running on. Only such a reading is fitted again on
    two walls (a pose off by a short line's tilt; the refit costs a score per reading)."""
    return narrowly_refused(h, config) and not h.crossed and not h.runs_on


def _on_two_walls(h: Hypothesis, pts, dock: DockConfig, config: PerceptionConfig,
                  half_t: float) -> tuple[Hypothesis, list[Line], list[int]] | None:
    """The single-wall reading ``h`` fitted again on two walls: its own wall's line and the
    model wall with the most returns on it (``noisefit.wall_returns``, at least
    ``line_min_inliers``), each refit by TLS on the returns the reading puts on that wall,
    and the pose solved from both (a pair placed along its axis where ``h`` is); the
    reading keeps its own wall alone (``(reading, [own line], [1])``). A short line fixes
    its own direction poorly (a degree per ~0.1 m of tilt over 1.3 m); the second wall the
    pass requires anyway fixes it better. ``None`` when a wall has too few returns."""
    (_, own), = h.roles
    own_idx, best = None, None
    for label in WALL_INDEX:  # the model walls in ufit's order
        idx = wall_returns(pts.world, pts.origin, h.center, h.theta, label, dock,
                           config.ransac_threshold, config.corner_exclusion)
        if idx.size < config.line_min_inliers:
            if label == own:
                return None
            continue
        if label == own:
            own_idx = idx
        elif best is None or idx.size > best[1].size:
            best = (label, idx)
    if best is None:
        return None
    fitted = []  # the two walls' center lines
    for idx in (own_idx, best[1]):
        ln = _make_line(pts.world[idx], idx, pts.origin)
        if ln is None:
            return None
        fitted.append(ln.shifted(half_t))
    labels = [own, best[0]]
    kind = "pair" if "back" not in labels else "L"
    u = np.array([math.cos(h.theta), math.sin(h.theta)])
    priors = ((u, float(u @ h.center)),) if kind == "pair" else ()
    two = _make(fitted, [(0, labels[0]), (1, labels[1])], u, dock, config, kind, priors)
    # only the pose is refit: the reading stays the single-wall reading it was (its own
    # wall), ranked as one among the pass's others; a second wall as thin as the pass
    # requires is no evidence that it is the right one of them (the readings of a square
    # berth 90 deg apart are all supported on two walls)
    return Hypothesis(center=two.center, theta=two.theta, roles=((0, own),), kind=h.kind,
                      covariance=two.covariance), fitted[:1], [1]


def _walls_near(hyps: list[Hypothesis], returns: np.ndarray, dock: DockConfig,
                config: PerceptionConfig) -> np.ndarray:
    """``(len(hyps),)`` for each reading the second most returns within ``ransac_threshold``
    of one of its three model walls (their center lines as
    ``world.geometry.dock_wall_segments_local`` places them, between their ends): a bound on
    its second-best wall's support."""
    seg = dock_wall_segments_local(dock)
    pose = np.array([[h.center[0], h.center[1], h.theta] for h in hyps],
                    dtype=float).reshape(-1, 3)
    return _near_counts(returns, pose, float(seg[0, 2]), float(seg[1, 1]),
                        dock.wall_thickness / 2 + config.ransac_threshold)


@numba.njit(cache=True)
def _near_counts(points, pose, hd, hw, band):  # pragma: no cover - compiled
    """Per reading ``pose[k] = (cx, cy, theta)``: the returns within ``band`` of the side
    walls' center lines ``y = -+hw`` (``|x| <= hd + band``) and of the back wall's
    ``x = hd`` (``|y| <= hw + band``), dock frame; the middle of the three counts."""
    out = np.zeros(pose.shape[0], dtype=np.int64)
    for k in range(pose.shape[0]):
        cx, cy, theta = pose[k, 0], pose[k, 1], pose[k, 2]
        c, s = math.cos(theta), math.sin(theta)
        n0 = n1 = n2 = 0
        for i in range(points.shape[0]):
            dx, dy = points[i, 0] - cx, points[i, 1] - cy
            x = c * dx + s * dy
            y = -s * dx + c * dy
            if abs(x) <= hd + band:
                if abs(y + hw) <= band:
                    n0 += 1
                elif abs(y - hw) <= band:
                    n1 += 1
            if abs(y) <= hw + band and abs(x - hd) <= band:
                n2 += 1
        lo, mid, hi = sorted((n0, n1, n2))
        out[k] = mid
    return out


__all__ = ["short_wall_readings"]
