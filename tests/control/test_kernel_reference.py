"""The compiled kernel equals a plain numpy evaluation through the shared vessel model.

``reference.py`` recomputes the rollouts with :func:`mppidock.vessel.model.integrate` and every
cost term with the numpy specification :mod:`mppidock.control.evaluate` (from the named
configuration fields); here the kernel (:func:`perturb`,
:func:`rollout_costs`) must agree with it to 1e-9 (absolute) on the costs, on every per-term
column and on the stored trajectories, for both formulations and both integrators, from starts
chosen so that every term is exercised.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

sys.path.insert(0, str(Path(__file__).resolve().parent))
import reference as ref  # noqa: E402

from mppidock.config import CostConfig, DockConfig, VesselParams  # noqa: E402
from mppidock.control import kernel as K  # noqa: E402
from mppidock.control.evaluate import hull_clearance  # noqa: E402
from mppidock.control.field import C_CTG, build_field, wall_clearance  # noqa: E402
from mppidock.control.obstacle_grid import _distance_field  # noqa: E402
from mppidock.control.obstacles import ObstacleField  # noqa: E402
from mppidock.control.terms import (  # noqa: E402
    COST_TERM_NAMES,
    hull_points,
    settings_vector,
    weight_vector,
)
from mppidock.vessel.model import param_vector, wrap_angle  # noqa: E402

ATOL = 1e-9
DOCK = DockConfig()
DT = 0.1
KS, TS = 64, 20


def paper_cost() -> CostConfig:
    """``paper_config().cost`` (the preset builds a full Config, which needs perception)."""
    try:
        from mppidock.config import paper_config

        return paper_config().cost
    except ImportError:  # perception mid-edit elsewhere: the same preset, spelled out
        return CostConfig(formulation="paper", speed_penalty="paper", w_dock_goal=1.0,
                          w_max_speed=5.0, w_dock_entrance=3.0, w_collision=0.0,
                          w_arrival=0.0, w_terminal=0.0, w_hold=0.0)


COSTS = {
    "geodesic": CostConfig(),
    "paper": paper_cost(),
    # geodesic with the paper's entrance term, two-sided speed penalty and thrust rate on
    "geodesic+entrance": CostConfig(w_dock_entrance=3.0, speed_penalty="paper",
                                    w_thrust_rate=0.5),
}

# Dock-frame starts (x, y, heading, u, v, r) chosen to exercise every term.
# No start on a grid line (the field's cells are 0.1 m): the descent direction jumps across
# a cell edge, and a sample that keeps its start's line (the zero-thrust one, a pure surge
# along an axis) reads from one cell or the other by the last bit of the kernel's arithmetic.
STARTS = {
    "far off the grid": (-23.0, 6.0, 0.4, 0.9, 0.1, 0.1),  # beyond the 20 m half extent
    "open water": (-9.013, -3.027, 0.2, 0.6, 0.0, -0.1),
    "at the port wall": (0.013, 1.507, 0.0, 0.0, 0.4, 0.0),  # sliding into it: clearance, collision
    "at a wall end": (-2.313, -2.007, 0.3, 0.3, 0.0, 0.2),
    "inside the berth": (0.213, 0.107, 0.1, 0.1, 0.0, 0.0),  # arrival, hold, goal orientation
    "behind the back wall": (3.413, 0.207, math.pi, 0.3, 0.0, 0.0),
    "at the entry point": (-2.013, 0.207, 0.0, 0.2, 0.0, 0.0),
}


def world_state(pose, start):
    c, s = math.cos(pose[2]), math.sin(pose[2])
    dx, dy, dpsi, u, v, r = start
    return np.array([pose[0] + c * dx - s * dy, pose[1] + s * dx + c * dy,
                     float(wrap_angle(pose[2] + dpsi)), u, v, r])


def obstacle_field_near(x0, rng, n=6, spread=2.5) -> ObstacleField:
    """A distance field with ``n`` obstacle cells scattered within ``spread`` m of ``x0``."""
    h, cap, half = 0.25, 3.0, 12.0
    nx = int(round(2 * half / h)) + 1
    x0g, y0g = x0[0] - half, x0[1] - half
    cells = x0[:2] + rng.uniform(-spread, spread, (n, 2))
    ci = np.rint((cells[:, 0] - x0g) / h).astype(np.int64)
    cj = np.rint((cells[:, 1] - y0g) / h).astype(np.int64)
    D = np.empty((nx, nx))
    _distance_field(D, ci, cj, h, cap)
    return ObstacleField(D, x0g, y0g, h, cap)


def run_kernel(x0, applied, p, w, integrator, pose, field, cost, vessel, entrance,
               store_traj=True, f_prev=None, obstacles=None):
    Kn, T = applied.shape[2], applied.shape[1]
    costs = np.empty(Kn)
    terms = np.empty((K.N_TERMS, Kn))
    traj = np.empty((3, T + 1, Kn)) if store_traj else np.empty((3, 1, 1))
    dock = np.array([pose[0], pose[1], pose[2], math.cos(pose[2]), math.sin(pose[2])])
    f_prev = np.zeros(4) if f_prev is None else f_prev
    K.rollout_costs(x0, applied, f_prev, p, w, DT,
                    K.INTEG_EULER if integrator == "euler" else K.INTEG_RK4, dock,
                    field.data, field.meta(), weight_vector(cost),
                    settings_vector(cost, DOCK, vessel, entrance), hull_points(vessel),
                    field.walls, costs, terms, traj, store_traj, *obstacle_args(obstacles, cost,
                                                                               vessel))
    return costs, terms, traj


def obstacle_args(obstacles, cost, vessel):
    """The kernel's ``obs, obs_meta, has_obs`` for an ObstacleField (or None), with the
    controller's gate."""
    if obstacles is None:
        return np.zeros((2, 2)), np.zeros(5), False
    gate = math.sqrt(2.0) * math.hypot(vessel.length / 2, vessel.beam / 2) + cost.d_warn + 1e-9
    return obstacles.data, np.append(obstacles.meta(), gate), True


