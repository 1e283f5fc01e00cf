"""MPPI controller: weights, bounds, determinism, warm start, a toy problem, a known answer,
input and configuration validation, and a whole call recomputed in numpy."""

from __future__ import annotations

import dataclasses
import math
import sys
from pathlib import Path
from types import SimpleNamespace

import numba
import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
import reference as ref  # noqa: E402

from mppidock.config import CostConfig, DockConfig, MPPIConfig, VesselParams  # noqa: E402
from mppidock.control import kernel as K  # noqa: E402
from mppidock.control.mppi import MPPIController  # noqa: E402
from mppidock.vessel.model import integrate, param_vector, rk4_single  # noqa: E402

VESSEL = VesselParams()
DOCK = DockConfig()  # center (10, -5), yaw 0
P = param_vector(VESSEL)
DOCK_POSE = np.array([DOCK.x, DOCK.y, DOCK.yaw])
# the MPPI mechanics without the default smoothing stages (tested on their own below)
SMALL = MPPIConfig(samples=256, horizon=30, smoothing=0.0, sg_window=0)


def controller(mppi=SMALL, cost=None, seed=0, **kwargs):
    return MPPIController(VESSEL, mppi, cost or CostConfig(), DOCK, np.random.default_rng(seed),
                          **kwargs)


def plant(x, f):
    """The controller's own model (forward Euler, no disturbance) as the plant."""
    return integrate(x[None], f[None], P, np.zeros(5), 0.1, "euler", 1)[0]


def dock_state(x, y, psi=0.0, u=0.0, v=0.0, r=0.0):
    return np.array([DOCK.x + x, DOCK.y + y, psi, u, v, r])


# --- weights, ESS, bounds -----------------------------------------------------------------

def test_weights_sum_to_one_are_non_negative_and_ess_is_in_range():
    ctl = controller()
    x = dock_state(-5.0, 1.0, 0.3, 0.2)
    for _ in range(20):
        a = ctl.command(x, DOCK.pose)
        last = ctl.last
        assert last.weights.shape == (SMALL.samples,)
        assert np.all(last.weights >= 0.0)
        assert last.weights.sum() == pytest.approx(1.0, abs=1e-12)
        assert 1.0 <= last.ess <= SMALL.samples
        assert last.ess == pytest.approx(1.0 / np.sum(last.weights**2), rel=1e-9)
        # the weights are the softmax of the costs at the reported temperature
        want, _ = ref.path_weights(last.costs, last.temperature)
        np.testing.assert_allclose(last.weights, want, rtol=1e-9, atol=1e-300)
        x = plant(x, a)


def test_adaptive_temperature_reaches_the_target_ess():
    ctl = controller()
    target = SMALL.target_ess * SMALL.samples  # 0.05 * 256 = 12.8
    x = dock_state(-5.0, 0.0)
    for _ in range(10):
        x = plant(x, ctl.command(x, DOCK.pose))
    assert 0.7 * target <= ctl.last.ess <= 1.3 * target
    assert ctl.temperature == ctl.last.temperature > 0


def test_temperature_adaptation_fields_bound_and_stop_it():
    x = dock_state(-5.0, 0.0)
    free = controller()
    free.command(x, DOCK.pose)
    assert free.temperature != SMALL.temperature  # adapted on the first call
    frozen = controller(MPPIConfig(samples=256, horizon=30, temperature_iterations=0))
    capped = controller(MPPIConfig(samples=256, horizon=30, temperature_max=0.12))
    for _ in range(5):
        frozen.command(x, DOCK.pose)
        capped.command(x, DOCK.pose)
        assert frozen.temperature == SMALL.temperature
        assert capped.temperature <= 0.12


