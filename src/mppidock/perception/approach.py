"""Shortest approach to a dock reading around its outline: :func:`approach_length`.

The tracker uses it to prefer, of readings the scans cannot tell apart, the one whose berth
is reached soonest (docs/perception.md). Only the sensor position changes from call to call,
so the outline's corners, their distances and which of them see each other are computed once
per outline (dock size and margin) and kept; each call adds the origin's six edges.
"""

from __future__ import annotations

import math

import numpy as np

from mppidock.config import DockConfig

_OUTLINES: dict = {}  # (half depth, half width, half wall, margin) -> _Outline
_MAX_OUTLINES = 64  # outlines kept (one per dock size and margin in use)


def _segment_clear(a, b, lo, hi) -> bool:
    """Whether the segment ``a -> b`` misses the open box ``lo < p < hi`` (slab clipping;
    a segment along an edge or through a corner is clear). Points are ``(x, y)`` floats."""
    t0, t1 = 0.0, 1.0
    for k in range(2):
        d = b[k] - a[k]
        if abs(d) < 1e-12:
            if not (lo[k] < a[k] < hi[k]):
                return True
            continue
        ta, tb = (lo[k] - a[k]) / d, (hi[k] - a[k]) / d
        t0, t1 = max(t0, min(ta, tb)), min(t1, max(ta, tb))
        if t1 - t0 <= 1e-9:
            return True
    return False


class _Outline:
    """The origin-free part of the visibility graph: nodes 1-5 (goal, four corners)."""

    def __init__(self, hd: float, hw: float, ht: float, margin: float) -> None:
        self.lo = (-hd - margin, -hw - ht - margin)
        self.hi = (hd + ht + margin, hw + ht + margin)
        lo, hi = self.lo, self.hi
        # node 0 is the origin (filled in per call)
        self.nodes = [None, (lo[0] - 0.5, 0.0), lo, (lo[0], hi[1]), hi, (hi[0], lo[1])]
        self.xs = np.array([p[0] for p in self.nodes[1:]])
        self.ys = np.array([p[1] for p in self.nodes[1:]])
        n = len(self.nodes)
        # edge lengths and visibility i -> j (the direction matters for the clipping's
        # rounding, so both directions are kept)
        self.dist = [[0.0] * n for _ in range(n)]
        self.clear = [[False] * n for _ in range(n)]
        for i in range(1, n):
            for j in range(1, n):
                if i != j:
                    pi, pj = self.nodes[i], self.nodes[j]
                    self.dist[i][j] = float(np.hypot(pj[0] - pi[0], pj[1] - pi[1]))
                    self.clear[i][j] = _segment_clear(pi, pj, lo, hi)


def _outline(dock: DockConfig, margin: float) -> _Outline:
    key = (dock.depth / 2, dock.width / 2, dock.wall_thickness / 2, float(margin))
    out = _OUTLINES.get(key)
    if out is None:
        if len(_OUTLINES) >= _MAX_OUTLINES:
            _OUTLINES.clear()
        out = _OUTLINES[key] = _Outline(*key)
    return out


def approach_length(origin, center, theta: float, dock: DockConfig, margin: float) -> float:
    """Length [m] of the shortest path from ``origin`` (world, m) to the approach point of
    the U at ``(center, theta)`` around its outline.

    The outline is the U's outer rectangle grown by ``margin`` [m]; the approach point lies
    on the dock axis 0.5 m out from that rectangle's open-face side (the path from there into
    the berth is the same for every reading). The shortest path around a convex obstacle runs
    through its corners, so it is found on the visibility graph of origin, goal and the four
    corners. An origin inside the outline (in or at the berth) gets the straight distance.
    """
    c, s = math.cos(theta), math.sin(theta)
    dx, dy = float(origin[0]) - float(center[0]), float(origin[1]) - float(center[1])
    a = (c * dx + s * dy, -s * dx + c * dy)  # origin in the dock frame
    g = _outline(dock, margin)
    lo, hi, nodes = g.lo, g.hi, g.nodes
    # the origin's edges to nodes 1-5 (the origin is always the first node settled)
    d0 = [0.0] + np.hypot(g.xs - a[0], g.ys - a[1]).tolist()
    if lo[0] < a[0] < hi[0] and lo[1] < a[1] < hi[1]:
        return d0[1]
    n = len(nodes)
    dist = [math.inf] * n
    dist[0] = 0.0
    done = [False] * n
    for _ in range(n):  # Dijkstra on six nodes
        i = -1
        for k in range(n):  # the first unsettled node of least distance
            if not done[k] and (i < 0 or dist[k] < dist[i]):
                i = k
        if i == 1 or not math.isfinite(dist[i]):
            break
        done[i] = True
        for j in range(1, n):
            if done[j]:
                continue
            if i == 0:
                if _segment_clear(a, nodes[j], lo, hi):
                    dist[j] = min(dist[j], dist[i] + d0[j])
            elif g.clear[i][j]:
                dist[j] = min(dist[j], dist[i] + g.dist[i][j])
    return float(dist[1])


__all__ = ["approach_length"]