@pytest.mark.parametrize("integrator", ["euler", "rk4"])
@pytest.mark.parametrize("name", list(COSTS))
def test_rollout_costs_equal_the_numpy_reference(name, integrator):
    cost = COSTS[name]
    # Quadratic damping under rk4 so the |u| branches of the shared model are exercised too.
    vessel = (VesselParams(d11q=5.0, d22q=5.0, d33q=0.5) if integrator == "rk4"
              else VesselParams())
    field = build_field(DOCK, cost)
    p = param_vector(vessel)
    rng = np.random.default_rng([sorted(COSTS).index(name), integrator == "rk4"])
    seen = np.zeros(K.N_TERMS, dtype=bool)
    clipped = 0
    for i, (label, start) in enumerate(STARTS.items()):
        pose = np.array([rng.uniform(-20, 20), rng.uniform(-20, 20), rng.uniform(-math.pi,
                                                                                 math.pi)])
        x0 = world_state(pose, start)
        # Current and wind on every other start (rollouts see the disturbance vector).
        w = (np.array([0.1, -0.05, 0.5, -0.3, 0.05]) * rng.uniform(0.5, 1.5)
             if i % 2 else np.zeros(5))
        U = rng.uniform(-4.0, 4.0, (TS, 4))
        eps = rng.standard_normal((4, 5, KS)).astype(np.float32)
        applied = np.empty((4, TS, KS))
        ctrl = np.empty(KS)
        K.perturb(U, eps, 2.5, vessel.thrust_min, vessel.thrust_max, True, True, applied, ctrl,
                  np.zeros(4), math.inf)
        clipped += int(np.sum(np.abs(applied) == vessel.thrust_max))
        f_prev = U[-1]  # the command applied before the call (thrust rate's first step)
        obstacles = obstacle_field_near(x0, rng) if i % 3 != 2 else None
        for entrance in (True, False):
            costs, terms, traj = run_kernel(x0, applied, p, w, integrator, pose, field, cost,
                                            vessel, entrance, f_prev=f_prev,
                                            obstacles=obstacles)
            S = ref.Setup(cost, DOCK, vessel, field, entrance, obstacles)
            rc, rt, states = ref.rollout_costs(S, x0, applied, p, w, DT, integrator, pose,
                                               prev_thrust=f_prev)
            where = f"{name} {integrator} {label} entrance={entrance}"
            np.testing.assert_allclose(costs, rc, rtol=0, atol=ATOL, err_msg=where)
            for t in range(K.N_TERMS):
                np.testing.assert_allclose(terms[t], rt[t], rtol=0, atol=ATOL,
                                           err_msg=f"{where} term {t}")
            np.testing.assert_allclose(terms.sum(axis=0), costs, rtol=0, atol=ATOL)
            np.testing.assert_allclose(traj[0], states[:, :, 0], rtol=0, atol=ATOL)
            np.testing.assert_allclose(traj[1], states[:, :, 1], rtol=0, atol=ATOL)
            # The kernel carries psi unwrapped; integrate() wraps it: compare modulo 2 pi.
            np.testing.assert_allclose(wrap_angle(traj[2] - states[:, :, 2]), 0.0, rtol=0,
                                       atol=ATOL)
            seen |= np.any(terms != 0.0, axis=1)
            if i == 0:  # storing the trajectories changes nothing else
                c2, t2, _ = run_kernel(x0, applied, p, w, integrator, pose, field, cost,
                                       vessel, entrance, store_traj=False, f_prev=f_prev,
                                       obstacles=obstacles)
                np.testing.assert_array_equal(c2, costs)
                np.testing.assert_array_equal(t2, terms)
    assert clipped > 0  # some samples ran into the thrust limits
    names = np.array(COST_TERM_NAMES)
    weighted = weight_vector(cost) > 0
    # Every term with a non-zero weight contributed somewhere; zero-weight terms never did.
    assert list(names[weighted & ~seen]) == []
    assert not np.any(seen & ~weighted)


