"""The compiled paths of the sixth speed round against the code they replace: the kept
rollouts' selection (kernel.lowest against np.argsort), their thrust copied out by
kernel.weighted_sequence (its sums against the previous loop, compiled alike) and rolled
out together (kernel.rollout_poses against one sample at a time), PCG64's words made in
numba (noise._pcg64_fill against the bit generator's random_raw), and the branch-free atan2
of the paper formulation's heading error (kernel.atan2_vec against math.atan2)."""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest

from mppidock.config import VesselParams
from mppidock.control import kernel as K
from mppidock.control import noise
from mppidock.vessel.model import param_vector


@numba.njit(**K.JIT_SERIAL)
def _row_sum(weights, row):
    """The inner loop of kernel.weighted_sequence as it was before it copied samples out,
    compiled with the same flags (so reduced in the same order)."""
    acc = 0.0
    for k in range(row.shape[0]):
        acc += weights[k] * row[k]
    return acc


def _weighted_sequence_before(weights, applied, out):
    for t in range(applied.shape[1]):
        for i in range(applied.shape[0]):
            out[t, i] = _row_sum(weights, applied[i, t])


@pytest.mark.parametrize("Kn", [1, 20, 37, 1000, 1024])
def test_lowest_is_argsorts_first_n(Kn):
    rng = np.random.default_rng(Kn)
    costs = rng.uniform(0.0, 100.0, Kn)
    for n in sorted({1, min(5, Kn), min(20, Kn), Kn}):
        order = np.empty(n, dtype=np.int64)
        K.lowest(costs, order)
        np.testing.assert_array_equal(order, np.argsort(costs)[:n])
    # equal costs: by index (a stable sort's order)
    tied = np.round(costs / 25.0)
    order = np.empty(min(20, Kn), dtype=np.int64)
    K.lowest(tied, order)
    np.testing.assert_array_equal(order, np.argsort(tied, kind="stable")[:order.shape[0]])


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
@pytest.mark.parametrize("shape", [(4, 50, 1024), (4, 7, 37), (4, 30, 500), (4, 1, 1)])
def test_weighted_sequence_sums_as_before_and_copies_the_samples(shape, dtype):
    rng = np.random.default_rng(shape[2])
    applied = rng.uniform(-6.0, 6.0, shape).astype(dtype)
    weights = rng.exponential(size=shape[2])
    weights /= weights.sum()
    want = np.empty((shape[1], 4))
    _weighted_sequence_before(weights, applied, want)
    for n in (0, 1, min(20, shape[2])):
        order = rng.permutation(shape[2])[:n].astype(np.int64)
        got = np.empty((shape[1], 4))
        picked = np.empty((4, shape[1], n), dtype=dtype)
        K.weighted_sequence(weights, applied, got, order, picked)
        assert got.tobytes() == want.tobytes()
        np.testing.assert_array_equal(picked, applied[:, :, order])


@pytest.mark.parametrize("integrator", [K.INTEG_EULER, K.INTEG_RK4])
def test_rollout_poses_together_equal_one_at_a_time(integrator):
    rng = np.random.default_rng(4)
    picked = rng.uniform(-6.0, 6.0, (4, 40, 9))
    x0 = np.array([1.0, -2.0, 0.7, 0.3, 0.05, -0.1])
    p = param_vector(VesselParams())
    w = np.array([0.1, -0.05, 1.5, -0.5, 0.2])
    together = np.empty((9, 41, 3))
    K.rollout_poses(x0, picked, p, w, 0.1, integrator, together)
    for q in range(9):
        one = np.empty((1, 41, 3))
        K.rollout_poses(x0, np.ascontiguousarray(picked[:, :, q:q + 1]), p, w, 0.1,
                        integrator, one)
        assert one.tobytes() == together[q:q + 1].tobytes()
    assert np.all(together[:, 0] == x0[:3])
    assert math.isfinite(float(together.sum()))


@pytest.mark.parametrize("seed", [0, 1, 2**63 + 5, 123456789])
def test_pcg64_words_and_state_as_random_raw(seed):
    bitgen = np.random.PCG64(seed)
    state = bitgen.state
    for n in [0, 1, 3, 4, 7, 8, 9, 15, 16, 17, 20480, 20481]:
        want = bitgen.random_raw(n)
        got = np.empty(n, dtype=np.uint64)
        st = noise._pcg64_vector(state["state"])
        noise._pcg64_fill(st, got)
        noise._pcg64_store(state["state"], st)
        np.testing.assert_array_equal(got, want)
        assert state == bitgen.state


@numba.njit(**K.JIT)
def _atan2_rows(y, x, out):
    """kernel.atan2_vec over arrays, compiled with the rollouts' flags (the loop vectorises
    as the paper formulation's stage loop does)."""
    for q in range(y.shape[0]):
        out[q] = K.atan2_vec(y[q], x[q])


def _atan2_error(y, x):
    """Largest error of kernel.atan2_vec against math.atan2, in ulp of the result."""
    out = np.empty_like(y)
    _atan2_rows(y, x, out)
    ref = np.array([math.atan2(a, b) for a, b in zip(y, x, strict=True)])
    ulp = np.spacing(np.maximum(np.abs(ref), np.finfo(float).tiny))
    return float(np.max(np.abs(out - ref) / ulp)), out, ref


def test_atan2_vec_is_math_atan2_to_a_few_ulp():
    """The paper formulation's heading error (kernel.stage_paper) takes its atan2 from
    kernel.atan2_vec: within 4 ulp of math.atan2 all round the circle, at every scale, and
    on the axes and octant edges; 0 at the origin."""
    rng = np.random.default_rng(7)
    ang = rng.uniform(-math.pi, math.pi, 200_000)
    rad = 10.0 ** rng.uniform(-6, 3, ang.size)
    y, x = rad * np.sin(ang), rad * np.cos(ang)
    err, _, _ = _atan2_error(y, x)
    assert err <= 4.0, err
    # the edges: axes, diagonals, the reduction's switch at tan = 0.66, tiny and huge
    t = np.array([0.0, 0.66, np.nextafter(0.66, 1.0), 1.0, 1e-12, 1e12])
    ey = np.concatenate([t, -t, t, -t, np.ones(6), -np.ones(6), [1.0, -1.0, 0.0, 0.0]])
    ex = np.concatenate([np.ones(6), np.ones(6), -np.ones(6), -np.ones(6), t, t,
                         [0.0, 0.0, 1.0, -1.0]])
    ey[ey == 0.0] = 0.0  # no -0: atan2_vec(-0, x < 0) is pi, math.atan2's -pi (see there)
    err, out, ref = _atan2_error(ey, ex)
    assert err <= 4.0, (err, out - ref)
    out = np.empty(1)
    _atan2_rows(np.zeros(1), np.zeros(1), out)
    assert out[0] == 0.0
