"""The score of a trial's campaign, and the pruning bound (docs/scaling.md, "Objective").

A trial's score, maximised, orders trials by the Wilson lower bound of their success rate
first; median docking time and smoothness only break ties between equal success counts::

    score = L + tie * (0.5 * fast + 0.5 * smooth)

    L      Wilson 95 % lower bound of k successes in the n planned episodes (errors and
           episodes not run count as failures)
    fast   1 - median(docked_at_s over the successes) / duration   (0 without a success)
    smooth 1 / (1 + median(thrust_rate_mean_n) / SMOOTH_REF_N)    (0 without a value)
    tie    half the smallest step of L between k and k + 1 successes out of n

``fast`` and ``smooth`` lie in [0, 1], so the tie-breakers add less than ``tie``, less than
one more success adds to ``L``: a trial with more successes always scores higher (for the
same ``n``), whatever its time and smoothness.

Pruning (:func:`best_possible`): after a trial's first episodes, its score can be no higher
than the one it would reach if every remaining episode succeeded, as fast and smoothly as
possible. When that is below the best finished trial's score it cannot win, and it stops.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import cache

import numpy as np

from mppidock.evaluation.stats import wilson_interval

# N, the per-step thrust change (metric thrust_rate_mean_n, docs/outputs.md) at which the
# smoothness figure is 0.5; the order of the unsmoothed default's 0.17 N (docs/mppi.md,
# "Smoothing"): mppidock's own scale, not a physical constant.
SMOOTH_REF_N = 0.1


def wilson_lower(k: int, n: int) -> float:
    """Wilson 95 % lower bound of ``k`` successes in ``n`` episodes."""
    return wilson_interval(k, n)[0]


@cache
def tie_scale(n: int) -> float:
    """Half the smallest increase of the Wilson lower bound from ``k`` to ``k + 1``
    successes out of ``n`` (``k`` = 0 .. n - 1): the most the tie-breakers may add."""
    steps = [wilson_lower(k + 1, n) - wilson_lower(k, n) for k in range(n)]
    return 0.5 * min(steps)


def _median(values) -> float | None:
    v = [float(x) for x in values if x is not None and math.isfinite(float(x))]
    return float(np.median(v)) if v else None


def score_records(records: Sequence[dict], planned: int, duration_s: float) -> dict:
    """The score of a trial from its episode records (see the module docstring).

    Returns ``{"score", "wilson_lower", "successes", "episodes", "planned",
    "median_docked_s", "median_thrust_rate_n", "fast", "smooth"}``."""
    metrics = [r["metrics"] for r in records]
    k = sum(bool(m.get("success")) for m in metrics)
    lower = wilson_lower(k, planned)
    docked = _median(m.get("docked_at_s") for m in metrics if m.get("success"))
    rate = _median(m.get("thrust_rate_mean_n") for m in metrics)
    fast = max(0.0, 1.0 - docked / duration_s) if docked is not None else 0.0
    smooth = 1.0 / (1.0 + rate / SMOOTH_REF_N) if rate is not None else 0.0
    score = lower + tie_scale(planned) * (0.5 * fast + 0.5 * smooth)
    return {"score": score, "wilson_lower": lower, "successes": k, "episodes": len(metrics),
            "planned": planned, "median_docked_s": docked, "median_thrust_rate_n": rate,
            "fast": fast, "smooth": smooth}


def best_possible(records: Sequence[dict], planned: int) -> float:
    """The highest score a trial can still reach: every episode not yet recorded docks, the
    tie-breakers at their maximum."""
    k = sum(bool(r["metrics"].get("success")) for r in records)
    return wilson_lower(min(planned, k + planned - len(records)), planned) + tie_scale(planned)


__all__ = ["SMOOTH_REF_N", "best_possible", "score_records", "tie_scale", "wilson_lower"]