def test_every_term_is_weighted_in_some_configuration():
    # The parametrised comparison above only proves terms whose weights are non-zero; between
    # the three configurations all of them are.
    on = np.zeros(K.N_TERMS, dtype=bool)
    for cost in COSTS.values():
        on |= weight_vector(cost) > 0
    assert on.all()


def test_hull_clearance_is_not_skipped_just_outside_the_gate():
    # Regression: rollout_costs looks at the hull points only where the center is within
    # reach of a wall. When that was read from the grid's bilinear clearance without a
    # margin, this state (grid clearance 1.05955 m, just above 0.55902 + 0.5) was skipped
    # although a hull point sits 0.49946 m from the starboard wall's corner, inside d_warn:
    # the paper's level 5 (x w 2 = 10) was lost. (The gate now takes the exact distance,
    # 1.05844 m here, and the grid holds the cost-to-go only.)
    cost = COSTS["paper"]
    vessel = VesselParams()
    base = np.array([3.102548, -2.161529, -2.788188, 0.0, 0.0, 0.0])
    assert hull_clearance(base[None], (0.0, 0.0, 0.0), DOCK, vessel)[0] < cost.d_warn
    zero = np.zeros((4, 1, 1))  # at rest, no thrust: the state after the step is x0 itself
    rng = np.random.default_rng(8)
    for k in range(300):
        x0 = base.copy()
        if k:
            x0[:3] += rng.normal(0.0, [0.02, 0.02, 0.05])
        for name in ("paper", "geodesic"):
            c = COSTS[name]
            f = build_field(DOCK, c)
            _, terms, _ = run_kernel(x0, zero, param_vector(vessel), np.zeros(5), "euler",
                                     np.zeros(3), f, c, vessel, True, store_traj=False)
            rc, rt, _ = ref.rollout_costs(ref.Setup(c, DOCK, vessel, f, True), x0, zero,
                                          param_vector(vessel), np.zeros(5), DT, "euler",
                                          (0.0, 0.0, 0.0))
            assert terms[K.T_CLEARANCE, 0] == pytest.approx(rt[K.T_CLEARANCE, 0], abs=ATOL), x0
            if k == 0 and name == "paper":
                assert terms[K.T_CLEARANCE, 0] == pytest.approx(10.0)  # 2.0 * level 5


