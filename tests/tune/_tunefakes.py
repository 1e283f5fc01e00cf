"""Fake episode functions for the tune and Ray tests (module level: importable by workers).

``tune_episode`` docks with a probability that peaks where ``cost.w_dock_goal`` is 3 (a
landscape the tuner can climb); everything is drawn from the episode seed and the weight,
never from the configuration's name, so a trial's result depends only on its values.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parents[1] / "evaluation"))
import _evalfakes  # noqa: E402

CALLS: list[tuple] = []  # (config name, seed) of every call in this process
STOP_AT: list[int] = []  # raise KeyboardInterrupt at this call (1-based), once


def tune_episode(spec):
    CALLS.append((spec.config.name, spec.seed))
    if STOP_AT and len(CALLS) == STOP_AT[0]:
        STOP_AT.clear()
        raise KeyboardInterrupt("test interrupt")
    w = spec.config.cost.w_dock_goal
    rng = np.random.default_rng([spec.seed, int(round(w * 1e6))])
    p = math.exp(-math.log(w / 3.0) ** 2)
    m = _evalfakes.fake_metrics(spec)
    success = bool(rng.random() < p)
    m.update(outcome="docked" if success else "timeout", success=success,
             strict_success=success, collided=False,
             docked_at_s=float(rng.uniform(20, 60)) if success else None,
             thrust_rate_mean_n=float(rng.uniform(0.02, 0.2)))
    return m