@pytest.mark.parametrize("substeps", [1, 2])
def test_observer_estimates_the_force_that_explains_the_prediction_error(substeps):
    mppi = MPPIConfig(samples=64, horizon=10, observer_gain=0.2, observer_substeps=substeps)
    ctl = controller(mppi)
    x0 = dock_state(-5.0, 0.0, 0.4, 0.2)
    a = ctl.command(x0, DOCK.pose)
    np.testing.assert_array_equal(ctl.disturbance, 0.0)  # nothing to compare with yet
    dnu = np.array([0.01, -0.02, 0.03])
    x1 = rk4_single(x0, a, P, np.zeros(5), mppi.dt, substeps)
    x1[3:] += dnu
    ctl.command(x1, DOCK.pose)
    # body force / moment m dnu / dt = (1.2, -4.8) N, 0.45 N m, the force turned into the
    # world frame by the heading, times the gain 0.2 (current components stay 0)
    tau = np.array([12.0, 24.0, 1.5]) * dnu / 0.1
    c, s = math.cos(x1[2]), math.sin(x1[2])
    want = 0.2 * np.array([0.0, 0.0, c * tau[0] - s * tau[1], s * tau[0] + c * tau[1], tau[2]])
    np.testing.assert_allclose(ctl.disturbance, want, rtol=0, atol=1e-12)


def test_observer_bounds_are_the_limit_fields():
    mppi = MPPIConfig(samples=64, horizon=10, observer_gain=0.5, observer_force_limit=1.0,
                      observer_moment_limit=1.5)
    ctl = controller(mppi)
    x0 = dock_state(-5.0, 0.0)
    a = ctl.command(x0, DOCK.pose)
    x1 = rk4_single(x0, a, P, np.zeros(5), mppi.dt, 4)
    x1[3:] += [1.0, 0.0, 2.0]  # 0.5 x 120 N and 0.5 x 30 N m: far beyond both bounds
    ctl.command(x1, DOCK.pose)
    d = ctl.disturbance
    assert abs(x1[2]) < 0.05  # heading still ~0: the 60 N estimate lies along world x
    assert d[2] == 6.0  # clipped to 1.0 x half the 12 N thrust range
    assert d[3] == pytest.approx(60.0 * math.sin(x1[2]), abs=1e-9)  # within the bound
    assert d[4] == 1.5
    # a gain of 0 keeps the estimate at 0
    off = controller(MPPIConfig(samples=64, horizon=10, observer_gain=0.0))
    off.command(x0, DOCK.pose)
    off.command(x1, DOCK.pose)
    np.testing.assert_array_equal(off.disturbance, 0.0)


@pytest.mark.parametrize("variance", [6.0, 1e6])
def test_action_and_nominal_stay_within_thrust_bounds(variance):
    ctl = controller(MPPIConfig(samples=256, horizon=30, noise_variance=variance))
    x = dock_state(-6.0, 2.0, 1.0, 0.5, 0.1)
    for _ in range(10):
        a = ctl.command(x, DOCK.pose)
        assert a.shape == (4,)
        assert np.all(a >= VESSEL.thrust_min) and np.all(a <= VESSEL.thrust_max)
        assert np.all(ctl.U >= VESSEL.thrust_min) and np.all(ctl.U <= VESSEL.thrust_max)
        x = plant(x, a)
    if variance > 1e3:
        # With huge noise (sigma 1000 N) nearly every sampled thrust sits at a limit.
        assert np.mean(np.abs(ctl._applied) == 6.0) > 0.9


# --- determinism and warm start -----------------------------------------------------------

def run_actions(seed, n=5):
    ctl = controller(seed=seed)
    x = dock_state(-4.0, 1.0, 0.2)
    out = []
    for _ in range(n):
        a = ctl.command(x, DOCK.pose)
        out.append(a)
        x = plant(x, a)
    return np.array(out)


def test_same_seed_same_actions_different_seed_different():
    a = run_actions(1)
    np.testing.assert_array_equal(a, run_actions(1))
    b = run_actions(2)
    assert np.max(np.abs(a - b)) > 1e-3


def test_reset_restores_the_initial_behaviour():
    ctl = controller(seed=5)
    x = dock_state(-4.0, 1.0)
    first = ctl.command(x, DOCK.pose)
    ctl.command(x, DOCK.pose)
    ctl.reset()
    ctl.rng = np.random.default_rng(5)
    np.testing.assert_array_equal(ctl.command(x, DOCK.pose), first)
    assert ctl.disturbance.shape == (5,)