def test_hull_clearance_gate_is_exact():
    # The kernel skips a sample's hull points when its center's _walls_g (d |d| of the exact
    # distance to the nearest wall box) is at least (reach + d_warn + 1e-6)^2, reach the
    # farthest hull point from the center: every hull point is then beyond d_warn (the
    # distance is 1-Lipschitz), so the skip loses no clearance cost. Checked on random poses
    # around the berth, with the kernel's own functions, and with poses just outside it.
    cost, vessel = COSTS["geodesic"], VesselParams()
    field = build_field(DOCK, cost)
    B = K._wall_tuple(field.walls)
    _, thr = K.near_wall_gate(hull_points(vessel), cost.d_warn)
    rng = np.random.default_rng(10)
    n = 100_000
    X = np.zeros((n, 6))
    X[:, 0] = rng.uniform(-4.5, 4.5, n)
    X[:, 1] = rng.uniform(-4.5, 4.5, n)
    X[:, 2] = rng.uniform(-math.pi, math.pi, n)
    g = np.array([K._walls_g(x, y, B) for x, y in X[:, :2]])
    dmin = hull_clearance(X, (0.0, 0.0, 0.0), DOCK, vessel)
    skipped = g >= thr
    assert 0.2 < skipped.mean() < 0.9  # both kinds of pose are there
    assert not np.any(skipped & (dmin < cost.d_warn))
    # the closest any skipped pose comes: within a few cm of d_warn (the bound is tight)
    assert dmin[skipped].min() < cost.d_warn + 0.05


# --- perturb ------------------------------------------------------------------------------

@pytest.mark.parametrize("knots", [1, 2, 5, 21])
@pytest.mark.parametrize("specials", [(True, True), (False, False), (True, False)])
def test_perturb_equals_the_numpy_reference(knots, specials):
    null_sample, zero_sample = specials
    rng = np.random.default_rng(knots)
    T, Kn, sigma = 21, 64, 3.0
    U = rng.uniform(-5.0, 5.0, (T, 4))
    eps = rng.standard_normal((4, knots, Kn)).astype(np.float32)
    applied = np.full((4, T, Kn), np.nan)
    ctrl = np.full(Kn, np.nan)
    K.perturb(U, eps, sigma, -6.0, 6.0, null_sample, zero_sample, applied, ctrl,
              np.zeros(4), math.inf)
    ra, rc = ref.perturb(U, eps, sigma, -6.0, 6.0, null_sample, zero_sample)
    np.testing.assert_allclose(applied, ra, rtol=0, atol=ATOL)
    np.testing.assert_allclose(ctrl, rc, rtol=0, atol=ATOL)
    # Clipped to the limits, and the limits are reached.
    assert applied.min() == -6.0 and applied.max() == 6.0
    # At the knot instants (every (T - 1) / (knots - 1) = 5 steps for 5 knots) the noise is
    # the knot's own value; between knots linear (checked by the reference above).
    if knots > 1:
        first = 2 if null_sample else 0  # skip the special samples
        for j in range(knots):
            t = j * (T - 1) // (knots - 1)
            want = np.clip(U[t][:, None] + sigma * eps[:, j, first:].astype(float), -6, 6)
            np.testing.assert_allclose(applied[:, t, first:], want, atol=1e-12)
    if null_sample:
        np.testing.assert_array_equal(applied[:, :, 0], np.clip(U.T, -6, 6))
        # U within the limits: the nominal sample's control cost is exactly 0
        assert ctrl[0] == pytest.approx(0.0, abs=1e-12)
    if zero_sample:
        np.testing.assert_array_equal(applied[:, :, 1], 0.0)
        # U . (0 - U) summed: -sum |U_t|^2
        assert ctrl[1] == pytest.approx(-np.sum(U * U), abs=ATOL)


@pytest.mark.parametrize("max_step", [0.05, 0.4, 2.0])
def test_rate_limited_perturb_equals_the_numpy_reference(max_step):
    """MPPIConfig.thrust_rate_limit: every sample (the special ones too) moves at most
    max_step per step, from the command applied before the call."""
    rng = np.random.default_rng(7)
    T, Kn, sigma = 21, 64, 3.0
    U = rng.uniform(-5.0, 5.0, (T, 4))
    eps = rng.standard_normal((4, 5, Kn)).astype(np.float32)
    f_prev = rng.uniform(-6.0, 6.0, 4)
    applied = np.full((4, T, Kn), np.nan)
    ctrl = np.full(Kn, np.nan)
    K.perturb(U, eps, sigma, -6.0, 6.0, True, True, applied, ctrl, f_prev, max_step)
    ra, rc = ref.perturb(U, eps, sigma, -6.0, 6.0, True, True)
    ra, rc = ref.rate_limit(U, ra, rc, f_prev, max_step)
    np.testing.assert_allclose(applied, ra, rtol=0, atol=ATOL)
    np.testing.assert_allclose(ctrl, rc, rtol=0, atol=ATOL)
    steps = np.diff(np.concatenate([np.repeat(f_prev[:, None, None], Kn, axis=2), applied],
                                   axis=1), axis=1)
    assert np.abs(steps).max() <= max_step + 1e-12
    # the limit binds (else the test would not see the clamp) and the bounds still hold
    assert np.isclose(np.abs(steps).max(), max_step)
    assert applied.min() >= -6.0 and applied.max() <= 6.0
    # the zero-thrust sample ramps toward 0 at the limit
    np.testing.assert_allclose(applied[:, 0, 1], f_prev - np.clip(f_prev, -max_step,
                                                                   max_step), atol=1e-12)


