"""The chosen reading slid along its axis (docs/perception.md, "A wall's line that runs on
past its end"): where the scan shows the berth clearly better a little deeper or shallower,
it is there.

A reading's position along the berth's axis comes from the back wall's line, or, with no
back wall, from the seen extent of the side walls. Both can be wrong by a wall's run-on:
a side wall's line takes in whatever lies in its inlier band just past the back wall (the
face of a quay 0.2-0.5 m behind it: the extent is then that much too long and the pair is
placed half of it too deep), and a stretch of that quay face beside the side wall, at right
angles to it, can be taken for the back wall itself (the reading then lies the gap too
deep). The ray-consistency score sees it: the model's walls then stand where the scan shows
open water or the quay, the true placement is supported by every beam on the walls.
"""

from __future__ import annotations

import math

import numpy as np

from mppidock.perception.config import PerceptionConfig
from mppidock.perception.uscore import Hypothesis, accepted

# the shifts tried along the axis, in wall inlier bands (ransac_threshold, 0.25 m on the
# paper's sensor): up to 3 either way, beyond the largest run-on measured (chosen; the
# benchmark's quay_0.5 views: 0.5-0.7 m)
SLIDE_STEPS = (1, 2, 3)


def slide_along_axis(h: Hypothesis, score, config: PerceptionConfig) -> Hypothesis:
    """``h`` or a copy of it moved along its axis by ``k ransac_threshold`` (``k`` in
    ``+-SLIDE_STEPS``), whichever the scan supports best: a copy replaces ``h`` when it is
    accepted and its score (support less the weighted contradictions) beats ``h``'s by at
    least ``min_support`` beams and 10 % of ``h``'s support (so a reading placed right, whose
    neighbours gain or lose a few beams where the range tolerance ends, stays where it is).
    ``score(h, worth)`` fills in a reading's counts, and its structure checks where
    ``worth(h)`` holds (the score test: a copy that fails it is not taken whatever they
    say)."""
    u = np.array([math.cos(h.theta), math.sin(h.theta)])
    need = h.score + max(config.min_support, 0.1 * h.support)
    best = h

    def worth(m: Hypothesis) -> bool:
        return m.score >= need and m.score > best.score

    for k in SLIDE_STEPS:
        for sgn in (-1.0, 1.0):
            moved = Hypothesis(center=h.center + sgn * k * config.ransac_threshold * u,
                               theta=h.theta, roles=h.roles, kind=h.kind,
                               covariance=h.covariance)
            score(moved, worth)
            if moved.score >= need and moved.score > best.score and accepted(moved, config):
                best = moved
    return best


__all__ = ["slide_along_axis", "SLIDE_STEPS"]
