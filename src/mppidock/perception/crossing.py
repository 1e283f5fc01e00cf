"""An over-long wall line cut where another wall crosses it (docs/perception.md, "A wall's
line that runs on past its end").

A side wall's line takes in the returns of a quay face just behind the back wall (0.5 m
behind it, say): the quay face crosses the line's inlier band at right angles, its returns
there, spread along the beams by the range noise, fill the gap between the wall's end and
the face, and the line runs on past the wall by the gap. Longer than any wall of the U, it
cannot be used, and with no gap left in its returns ``linejoin.cut_long_lines`` cannot cut
it. The quay face is a line of its own: where it crosses the long line is where the wall
ends at the latest, so the long line is also cut there.
"""

from __future__ import annotations

import math

import numpy as np

from mppidock.perception.config import PerceptionConfig
from mppidock.perception.lines import Line, _make_line


def cut_at_crossings(points: np.ndarray, lines: list[Line], max_len: float,
                     origin: np.ndarray, config: PerceptionConfig) -> list[Line]:
    """``lines`` and, for each line longer than ``max_len`` [m] that another of ``lines``
    crosses (their directions more than 45 deg apart, the crossing within the long line's
    extent and within ``corner_tol`` of the other line's segment), the parts of the long
    line's returns on either side of the crossing, ``corner_exclusion`` clear of it, each a
    line of its own (TLS) when it keeps ``line_min_inliers`` returns and
    ``line_min_length``. The long line stays in the list (no reading uses it)."""
    out = list(lines)
    for ln in lines:
        if ln.length <= max_len:
            continue
        te = ln.ends @ ln.direction
        lo, hi = float(te.min()), float(te.max())
        t_all = points @ ln.direction
        band = np.flatnonzero((np.abs(points @ ln.normal - ln.offset) < config.ransac_threshold)
                              & (t_all >= lo - 1e-9) & (t_all <= hi + 1e-9))
        for other in lines:
            if other is ln or abs(float(ln.normal @ other.normal)) > math.sqrt(0.5):
                continue
            x = np.linalg.solve(np.array([ln.normal, other.normal]),
                                np.array([ln.offset, other.offset]))
            tc = float(x @ ln.direction)
            if not lo < tc < hi:
                continue
            to = other.ends @ other.direction
            tx = float(x @ other.direction)
            if tx < float(to.min()) - config.corner_tol or tx > float(to.max()) + config.corner_tol:
                continue
            t = t_all[band]
            for part in (band[t < tc - config.corner_exclusion],
                         band[t > tc + config.corner_exclusion]):
                if part.size < config.line_min_inliers:
                    continue
                new = _make_line(points[part], part, origin)
                if new is not None and new.length >= config.line_min_length:
                    out.append(new)
    return out


__all__ = ["cut_at_crossings"]