def test_perturb_with_one_sample_and_one_step():
    U = np.array([[1.0, -2.0, 3.0, 7.0]])  # 7 N above the 6 N limit
    eps = np.array([[[0.5]], [[0.0]], [[-1.0]], [[0.0]]], dtype=np.float32)
    applied = np.empty((4, 1, 1))
    ctrl = np.empty(1)
    # zero_sample needs K > 1: sample 0 is the (clipped) nominal, nothing else.
    K.perturb(U, eps, 2.0, -6.0, 6.0, True, True, applied, ctrl,
                  np.zeros(4), math.inf)
    np.testing.assert_array_equal(applied[:, 0, 0], [1.0, -2.0, 3.0, 6.0])
    # ctrl = U . (clip(U) - U) = 7 * (6 - 7) = -7
    assert ctrl[0] == pytest.approx(-7.0)
    K.perturb(U, eps, 2.0, -6.0, 6.0, False, False, applied, ctrl, np.zeros(4), math.inf)
    # 1 + 2 * 0.5 = 2, -2, 3 + 2 * (-1) = 1, clip(7) = 6; ctrl = 1*1 + 0 + 3*(-2) + 7*(-1) = -12
    np.testing.assert_array_equal(applied[:, 0, 0], [2.0, -2.0, 1.0, 6.0])
    assert ctrl[0] == pytest.approx(-12.0)


# --- weights and averaging ----------------------------------------------------------------

def test_path_weights_and_weighted_sequence_equal_the_reference():
    rng = np.random.default_rng(9)
    costs = rng.uniform(0.0, 50.0, 500)
    weights = np.empty(500)
    for lam in (0.1, 3.0, 1e3):
        ess = K.path_weights(costs, lam, weights)
        rw, ress = ref.path_weights(costs, lam)
        np.testing.assert_allclose(weights, rw, rtol=1e-12, atol=1e-300)
        assert ess == pytest.approx(ress, rel=1e-12)
    applied = rng.uniform(-6, 6, (4, 7, 500))
    out = np.empty((7, 4))
    order = np.array([3, 499, 0], dtype=np.int64)
    picked = np.empty((4, 7, 3))
    K.weighted_sequence(weights, applied, out, order, picked)
    np.testing.assert_allclose(out, np.einsum("k,itk->ti", weights, applied), atol=1e-12)
    np.testing.assert_array_equal(picked, applied[:, :, order])


def test_rotate_matches_trigonometry_over_a_step():
    # Order-13 Taylor series: the first dropped term bounds the error, |dpsi|^14 / 14!
    # (1.1e-11 at 1 rad, 7e-15 at the 0.6 rad a rollout step turns at most).
    for dpsi in np.linspace(-1.0, 1.0, 41):
        bound = abs(dpsi) ** 14 / math.factorial(14) + 1e-15
        c, s = K.rotate(math.cos(0.3), math.sin(0.3), dpsi)
        assert abs(c - math.cos(0.3 + dpsi)) <= bound
        assert abs(s - math.sin(0.3 + dpsi)) <= bound


# --- diverged rollouts --------------------------------------------------------------------