def test_warm_start_is_the_shifted_average():
    ctl = controller()
    x = dock_state(-4.0, 0.5)
    for _ in range(3):
        a = ctl.command(x, DOCK.pose)
        nominal = ctl.last.nominal
        np.testing.assert_array_equal(ctl.U, np.vstack([nominal[1:], nominal[-1:]]))
        np.testing.assert_array_equal(a, np.clip(nominal[0], -6.0, 6.0))
        x = plant(x, a)


@pytest.mark.parametrize("cost", [CostConfig(), CostConfig(w_thrust_rate=0.3)],
                         ids=["default", "thrust_rate"])
def test_one_call_equals_the_numpy_reference(cost):
    # A whole call recomputed in numpy from the same noise stream: noise draw, perturb,
    # rollouts through the shared model, costs, importance-sampling control cost, weights,
    # average, the default's Savitzky-Golay filter and smoothing. Two calls, so the second
    # has a non-zero nominal (and control cost) and a previous command for the thrust rate
    # and the filter's history to start from.
    mppi = MPPIConfig(samples=128, horizon=20)
    ctl = controller(mppi, cost, seed=11, observer=False)
    rng = np.random.default_rng(11)  # a twin of the controller's stream
    x = dock_state(-2.5, 0.8, 0.3, 0.2, 0.05, 0.02)  # 2.6 m out: noise scaled by 2.6 / 3
    U = np.zeros((mppi.horizon, 4))
    a = np.zeros(4)  # no command applied before the first call
    history = np.zeros((mppi.sg_window // 2, 4))  # the filter's past: at rest before
    assert mppi.sg_window and mppi.smoothing  # the default smoothing stages are in the call
    S = ref.Setup(cost, DOCK, VESSEL, ctl.field, entrance_active=True)
    for call in range(2):
        a_before, a = a, ctl.command(x, DOCK.pose)
        last = ctl.last
        scale = min(1.0, max(mppi.goal_noise_min,
                             math.hypot(x[0] - DOCK.x, x[1] - DOCK.y) / mppi.goal_noise_radius))
        sigma = math.sqrt(mppi.noise_variance) * scale
        assert last.sigma == pytest.approx(sigma, rel=1e-12)
        eps = rng.standard_normal((4, mppi.noise_knots, mppi.samples), dtype=np.float32)
        applied, ctrl = ref.perturb(U, eps, sigma, -6.0, 6.0, True, True)
        state, terms, _ = ref.rollout_costs(S, x, applied, P, np.zeros(5), mppi.dt, "euler",
                                            DOCK.pose, prev_thrust=a_before)
        total = state + ref.control_cost(ctrl, mppi.temperature, mppi.control_cost, sigma)
        np.testing.assert_allclose(last.costs, total, rtol=0, atol=1e-9)
        if call == 1:
            assert np.ptp(ctrl) > 1.0  # the control cost really varies across samples
        w, _ = ref.path_weights(total, last.temperature)
        np.testing.assert_allclose(last.weights, w, rtol=1e-9, atol=1e-300)
        U_star = _sg_reference(np.einsum("k,itk->ti", w, applied), history, mppi)
        np.testing.assert_allclose(last.nominal, U_star, atol=1e-9)
        expect = mppi.smoothing * a_before + (1 - mppi.smoothing) * U_star[0]
        np.testing.assert_allclose(a, np.clip(expect, -6.0, 6.0), atol=1e-9)
        np.testing.assert_allclose(last.terms, terms @ w, atol=1e-9)
        U = np.vstack([U_star[1:], U_star[-1:]])
        history = np.vstack([history[1:], a])
        x = plant(x, a)


def _sg_reference(U_star, history, mppi):
    """The Savitzky-Golay stage by least squares (numpy.polyfit per window), independent of
    scipy's coefficients: each step is its window's fitted polynomial at the center."""
    half = mppi.sg_window // 2
    seq = np.vstack([history, U_star, np.repeat(U_star[-1:], half, axis=0)])
    t = np.arange(-half, half + 1, dtype=float)
    out = np.empty_like(U_star)
    for k in range(U_star.shape[0]):
        for i in range(4):
            out[k, i] = np.polyval(np.polyfit(t, seq[k:k + mppi.sg_window, i], mppi.sg_order),
                                   0.0)
    return out


def test_paper_sampling_settings_keep_the_temperature():
    # The reference code's sampler: white noise per step, no adaptation, no special samples.
    mppi = MPPIConfig(samples=200, horizon=30, noise_knots=30, control_cost=0.0,
                      null_sample=False, zero_sample=False, adaptive_temperature=False,
                      goal_noise_min=1.0)
    ctl = controller(mppi)
    x = dock_state(-1.0, 0.0)  # 1 m out: goal_noise_min = 1 keeps the full noise
    ctl.command(x, DOCK.pose)
    assert ctl.last.temperature == 0.1
    assert ctl.last.sigma == pytest.approx(math.sqrt(6.0))


def test_rollouts_kept_for_plotting_are_sorted_and_start_at_the_state():
    ctl = controller(n_rollouts_kept=5)
    x = dock_state(-4.0, 1.0, 0.5)
    a = ctl.command(x, DOCK.pose)
    r = ctl.last.rollouts
    assert r.shape == (5, SMALL.horizon + 1, 3)
    np.testing.assert_allclose(r[:, 0, :], np.tile(x[:3], (5, 1)))
    # Keeping rollouts changes nothing else (same seed, same action), and none are kept by
    # default.
    plain = controller()
    np.testing.assert_array_equal(plain.command(x, DOCK.pose), a)
    assert plain.last.rollouts is None
    # The best rollout ends where the lowest-cost applied sequence takes the vessel: closer
    # to the dock than the start.
    end = r[0, -1, :2]
    assert math.hypot(*(end - DOCK.pose[:2])) < math.hypot(*(x[:2] - DOCK.pose[:2]))


def test_kept_rollouts_are_the_kernels_rollouts_of_the_best_samples():
    # The controller rolls the few kept samples out again (kernel.rollout_poses) instead of
    # storing every sample's poses: they must be the poses rollout_costs stores for those
    # samples (to rounding: the kernel's loop over samples is vectorised, this one is not).
    for integrator in ("euler", "rk4"):
        ctl = controller(MPPIConfig(samples=64, horizon=12, integrator=integrator),
                         n_rollouts_kept=6)
        x = dock_state(-4.0, 1.0, 0.5, 0.3)
        ctl.command(x, DOCK.pose)
        ctl.command(x, DOCK.pose)  # a warm start and a disturbance estimate
        last = ctl.last
        order = np.argsort(last.costs)[:6]
        pose = np.asarray(DOCK.pose, float)
        dock = np.array([*pose, math.cos(pose[2]), math.sin(pose[2])])
        Kn, T = 64, 12
        traj = np.empty((3, T + 1, Kn))
        integ = K.INTEG_EULER if integrator == "euler" else K.INTEG_RK4
        K.rollout_costs(x, ctl._applied, np.zeros(4), ctl._p, last.disturbance, 0.1, integ,
                        dock, ctl.field.data, ctl._meta, ctl._W, ctl._q_on, ctl._hull,
                        ctl.field.walls, np.empty(Kn), np.empty((K.N_TERMS, Kn)), traj, True,
                        np.zeros((2, 2)), np.zeros(5), False)
        np.testing.assert_allclose(last.rollouts, np.transpose(traj[:, :, order], (2, 1, 0)),
                                   rtol=0, atol=1e-12)


# --- the controller does its job ----------------------------------------------------------

@pytest.mark.parametrize("precision", ["float64", "float32"])
def test_closed_loop_docks_from_five_metres_in_front(precision):
    # The controller's own model as the plant; 5 m in front of the center, at rest. Also at
    # MPPIConfig.precision = "float32" (docs/mppi.md, "Precision").
    ctl = controller(dataclasses.replace(SMALL, precision=precision), seed=0)
    x = dock_state(-5.0, 0.0)
    dist, costs = [], []
    for _ in range(250):  # 25 s
        a = ctl.command(x, DOCK.pose)
        costs.append(float(ctl.last.weights @ ctl.last.costs))
        x = plant(x, a)
        dist.append(math.hypot(x[0] - DOCK.x, x[1] - DOCK.y))
    # Much closer after 15 s (at ~v_max = 0.3 m/s inside the safety zone; 1.6-1.8 m measured)
    assert dist[149] < 2.5
    # and docked by 25 s by the success criteria (0.3 m, 15 deg, 0.1 m/s; 5 mm measured)
    assert dist[-1] < 0.1
    assert abs(x[2]) < math.radians(3.0)
    assert math.hypot(x[3], x[4]) < 0.02
    # The weighted-average cost falls as the vessel closes in.
    assert costs[-1] < 0.2 * costs[0]
    assert costs[150] < costs[50] < costs[0]


def test_known_answer_at_rest_at_the_berth_holds_still():
    # From rest at the dock center with the oracle pose the right action is ~0 thrust, and
    # the vessel stays put (noise is scaled down to 0.1x there).
    ctl = controller(seed=3)
    x = dock_state(0.0, 0.0)
    worst_f, worst_d = 0.0, 0.0
    for _ in range(100):  # 10 s
        a = ctl.command(x, DOCK.pose)
        worst_f = max(worst_f, float(np.max(np.abs(a))))
        x = plant(x, a)
        worst_d = max(worst_d, math.hypot(x[0] - DOCK.x, x[1] - DOCK.y))
    assert ctl.last.sigma == pytest.approx(0.1 * math.sqrt(6.0))
    assert worst_f < 0.3  # N, of the 6 N available (0.07 N measured)
    assert worst_d < 0.03  # m (1 mm measured)
    assert abs(x[2]) < math.radians(1.0)


def test_no_dock_estimate_gives_zero_thrust_and_keeps_the_warm_start():
    ctl = controller()
    x = dock_state(-4.0, 0.0)
    ctl.command(x, DOCK.pose)
    U, last = ctl.U.copy(), ctl.last
    for dock in (SimpleNamespace(status="none", center=None, theta=None), None):
        a = ctl.command(x, dock)
        np.testing.assert_array_equal(a, np.zeros(4))
        np.testing.assert_array_equal(ctl.U, U)
        assert ctl.last is last


def test_a_dock_estimate_object_acts_like_its_pose():
    est = SimpleNamespace(status="full", center=np.array([DOCK.x, DOCK.y]), theta=DOCK.yaw)
    x = dock_state(-4.0, 1.0, 0.2)
    a = controller(seed=4).command(x, est)
    np.testing.assert_array_equal(a, controller(seed=4).command(x, DOCK.pose))


@pytest.mark.parametrize("dock, error, words", [
    ((np.nan, -5.0, 0.0), ValueError, "finite"),
    ((10.0, np.inf, 0.0), ValueError, "finite"),
    (SimpleNamespace(status="full", center=np.array([np.nan, -5.0]), theta=0.0), ValueError,
     "'full' dock estimate needs a finite center"),
    (SimpleNamespace(status="partial", center=np.array([10.0, -5.0]), theta=np.nan),
     ValueError, "finite"),
    (SimpleNamespace(status="bogus", center=np.array([10.0, -5.0]), theta=0.0), ValueError,
     "status must be one of"),
    ("dock", TypeError, "dock must be a DockEstimate"),
    (7.0, TypeError, "dock must be a DockEstimate"),
], ids=["nan-x", "inf-y", "full-nan-center", "partial-nan-theta", "bogus-status", "str",
        "scalar"])
def test_a_non_finite_or_unknown_dock_is_refused_before_anything_changes(dock, error, words):
    c = controller(seed=4)
    x = dock_state(-4.0, 1.0, 0.2)
    with pytest.raises(error, match=words):
        c.command(x, dock)
    assert c._prev is None and c.last is None  # nothing changed: the call was refused
    np.testing.assert_array_equal(c.command(x, DOCK.pose),
                                  controller(seed=4).command(x, DOCK.pose))


def test_no_dock_holds_zero_thrust():
    none = SimpleNamespace(status="none", center=np.array([np.nan, np.nan]), theta=np.nan)
    np.testing.assert_array_equal(controller().command(dock_state(-4.0, 0.0), none),
                                  np.zeros(4))
    np.testing.assert_array_equal(controller().command(dock_state(-4.0, 0.0), None),
                                  np.zeros(4))


# --- validation ---------------------------------------------------------------------------

@pytest.mark.parametrize("state", [
    [1.0, 2.0, np.nan, 0.0, 0.0, 0.0],
    [1.0, 2.0, 0.0, np.inf, 0.0, 0.0],
    [1.0, 2.0, 0.0, 0.0, 0.0],  # 5 numbers
    np.zeros((2, 6)),
])
def test_bad_state_raises(state):
    with pytest.raises(ValueError, match="state"):
        controller().command(state, DOCK.pose)


def test_bad_dock_pose_raises():
    with pytest.raises(ValueError, match="dock"):
        controller().command(dock_state(-4.0, 0.0), [1.0, 2.0])


@pytest.mark.parametrize("rng", [np.random.RandomState(0), 0, None])
def test_rng_must_be_a_generator(rng):
    with pytest.raises(ValueError, match="Generator"):
        MPPIController(VESSEL, SMALL, CostConfig(), DOCK, rng)


@pytest.mark.parametrize("kwargs, field", [
    ({"samples": 0}, "samples"),
    ({"samples": -5}, "samples"),
    ({"horizon": 0}, "horizon"),
    ({"temperature": 0.0}, "temperature"),
    ({"temperature": -0.1}, "temperature"),
    ({"noise_variance": 0.0}, "noise_variance"),
    ({"noise_variance": -6.0}, "noise_variance"),
    ({"noise_knots": 0}, "noise_knots"),
    ({"integrator": "midpoint"}, "integrator"),
    ({"precision": "float16"}, "precision"),
    ({"threads": 0}, "threads"),
    ({"threads": 1.5}, "threads"),
    ({"ess_tolerance": 1.0}, "ess_tolerance"),
    ({"temperature_rate": 0.0}, "temperature_rate"),
    ({"temperature_min": 1.0, "temperature_max": 1.0}, "temperature_min"),
    ({"temperature_iterations": -1}, "temperature_iterations"),
    ({"observer_substeps": 0}, "observer_substeps"),
    ({"observer_gain": 1.5}, "observer_gain"),
    ({"observer_moment_limit": -1.0}, "observer_moment_limit"),
])
def test_mppi_config_validation_names_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        MPPIConfig(**kwargs)


def test_more_threads_than_numba_may_use_is_refused():
    too_many = numba.config.NUMBA_NUM_THREADS + 1
    with pytest.raises(ValueError, match=f"threads = {too_many} exceeds"):
        controller(MPPIConfig(samples=64, horizon=10, threads=too_many))


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs 2 numba threads")
def test_two_threads_agree_with_one_to_rounding():
    """Each thread vectorises its own share of the samples, so the sums can differ in the
    last bits, and no more."""
    x = np.array([DOCK.x - 3.0, DOCK.y + 0.4, 0.0, 0.3, 0.0, 0.0])
    one = controller(MPPIConfig(samples=512, horizon=30, threads=1), seed=4)
    two = controller(MPPIConfig(samples=512, horizon=30, threads=2), seed=4)
    for _ in range(3):
        np.testing.assert_allclose(two.command(x, DOCK.pose), one.command(x, DOCK.pose),
                                   atol=1e-9)
        np.testing.assert_allclose(two.last.costs, one.last.costs, rtol=1e-12, atol=1e-9)


def _precision_pair(mppi=None, **kwargs):
    mppi = {} if mppi is None else mppi
    f64 = controller(MPPIConfig(samples=512, horizon=30, **mppi), seed=4, **kwargs)
    f32 = controller(MPPIConfig(samples=512, horizon=30, precision="float32", **mppi), seed=4,
                     **kwargs)
    return f64, f32


def _assert_within_float32_tolerance(f64, f32, x, dock, calls=5):
    """The tolerance docs/mppi.md ("Precision") states: commands within 1e-4 N, each
    sample's cost within 1e-3 relative, the weighted per-term sums within 1e-4 relative
    plus 1e-2, call after call from the same seed (measured over eight calls at these
    states: 4e-5 N, 2.7e-4, 2e-3)."""
    for _ in range(calls):
        a64, a32 = f64.command(x, dock), f32.command(x, dock)
        np.testing.assert_allclose(a32, a64, rtol=0, atol=1e-4)
        np.testing.assert_allclose(f32.last.costs, f64.last.costs, rtol=1e-3)
        np.testing.assert_allclose(f32.last.terms, f64.last.terms, rtol=1e-4, atol=1e-2)
    # really the float32 path: its sums differ in the last bits
    assert not np.array_equal(f32.last.costs, f64.last.costs)


def test_float32_precision_keeps_costs_and_commands_at_a_wall_end():
    f64, f32 = _precision_pair()
    assert f32._applied.dtype == np.float32 and f64._applied.dtype == np.float64
    # at the port wall's open end, moving in: the hull clearance is costed
    x = dock_state(-2.6, 1.5, -0.52, 0.3)
    _assert_within_float32_tolerance(f64, f32, x, DOCK.pose)
    assert f32.last.terms[K.T_CLEARANCE] > 0


def test_float32_precision_keeps_costs_and_commands_under_a_thrust_rate_limit():
    # the rate-limited perturb of the float32 kernel (MPPIConfig.thrust_rate_limit)
    f64, f32 = _precision_pair({"thrust_rate_limit": 10.0})
    x = dock_state(-2.6, 1.5, -0.52, 0.3)
    _assert_within_float32_tolerance(f64, f32, x, DOCK.pose)
    step = np.abs(np.diff(f32._applied, axis=1)).max()
    assert step <= 10.0 * f32.mppi.dt + 1e-5  # each sample's step within the limit


def test_float32_precision_keeps_costs_and_commands_with_an_obstacle_map():
    from mppidock.config import AvoidConfig, LidarConfig
    from mppidock.sim.simulator import Simulator
    from mppidock.world.geometry import Circle, World

    f64, f32 = _precision_pair(avoid=AvoidConfig())
    pose = (DOCK.x - 7.0, DOCK.y + 0.4, 0.0)
    sim = Simulator(World(dock=DOCK, obstacles=(Circle(DOCK.x - 5.5, DOCK.y + 0.5, 0.3),)),
                    VESSEL, LidarConfig(), 3)
    scans = [sim.reset(pose).scan] + [sim._scan() for _ in range(3)]
    for scan in scans:
        f64.observe(scan, DOCK.pose)
        f32.observe(scan, DOCK.pose)
    assert f32.map.field is not None
    x = np.array([*pose, 0.3, 0.0, 0.0])
    _assert_within_float32_tolerance(f64, f32, x, DOCK.pose)
    assert f32.last.terms[K.T_OBSTACLE] > 0


def test_non_positive_noise_variance_mentions_positive_definite():
    with pytest.raises(ValueError, match="positive definite"):
        MPPIConfig(noise_variance=0.0)


def test_unknown_disabled_term_names_the_field_and_the_term():
    with pytest.raises(ValueError, match="disabled_terms.*'dock_gaol'"):
        CostConfig(disabled_terms=("dock_gaol",))


def test_diverged_samples_get_no_weight():
    # Regression: with a disturbance estimate in the rollouts (observer) and the maximum yaw
    # moment as the warm start, forward-Euler rollouts overflow (see the kernel test). Before
    # the fix the process segfaulted (NaN field index) or a diverged sample won the average.
    ctl = controller(MPPIConfig(samples=256, horizon=50), observer=False)
    ctl.disturbance = np.array([0.0, 0.0, 6.0, 0.0, 0.0])  # 6 N wind, world +x
    x = dock_state(-5.0, 0.0, 0.0, 0.3)
    ctl.U[:] = [6.0, -6.0, 6.0, -6.0]  # the null sample (sample 0) is this nominal
    a = ctl.command(x, DOCK.pose)
    last = ctl.last
    assert last.costs[0] == 1e300  # non-finite -> the "diverged" cost
    assert last.weights[0] == 0.0
    assert np.all(np.isfinite(a)) and np.all(np.abs(a) <= 6.0)
    assert np.all(np.isfinite(last.weights)) and last.weights.sum() == pytest.approx(1.0)
    assert np.all(np.isfinite(last.terms)) and np.all(last.terms >= 0.0)
    assert last.ess >= 1.0


# --- Savitzky-Golay filter over U* (MPPIConfig.sg_window, docs/mppi.md step 10) -----------

def test_sg_filter_keeps_a_quadratic_and_reaches_into_the_applied_history():
    ctl = controller(MPPIConfig(samples=64, horizon=20, sg_window=7, sg_order=2))
    t = np.arange(-3, 20, dtype=float)  # 3 applied steps, then the 20 of U*
    quad = np.column_stack([0.01 * t ** 2, -0.02 * t, 0.5 + 0 * t, 0.003 * t ** 2 - t])
    ctl._history = quad[:3].copy()
    U = quad[3:].copy()
    out = ctl._filtered(U)
    # a polynomial of the filter's order passes unchanged wherever the window holds it
    # (all but the last 3 steps, whose windows reach into the repeated last step)
    np.testing.assert_allclose(out[:-3], U[:-3], atol=1e-12)
    # a jump away from the applied history is pulled back toward it
    jump = np.full((20, 4), 5.0)
    ctl._history = np.zeros((3, 4))
    assert np.all(ctl._filtered(jump)[0] < 5.0)


def test_sg_filter_history_follows_the_applied_commands():
    ctl = controller(MPPIConfig(samples=64, horizon=20, sg_window=5))
    x = dock_state(-8, 0)
    a1 = ctl.command(x, DOCK_POSE)
    a2 = ctl.command(x, DOCK_POSE)
    np.testing.assert_array_equal(ctl._history, np.vstack([a1, a2]))
    ctl.reset()
    np.testing.assert_array_equal(ctl._history, np.zeros((2, 4)))


def test_sg_filter_smooths_the_command_in_closed_loop():
    def rate(mppi):
        ctl = controller(mppi, seed=3)
        x = dock_state(-8, 1.0)
        acts = []
        for _ in range(30):
            a = ctl.command(x, DOCK_POSE)
            acts.append(a)
            x = plant(x, a)
        return np.mean(np.abs(np.diff(acts, axis=0)))

    plain = rate(MPPIConfig(samples=128, horizon=20, smoothing=0.0, sg_window=0))
    smooth = rate(MPPIConfig(samples=128, horizon=20, smoothing=0.0, sg_window=9))
    assert smooth < 0.7 * plain


@pytest.mark.parametrize("kw", [dict(sg_window=4), dict(sg_window=1), dict(sg_window=-3),
                                dict(sg_window=5, sg_order=5), dict(sg_window=5.0),
                                dict(sg_window=3, sg_order=True)])
def test_sg_settings_are_validated(kw):
    with pytest.raises(ValueError, match="sg_"):
        MPPIConfig(**kw)


def test_thrust_rate_limit_and_lowpass_noise_in_the_controller():
    """MPPIConfig.thrust_rate_limit: every sample is rate limited from the last command, so
    the weighted sequence U* (without the smoothing stages) moves at most rate * dt per step
    from it; noise_lowpass_s changes the draws' shape only (same generator use)."""
    import dataclasses

    limited = dataclasses.replace(SMALL, thrust_rate_limit=5.0)  # 0.5 N per 0.1 s step
    ctl = controller(limited)
    x = dock_state(-8.0, 2.0, 0.3)
    prev = np.zeros(4)
    for _ in range(5):
        a = ctl.command(x, DOCK.pose)
        seq = np.vstack([prev, ctl.last.nominal])
        assert np.abs(np.diff(seq, axis=0)).max() <= 0.5 + 1e-9
        prev = a
        x = plant(x, a)
    free = controller(SMALL).command(dock_state(-8.0, 2.0, 0.3), DOCK.pose)
    assert np.abs(free).max() > 0.5  # unlimited, the first command jumps further
    lp = controller(dataclasses.replace(SMALL, noise_lowpass_s=1.0))
    white = controller(SMALL)
    x = dock_state(-8.0, 2.0, 0.3)
    assert not np.array_equal(lp.command(x, DOCK.pose), white.command(x, DOCK.pose))
    assert lp.rng.bit_generator.state == white.rng.bit_generator.state
