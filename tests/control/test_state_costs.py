"""The compiled per-state stage costs (``control.state_costs``) against the numpy evaluator,
the readable specification: every term, both formulations and speed penalties, near and far
from the walls, entrance on and off, and the thrust-rate term."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mppidock.config import CostConfig, DockConfig, VesselParams
from mppidock.control.evaluate import stage_costs
from mppidock.control.field import build_field
from mppidock.control.state_costs import StateCoster

DOCK = DockConfig()
VESSEL = VesselParams()
PAPER = CostConfig(formulation="paper", speed_penalty="paper", w_dock_goal=1.0,
                   w_max_speed=5.0, w_dock_entrance=3.0, w_collision=0.0, w_arrival=0.0,
                   w_terminal=0.0, w_hold=0.0)
CONFIGS = (CostConfig(), CostConfig(speed_penalty="paper"), PAPER,
           dataclasses.replace(PAPER, speed_penalty="excess"),
           CostConfig(w_thrust_rate=0.7, disabled_terms=("velocity",)))
POSE = (10.0, -5.0, 0.4)


def _states(n: int, seed: int) -> np.ndarray:
    """World states about the dock at POSE: inside the berth, at its walls, in front, far."""
    rng = np.random.default_rng(seed)
    c, s = np.cos(POSE[2]), np.sin(POSE[2])
    local = np.column_stack([rng.uniform(-8.0, 25.0, n) * rng.choice([0.3, 1.0], n),
                             rng.uniform(-7.0, 7.0, n)])
    xy = np.column_stack([POSE[0] + c * local[:, 0] - s * local[:, 1],
                          POSE[1] + s * local[:, 0] + c * local[:, 1]])
    return np.column_stack([xy, rng.uniform(-np.pi, np.pi, n), rng.normal(0, 0.5, (n, 2)),
                            rng.normal(0, 0.2, n)])


@pytest.mark.parametrize("cost", CONFIGS, ids=range(len(CONFIGS)))
def test_the_compiled_terms_are_the_numpy_evaluator_s(cost):
    field = build_field(DOCK, cost)
    X = _states(400, 1)
    rng = np.random.default_rng(2)
    f, fp = rng.uniform(-5, 5, (400, 4)), rng.uniform(-5, 5, (400, 4))
    want = stage_costs(X, POSE, cost, DOCK, VESSEL, field, thrust=f, prev_thrust=fp)
    got = StateCoster(cost, DOCK, VESSEL, field)(X, POSE, thrust=f, prev_thrust=fp)
    assert got.shape == want.shape
    # near and far, entrance on and off: every column agrees
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9)
    assert np.count_nonzero(want) > 400  # the states reach many terms, not only zeros


def test_one_state_and_bad_shapes():
    cost = CostConfig(w_thrust_rate=1.0)
    field = build_field(DOCK, cost)
    coster = StateCoster(cost, DOCK, VESSEL, field)
    x = _states(1, 3)
    f, fp = np.ones((1, 4)), np.zeros((1, 4))
    np.testing.assert_allclose(coster(x, POSE, f, fp),
                               stage_costs(x, POSE, cost, DOCK, VESSEL, field, thrust=f,
                                           prev_thrust=fp), rtol=1e-9, atol=1e-9)
    with pytest.raises(ValueError, match="thrust_rate"):
        coster(x, POSE)
    with pytest.raises(ValueError, match=r"\(N, 6\)"):
        coster(np.zeros((2, 5)), POSE, f, fp)
    with pytest.raises(ValueError, match=r"\(1, 4\)"):
        coster(x, POSE, np.ones((2, 4)), fp)