@pytest.mark.parametrize("start, wind", [
    ((-5.0, 0.0, 0.0, 0.3, 0.0, 0.0), 6.0),  # overflows to NaN: a segfault before the fix
    ((-5.0, 0.0, 0.0, 1.5, 1.0, 0.0), 0.0),  # spins at ~60 rad/s: cost -6e59 before the fix
])
def test_diverging_euler_rollouts_cost_more_and_do_not_crash(start, wind):
    # Forward Euler at dt = 0.1 s is unstable for this model at high yaw rates: under the
    # maximum yaw moment (thrust +-[6, -6, 6, -6]) the shared model itself spins up without
    # bound (and overflows with a 6 N wind) within the 5 s horizon. The kernel must neither
    # read outside its grid (NaN indices) nor let such a sample win the weighting (with
    # |dpsi| > 1 per step the rotation series grew (cos, sin) without bound and the heading
    # terms 1 - cos went hugely negative).
    cost, vessel = COSTS["geodesic"], VesselParams()
    field = build_field(DOCK, cost)
    p = param_vector(vessel)
    w = np.array([0.0, 0.0, wind, 0.0, 0.0])
    x0 = np.array(start)
    thrusts = np.array([[0.0, 0.0, 0.0, 0.0], [6.0, -6.0, 6.0, -6.0], [-6.0, 6.0, -6.0, 6.0],
                        [6.0, -6.0, 6.0, 0.0]])
    applied = np.repeat(thrusts.T[:, None, :], 50, axis=1)  # (4, 50, 4), constant
    with np.errstate(all="ignore"):
        states = ref.rollouts(x0, applied, p, w, DT, "euler")
    assert np.all(np.isfinite(states[:, 0]))
    r_max = np.nanmax(np.abs(states[:, 1:, 5]), axis=0)
    assert np.all(~(r_max[:2] < 30.0))  # the max-yaw pair spins up (or overflows: NaN)
    costs, terms, traj = run_kernel(x0, applied, p, w, "euler", np.zeros(3), field, cost,
                                    vessel, True)
    rc, rt, _ = ref.rollout_costs(ref.Setup(cost, DOCK, vessel, field, True), x0,
                                  applied[:, :, :1], p, w, DT, "euler", (0.0, 0.0, 0.0))
    assert costs[0] == pytest.approx(rc[0], abs=ATOL)  # the sane sample is unaffected
    for k in (1, 2):
        assert not (costs[k] <= costs[0])  # NaN, inf or larger: never preferred
    for k in (1, 2, 3):
        finite = np.isfinite(terms[:, k])
        assert np.all(terms[finite, k] >= 0.0)  # no term went negative


def test_non_finite_start_reads_no_memory_outside_the_field():
    cost, vessel = COSTS["geodesic"], VesselParams()
    field = build_field(DOCK, cost)
    for bad in (np.nan, np.inf, -np.inf):
        x0 = np.array([bad, 0.0, 0.0, 0.0, 0.0, 0.0])
        costs, _, _ = run_kernel(x0, np.zeros((4, 3, 2)), param_vector(vessel), np.zeros(5),
                                 "euler", np.zeros(3), field, cost, vessel, True)
        assert not np.any(np.isfinite(costs))
        s = field.lookup(np.array([[bad, 0.0]]))[0]
        assert not np.isfinite(s[C_CTG])


@settings(max_examples=200, deadline=None)
@given(x=st.floats(-6.0, 6.0), y=st.floats(-6.0, 6.0))
def test_kernel_wall_clearance_equals_the_field_one(x, y):
    """The kernel's closed-form hull-point clearance (one square root of the least d |d|)
    equals field.wall_clearance (a hypot per box), inside the walls too."""
    walls = build_field(DOCK, CostConfig()).walls
    want = wall_clearance(np.array([[x, y]]), DOCK)[0]
    assert K.walls_clearance(x, y, tuple(walls.ravel())) == pytest.approx(want, abs=1e-12)


