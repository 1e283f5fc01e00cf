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
from mppidock.perception.lines import Line
from mppidock.perception.ufit import Hypothesis, enumerate_hypotheses
from mppidock.perception.uscore import accepted
from mppidock.world.geometry import dock_wall_segments_local

# m, the shortest wall line read this way (chosen: a quarter of the wall; the benchmark's
# clutter views it recovers show 1.3-3 m of a wall, and the many shorter faces of boxes and
# pilings in a cluttered scan cost time for nothing)
SHORT_MIN_LENGTH = 1.0


def short_wall_readings(examined: list[tuple[list[Line], np.ndarray, int]], dock: DockConfig,
                        config: PerceptionConfig, half_t: float, score, returns: np.ndarray,
                        stride: int = 1) -> list[tuple[Hypothesis, list[Line], list[int]]]:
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
            if accepted(h, config) and int(np.sum(h.wall_support >= config.min_support)) >= 2 \
                    and walls_supported(h, center, thins):
                out.append((h, center, thins))
    return out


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