def test_near_wall_samples_costed_one_by_one_or_all_together_agree():
    """A step with a few samples within reach of a wall costs their hull clearance one by one,
    a step with many costs every sample in loops over all of them: each sample gets what it
    gets when rolled out alone (K = 1, where any near-wall step takes the second way)."""
    cost = CostConfig()
    field = build_field(DOCK, cost)
    vessel = VesselParams()
    p = param_vector(vessel)
    x0 = world_state(DOCK.pose, (-3.3, 2.0, 0.0, 0.2, 0.1, 0.0))  # 1.2 m off the port wall end
    applied = np.clip(np.random.default_rng(0).normal(0.0, 6.0, (4, TS, KS)), -6.0, 6.0)
    costs, terms, traj = run_kernel(x0, applied, p, np.zeros(5), "euler", DOCK.pose, field,
                                    cost, vessel, False)
    # How many centers are within reach at each step (the kernel's own test, recomputed).
    _, thr = K.near_wall_gate(hull_points(vessel), cost.d_warn)
    B = K._wall_tuple(field.walls)
    c, s = math.cos(DOCK.yaw), math.sin(DOCK.yaw)
    near = []
    for t in range(1, TS + 1):
        dx, dy = traj[0, t] - DOCK.x, traj[1, t] - DOCK.y
        local = np.column_stack([c * dx + s * dy, -s * dx + c * dy])
        near.append(sum(K._walls_g(px, py, B) < thr for px, py in local))
    assert any(0 < m and 8 * m < KS for m in near), near  # one by one
    assert any(8 * m >= KS for m in near), near  # all together
    assert terms[K.T_CLEARANCE].max() > 0  # and the clearance term does cost something
    for k in range(KS):
        one_c, one_t, _ = run_kernel(x0, applied[:, :, k:k + 1].copy(), p, np.zeros(5),
                                     "euler", DOCK.pose, field, cost, vessel, False)
        assert one_c[0] == pytest.approx(costs[k], abs=ATOL)
        np.testing.assert_allclose(one_t[:, 0], terms[:, k], atol=ATOL)


def test_thrust_rate_sums_squared_changes_from_the_previous_command():
    vessel = VesselParams()
    x0 = world_state(DOCK.pose, (-5.0, 0.0, 0.0, 0.2, 0.0, 0.0))
    applied = np.zeros((4, 2, 2))
    applied[:, 0, 0] = [1.0, 0.0, 0.0, 0.0]
    applied[:, 1, 0] = [1.0, 2.0, 0.0, 0.0]
    applied[:, :, 1] = [[0.0], [0.0], [0.0], [1.0]]  # sample 1 keeps the previous command
    prev = np.array([0.0, 0.0, 0.0, 1.0])
    out = {}
    for wr in (0.0, 0.5):
        cost = CostConfig(w_thrust_rate=wr)
        out[wr] = run_kernel(x0, applied, param_vector(vessel), np.zeros(5), "euler",
                             DOCK.pose, build_field(DOCK, cost), cost, vessel, True,
                             f_prev=prev)
    # sample 0: step 0 (1 - 0)^2 + (0 - 1)^2 = 2, step 1 (2 - 0)^2 = 4: 0.5 x 6 = 3
    np.testing.assert_allclose(out[0.5][1][K.T_THRUST_RATE], [3.0, 0.0], rtol=0, atol=1e-12)
    assert np.all(out[0.0][1][K.T_THRUST_RATE] == 0.0)  # off by default
    others = np.arange(K.N_TERMS) != K.T_THRUST_RATE
    np.testing.assert_array_equal(out[0.5][1][others], out[0.0][1][others])
    np.testing.assert_allclose(out[0.5][0] - out[0.0][0], [3.0, 0.0], rtol=0, atol=1e-9)


def test_obstacle_term_of_fast_spinning_approaches_equals_every_hull_point_read():
    # rollout_costs reads a sample's obstacle field only while its lower bound (lowered by
    # each step's hull-point motion) is below d_warn: samples that start beyond the gate and
    # close in fast while spinning must pay what reading all six hull points at every step
    # gives (the numpy reference reads them all).
    cost, vessel = CostConfig(), VesselParams()
    field = build_field(DOCK, cost)
    p = param_vector(vessel)
    rng = np.random.default_rng(11)
    paid = 0
    for trial in range(3):
        x0 = np.array([-12.0, 4.0 * trial, rng.uniform(-math.pi, math.pi), 1.5, 0.3, 2.0])
        obstacles = obstacle_field_near(x0, rng, n=25, spread=3.0)
        applied = rng.uniform(vessel.thrust_min, vessel.thrust_max, (4, TS, KS))
        costs, terms, _ = run_kernel(x0, applied, p, np.zeros(5), "euler", DOCK.pose, field,
                                     cost, vessel, False, obstacles=obstacles)
        S = ref.Setup(cost, DOCK, vessel, field, False, obstacles)
        _, rt, _ = ref.rollout_costs(S, x0, applied, p, np.zeros(5), DT, "euler", DOCK.pose,
                                     prev_thrust=np.zeros(4))
        paid += np.count_nonzero(rt[K.T_OBSTACLE])
        np.testing.assert_allclose(terms[K.T_OBSTACLE], rt[K.T_OBSTACLE], rtol=0, atol=ATOL)
    assert paid > 10  # samples did come within d_warn
