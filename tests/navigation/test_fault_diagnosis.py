"""The thruster fault detector's diagnosis rule on synthetic residual windows, and its
reference freeze against an observer that absorbs the fault (docs/faults.md, "Handling")."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mppidock.config import VesselParams
from mppidock.faults.detect import ThrusterFaultDetector
from mppidock.vessel.model import param_vector, rk4_single

DT = 0.1
V = VesselParams()


def _detector(threshold=0.15):
    return ThrusterFaultDetector(V, DT, threshold, 1.0)


def _window(det, along, thruster, F):
    """A weighted residual window whose component along thruster ``thruster``'s column is
    ``along`` (n,) [N], nothing else."""
    b = det._Bw[:, thruster]
    R = np.outer(along, b)
    return R, F, np.zeros_like(R)


def _commands(n, rng, active=(0, 1, 2, 3), lo=3.0, hi=5.0):
    F = np.zeros((n, 4))
    for i in active:
        F[:, i] = rng.uniform(lo, hi, n)
    return F


def test_lost_beats_a_stuck_value_that_explains_little_more():
    # a lost thruster (missing -f) with a residual offset of ~0.6 N along it, as noise: a
    # stuck value of 0.6 N (beyond the zero band) explains slightly more, one parameter more
    det = _detector()
    rng = np.random.default_rng(3)
    n = 10
    F = _commands(n, rng)
    e = rng.normal(0.0, 1.5, n)
    e += 0.6 - e.mean()
    R, F, Dn = _window(det, -F[:, 1] + e, 1, F)
    kind, thr, par, explained, _ = det.diagnose(R, F, Dn)
    assert (kind, thr, par) == ("lost", (1,), 0.0)
    # the stuck fit (v = 0.6 N) does explain more: the rule, not the fit, chose
    total = float(np.sum(R * R))
    b = det._Bw[:, 1]
    stuck = 1.0 - float(np.sum((R - np.outer(0.6 - F[:, 1], b)) ** 2)) / total
    assert 0.8 < explained < stuck


def test_a_clearly_stuck_value_is_fitted():
    det = _detector()
    rng = np.random.default_rng(4)
    F = _commands(10, rng)
    R, F, Dn = _window(det, 3.0 - F[:, 2] + rng.normal(0.0, 0.05, 10), 2, F)
    kind, thr, par, _, _ = det.diagnose(R, F, Dn)
    assert kind == "stuck" and thr == (2,) and par == pytest.approx(3.0, abs=0.1)


@pytest.mark.parametrize("lost", [0, 1, 2, 3])
def test_the_thruster_named_is_the_one_lost(lost):
    # every thruster commanded: only the lost one's column explains the residual
    det = _detector()
    rng = np.random.default_rng(10 + lost)
    F = _commands(8, rng, lo=-5.0, hi=5.0)
    R, F, Dn = _window(det, -F[:, lost] + rng.normal(0.0, 0.1, 8), lost, F)
    kind, thr, _, _, _ = det.diagnose(R, F, Dn)
    assert (kind, thr) == ("lost", (lost,))


def test_a_whole_plant_thrust_mismatch_is_not_one_reduced_thruster():
    # only thruster 0 works and the residual is 23 % of its thrust: a share of that one
    # thruster and a plant with less thrust explain it alike; no fault is declared
    det = _detector()
    rng = np.random.default_rng(5)
    F = _commands(10, rng, active=(0,))
    R, F, Dn = _window(det, -0.23 * F[:, 0], 0, F)
    assert det.diagnose(R, F, Dn)[0] == "mismatch"


def _observer_step(d, x_prev, f_prev, x, p, gain=0.05):
    """The controller's disturbance observer (docs/mppi.md): the prediction error's force,
    in the world frame, integrated with ``gain`` per tick."""
    pred = rk4_single(x_prev, f_prev, p, d, DT, 4)
    m = np.array([V.m11, V.m22, V.m33])
    tau = m * (x[3:6] - pred[3:6]) / DT
    c, s = math.cos(x[2]), math.sin(x[2])
    d = d.copy()
    d[2] += gain * (c * tau[0] - s * tau[1])
    d[3] += gain * (s * tau[0] + c * tau[1])
    d[4] += gain * tau[2]
    return d


def _closed_run(det, lost, onset=2.0, steps=120, seed=0, second=None):
    """A synthetic run with an observer that absorbs the fault; after a diagnosis the
    observer restarts from the detector's reference (as the onboard does)."""
    p = param_vector(V)
    rng = np.random.default_rng(seed)
    x = np.zeros(6)
    d = np.zeros(5)
    hits = []
    for k in range(steps):
        t = (k + 1) * DT
        cmd = np.clip(2.0 + 1.5 * np.sin(0.07 * k + np.arange(4))
                      + 0.2 * rng.standard_normal(4), -6, 6)
        cmd = det.delivered(cmd) if det.failed else cmd
        applied = cmd.copy()
        if k * DT >= onset:
            applied[lost] = 0.0
        if second is not None and k * DT >= second[1]:
            applied[second[0]] = 0.0
        x_new = rk4_single(x, applied, p, np.zeros(5), DT, 4)
        d = _observer_step(d, x, det.delivered(cmd), x_new, p)
        seen = det.diagnoses
        hit = det.update(t, x, cmd, x_new, d)
        if det.diagnoses != seen:
            d = det.reference.copy()
        if hit is not None:
            hits.append((hit, t))
        x = x_new
    return hits


@pytest.mark.parametrize("lost", [0, 2])
def test_an_absorbing_observer_does_not_bias_the_diagnosis(lost):
    det = _detector()
    hits = _closed_run(det, lost)
    assert len(hits) == 1 and hits[0][0] == lost and hits[0][1] - 2.0 <= 1.0
    assert det.failed == {lost: 0.0} and det.refits == 0
    assert not det.gains


def test_a_second_fault_needs_consistent_evidence():
    det = _detector()
    hits = _closed_run(det, 0, second=(3, 6.0), steps=140)
    assert [h for h, _ in hits] == [0, 3]
    # the first on a short window, the second only over a full one (and confirmed)
    assert hits[0][1] - 2.0 <= 1.2 and (det.n - 1) * DT <= hits[1][1] - 6.0 <= 3.0
    assert sorted(det.failed) == [0, 3]


def test_a_residual_burst_is_not_a_second_fault():
    # after thruster 0 is diagnosed, a burst that looks like thruster 3 missing for fewer
    # ticks than a window (and than the confirmation asks) is no second fault
    det = _detector()
    p = param_vector(V)
    x = np.zeros(6)
    det.failed[0] = 0.0
    det.detected_at[0] = 0.0
    for k in range(60):
        cmd = np.array([0.0, 2.0, 2.0, 2.0 + math.sin(0.3 * k)])
        applied = cmd.copy()
        applied[0] = 0.0
        if 20 <= k < 27:  # 7 ticks: lost-like from the 4th, 4 ticks in a row
            applied[3] = 0.0
        x_new = rk4_single(x, applied, p, np.zeros(5), DT, 4)
        assert det.update((k + 1) * DT, x, cmd, x_new, np.zeros(5)) is None
        x = x_new
    assert det.failed == {0: 0.0}


def test_a_stuck_thruster_is_cancelled_by_the_others_trim():
    # thruster 0 stuck at 5.03 N (seed 9's draw) while the vessel holds near the berth:
    # after the diagnosis the port surge thruster carries the opposite push, so the
    # vessel does not spin (without the trim the narrow sampling there never found it)
    import dataclasses

    from mppidock.config import load_config
    from mppidock.faults.config import with_faults
    from mppidock.sim.episode import EpisodeSpec, run_episode

    cfg = with_faults(load_config("default"), ["thruster-stuck@1.0"])
    cfg = dataclasses.replace(cfg, faults=dataclasses.replace(cfg.faults, thruster=0))
    spec = EpisodeSpec(config=cfg, start=(9.6, -5.0, 0.0), dock=(10.0, -5.0, 0.0), seed=9,
                       duration=6.0)
    r = run_episode(spec)
    f = r.metrics["faults"]
    assert f["injected"][0]["value"] == pytest.approx(5.0257, abs=1e-3)
    assert f["thrusters_failed"]["0"] == pytest.approx(5.03, abs=0.3)
    late = r.log["t"] >= f["fault_detected_at_s"] + 1.5
    assert late.sum() >= 10
    assert np.mean(r.log["f1"][late]) < -3.5
    assert np.max(np.abs(r.log["r"][r.log["t"] >= 5.0])) < 0.03  # rad/s: it has stopped


def test_a_stale_reference_under_a_plant_mismatch_is_no_fault():
    # near the berth: commands of tenths of a newton, a plant 30 % heavier (-0.23 B f) and
    # the reference off by a constant body force while the observer follows the mismatch;
    # the mismatch hypothesis (with its constant) explains it, no thruster is named
    det = _detector()
    rng = np.random.default_rng(8)
    n = 10
    F = np.column_stack([0.3 + 0.02 * rng.standard_normal(n), 0.3 + 0.02 * rng.standard_normal(n),
                         0.4 + 0.02 * rng.standard_normal(n), -0.1 + 0.02 * rng.standard_normal(n)])
    R = -0.23 * (F @ det._Bw.T) + np.array([0.25, 0.35, -0.2])
    assert det.diagnose(R, F, np.zeros_like(R))[0] == "mismatch"


def test_a_large_stuck_push_is_no_stale_reference():
    # thruster 0 stuck at 5.8 N while the controller, fighting it, moves every command
    # together, with the reference a little off: the mismatch's bounded constant cannot
    # pass the push for a stale reference; the stuck thruster is named
    det = _detector()
    n = 10
    s = np.linspace(0.0, 1.0, n)
    f0 = 0.3 - 5.0 * s
    # the others move with it so that B f = 2 b_0 f_0 + constant: a plant with half the
    # thrust (alpha = -0.5) plus a constant would explain the window exactly
    F = np.column_stack([f0, f0 + 0.7, 0.5 * f0 + 0.5, -0.5 * f0 + 0.8])
    b = det._Bw[:, 0]
    R = np.outer(5.8 - F[:, 0], b) + np.array([0.2, -0.1, 0.1])
    kind, thr, par, _, _ = det.diagnose(R, F, np.zeros_like(R))
    assert (kind, thr) == ("stuck", (0,)) and par == pytest.approx(5.8, abs=0.3)



# four ticks near the berth under a 30 % heavier plant (rounded from the episode of seed
# 880097667, where the detector before this rule took thruster 2 as stuck at 1.67 N): the
# weighted residual R (0.15-0.2 N), the commands F (thruster 2 a steady 1.45-1.57 N) and
# the weighted damping forces Dn
_BERTH_R = np.array([[-0.009, 0.191, 0.125], [-0.003, 0.184, 0.121],
                     [-0.004, 0.163, 0.155], [-0.034, 0.156, 0.15]])
_BERTH_F = np.array([[1.558, 1.009, 1.567, -0.24], [1.667, 0.895, 1.522, -0.191],
                     [1.732, 0.867, 1.449, -0.063], [1.74, 1.009, 1.501, -0.105]])
_BERTH_DN = np.array([[2.067, 1.285, 0.358], [2.084, 1.26, 0.339],
                      [2.099, 1.237, 0.324], [2.113, 1.217, 0.301]])


def test_a_fault_the_window_cannot_tell_from_a_mismatch_is_not_diagnosed():
    # 'stuck at 1.67 N' ranks best only by its fewer parameters (it explains 90 %, the
    # bounded mismatch 99.9 %) and its signature, 0.1-0.2 N along thruster 2, is one the
    # mismatch's constant reproduces within 0.1 N: unresolved, no thruster named
    det = _detector()
    kind, thr, par, explained, _ = det.diagnose(_BERTH_R, _BERTH_F, _BERTH_DN)
    assert (kind, thr) == ("unresolved", (2,)) and par == pytest.approx(1.67, abs=0.01)
    assert explained < 0.95
    assert not det._qualifies(det.diagnose(_BERTH_R, _BERTH_F, _BERTH_DN))
    # a thruster stuck at 1.67 N while its command moves by 1 N: told apart, and named
    k = np.arange(6)
    F = np.column_stack([1.7 + 0.05 * np.sin(k), 1.0 + 0.03 * k, 1.5 - 0.2 * k,
                         -0.1 + 0.02 * k])
    R = np.outer(1.67 - F[:, 2], det._Bw[:, 2])
    kind, thr, par, _, _ = det.diagnose(R, F, np.zeros_like(R))
    assert (kind, thr) == ("stuck", (2,)) and par == pytest.approx(1.67, abs=0.01)
    # and a small loss that explains its window exactly (a sway thruster commanded
    # 0.17-0.36 N) is still a loss, although the mismatch could nearly reproduce it
    F = _BERTH_F.copy()
    F[:, 2] = [-0.17, -0.21, -0.26, -0.31]
    R = np.outer(-F[:, 2], det._Bw[:, 2])
    assert det.diagnose(R, F, _BERTH_DN)[:2] == ("lost", (2,))


def _stuck_episode(thruster, seed, duration=5.0):
    import dataclasses

    from mppidock.config import load_config
    from mppidock.faults.config import with_faults
    from mppidock.sim.episode import EpisodeSpec, run_episode

    cfg = with_faults(load_config("default"), ["thruster-stuck@1.0"])
    cfg = dataclasses.replace(cfg, faults=dataclasses.replace(cfg.faults, thruster=thruster))
    spec = EpisodeSpec(config=cfg, start=(9.6, -5.0, 0.0), dock=(10.0, -5.0, 0.0), seed=seed,
                       duration=duration)
    return run_episode(spec).metrics


def test_a_sway_thruster_stuck_beyond_3_n_aborts_with_its_hold_margin():
    # seed 11 draws 4.34 N: a sway thruster beyond 6 a / b = 3 N leaves a moment the surge
    # pair cannot take (mppidock.vessel.authority); the reason states the computed margin
    m = _stuck_episode(2, 11, duration=8.0)  # the abort's 5 s hold ends it
    f = m["faults"]
    assert f["injected"][0]["value"] == pytest.approx(4.34, abs=0.01)
    assert m["outcome"] == "aborted" and f["aborted_at_s"] < 2.0
    assert "cancel -3.00 to 3.00 N (hold margin -1." in f["abort_reason"]
    assert "sway_bow" in f["abort_reason"]


def test_a_sway_thruster_stuck_within_what_the_others_cancel_goes_on():
    # seed 5 draws -1.90 N on the stern sway thruster: held with 1.1 N of margin, no abort
    m = _stuck_episode(3, 5)
    f = m["faults"]
    assert f["injected"][0]["value"] == pytest.approx(-1.90, abs=0.01)
    assert f["thrusters_failed"]["3"] == pytest.approx(-1.90, abs=0.3)
    assert f["abort_reason"] is None and m["outcome"] != "aborted"


def test_a_first_pair_asked_for_little_thrust_is_declared_after_three_windows():
    # both sway thrusters lost near the berth while asked for tenths of a newton (seed
    # 1984606777's front episode: the pair explained every window for 6 s, below the 1 N a
    # second fault needs, and was never declared): declared after 3 whole windows, not before
    det = _detector()
    p = param_vector(V)
    x = np.array([0.0, 0.0, 0.0, 0.3, 0.0, 0.0])
    declared = None
    for k in range(60):
        cmd = np.array([0.8 + 0.3 * math.sin(k / 4), 0.8, 0.2 * math.sin(k / 6), -0.2 - 0.01 * k])
        applied = cmd.copy()
        if k >= 10:  # lost from t = 1.0 s; never 1 N not delivered
            applied[2] = applied[3] = 0.0
        x_new = rk4_single(x, applied, p, np.zeros(5), DT, 4)
        det.update((k + 1) * DT, x, cmd, x_new, np.zeros(5))
        if det.failed and declared is None:
            declared = (k + 1) * DT
        x = x_new
    assert det.failed == {2: 0.0, 3: 0.0}
    assert 1.0 + 3.0 <= declared <= 1.0 + 3.6


def test_a_stuck_sway_thruster_is_fitted_without_the_damping_shortfall():
    # the residual force is the step's input gain inverted, not M / dt: with M / dt the
    # yaw damping alone (d33 dt / (2 m33) = 4.5 %) took 0.24 N off a sway thruster stuck
    # at 3.37 N (fitted 3.13 N), which decides whether the others can cancel it (3 N)
    det = _detector()
    p = param_vector(V)
    x = np.array([0.0, 0.0, 0.0, 0.3, 0.05, 0.1])
    for k in range(20):
        cmd = np.array([1.0 + 0.5 * math.sin(k / 3), 0.6, 0.4 * math.cos(k / 4), -0.3])
        applied = cmd.copy()
        if k >= 10:
            applied[2] = 3.37
        x_new = rk4_single(x, applied, p, np.zeros(5), DT, 4)
        det.update((k + 1) * DT, x, cmd, x_new, np.zeros(5))
        x = x_new
    assert set(det.failed) == {2}
    assert det.failed[2] == pytest.approx(3.37, abs=0.01)


def test_two_lost_thrusters_abort_stating_the_authority_left():
    # two thrusters span only a plane of (X, Y, N): the reason names an axis with none left
    from mppidock.config import load_config
    from mppidock.faults.config import with_faults
    from mppidock.sim.episode import EpisodeSpec, run_episode

    cfg = with_faults(load_config("default"), ["two-thruster-loss@1.0"])
    spec = EpisodeSpec(config=cfg, start=(5.0, -5.0, 0.0), dock=(10.0, -5.0, 0.0), seed=3,
                       duration=8.0)
    m = run_episode(spec).metrics
    assert m["outcome"] == "aborted"
    assert m["faults"]["abort_reason"].endswith("(least authority 0.00 N along +X)")


def test_an_abort_during_the_success_hold_ends_aborted():
    # 0.2 m from the berth's center the 10 s success hold runs from the start; two
    # thrusters lost at 3 s are diagnosed and the abort declared at ~7 s, and the hold
    # would complete at 10 s, during the abort's 5 s brake: the abort is final
    from mppidock.config import load_config
    from mppidock.faults.config import with_faults
    from mppidock.sim.episode import EpisodeSpec, run_episode

    cfg = with_faults(load_config("default"), ["two-thruster-loss@3.0"])
    spec = EpisodeSpec(config=cfg, start=(9.8, -5.0, 0.0), dock=(10.0, -5.0, 0.0), seed=3,
                       duration=25.0)
    m = run_episode(spec).metrics
    assert m["faults"]["aborted_at_s"] < 10.0 - 0.5  # declared before the hold's end
    assert m["outcome"] == "aborted"
    assert m["docked_at_s"] is None


def _small_loss_run(det, noise=0.0, onset=3.0, steps=60, seed=2):
    """A front approach's last metres (true state, a plant that is the model): surge
    thrusters at ~0.8 N, sway thruster 2 asked for only 0.08-0.12 N, and it is lost at
    ``onset``; white noise of ``noise`` [m/s, rad/s] on the velocities the detector sees.
    Returns the (thruster, time) hits."""
    p = param_vector(V)
    rng = np.random.default_rng(seed)
    x = np.zeros(6)
    seen_prev = x.copy()
    hits = []
    for k in range(steps):
        t = (k + 1) * DT
        cmd = np.array([0.8 + 0.1 * math.sin(0.2 * k), 0.8 - 0.1 * math.sin(0.2 * k),
                        0.1 + 0.02 * math.sin(0.5 * k), -0.05 + 0.02 * math.cos(0.3 * k)])
        applied = det.delivered(cmd)
        if t - DT >= onset:
            applied[2] = 0.0
        x_new = rk4_single(x, applied, p, np.zeros(5), DT, 4)
        seen = x_new.copy()
        seen[3:6] += noise * rng.standard_normal(3)
        hit = det.update(t, seen_prev, cmd, seen, np.zeros(5))
        if hit is not None:
            hits.append((hit, t))
        x, seen_prev = x_new, seen
    return hits


def test_a_small_loss_is_found_when_the_quiet_residual_allows():
    # a sway thruster asked for 0.1 N is lost: below the fixed 0.15 N it was never
    # diagnosed (8 of 13 late front detections of the 50-per-family campaign); with the
    # quiet residual ~0 the threshold is the 0.05 N floor and it is found within 1 s
    det = _detector()
    hits = _small_loss_run(det)
    assert len(hits) == 1 and hits[0][0] == 2 and 0.0 < hits[0][1] - 3.0 <= 1.0
    assert det.failed == {2: 0.0}
    assert det.noise_threshold() == pytest.approx(0.05)


def test_a_noisy_residual_keeps_the_fixed_threshold():
    # velocity noise of 0.2 mm/s (a quiet residual of ~0.07 N RMS; navigation from sensors
    # gives 0.2-1 N): 3 x that RMS is beyond the configured 0.15 N, which stays the
    # threshold, and a 0.1 N loss within that noise is not declared
    det = _detector()
    hits = _small_loss_run(det, noise=0.0002)
    assert det._quiet_n >= 10  # the RMS is measured, not the fallback
    assert det.noise_threshold() == pytest.approx(0.15)
    assert hits == []


class _AlwaysBounded(ThrusterFaultDetector):
    """The detector with the bounded mismatch fit's value on every window (the rule before
    the unbounded lower bound decided when it is needed)."""

    def _window_fits(self, X, A):
        _, c2, alpha, left = super()._window_fits(X, A)
        return float(np.sum(left ** 2)), c2, alpha, left


def _random_windows(rng, Bw, cases=300):
    """``(R, F, Dn)`` of ``cases`` random windows: noise, and every fourth window with noise
    alone, a lost thruster, a plant 30 % off or a constant body force added."""
    for case in range(cases):
        n = int(rng.integers(3, 15))
        F = _commands(n, rng, lo=-4.0, hi=4.0)
        R = rng.normal(0.0, rng.choice([0.05, 0.3, 1.0]), (n, 3))
        kind = case % 4
        if kind == 1:  # a lost thruster
            R += np.outer(-F[:, case % 3], Bw[:, case % 3])
        elif kind == 2:  # a plant 30 % off: thrust delivered short, damping off
            R += -0.3 * (F @ Bw.T) + rng.normal(0.0, 0.5) * rng.normal(0, 1, (n, 3))
        elif kind == 3:  # a constant body force
            R += rng.normal(0.0, 2.0, 3)
        yield R, F, rng.normal(0.0, 1.0, (n, 3))


def test_the_bounded_fit_skipped_only_where_it_cannot_change_the_diagnosis():
    # noise, faults, mismatches and mixtures: the diagnosis (kind, thrusters, parameter,
    # share explained, thrust missing) is the same number for number as with the bounded
    # fit's value on every window
    rng = np.random.default_rng(11)
    fast, ref = _detector(), _AlwaysBounded(V, DT, 0.15, 1.0)
    below = 0
    for R, F, Dn in _random_windows(rng, fast._Bw):
        got, want = fast.diagnose(R, F, Dn), ref.diagnose(R, F, Dn)
        if want is None:
            assert got is None
            continue
        assert got == want
        A = fast._mismatch_design(F @ fast._Bw.T, Dn)
        low, _, _, left = fast._window_fits(R, A)
        below += float(np.sum(left ** 2)) > low * (1.0 + 1e-6)
    assert below > 30  # the lower bound was not the bounded value on many windows


class _ScipyTRF(ThrusterFaultDetector):
    """The detector as it was: numpy's least squares for the unbounded fits and scipy's
    lsq_linear (TRF) for the bounded mismatch fit."""

    def _mismatch_left(self, X, A):
        from scipy.optimize import lsq_linear

        lim = np.array([0.5, 1.0, 0.5, 0.5, 0.5])  # ALPHA_MAX, BETA_MAX, OFFSET_MAX x 3
        coef = lsq_linear(A, X.ravel(), bounds=(-lim, lim)).x
        return float(coef[0]), X - (A @ coef).reshape(X.shape[0], 3)

    def _window_fits(self, X, A):
        b = X.ravel()
        coef, *_ = np.linalg.lstsq(A, b, rcond=None)
        r = b - A @ coef
        c2, *_ = np.linalg.lstsq(A[:, :2], b, rcond=None)
        alpha, left = self._mismatch_left(X, A)
        return float(r @ r) * (1.0 - 1e-9), c2, alpha, left


def test_the_exact_bounded_fit_gives_the_diagnoses_scipy_gave():
    # the same windows as above against the former fits (numpy's unbounded least squares,
    # scipy's TRF for the bounded one): the same hypothesis, thrusters and parameter; a
    # mismatch's thrust factor and share explained to TRF's tolerance (its answer is an
    # approximation, the exact one leaves no more)
    rng = np.random.default_rng(11)
    fast, ref = _detector(), _ScipyTRF(V, DT, 0.15, 1.0)
    kinds = set()
    for R, F, Dn in _random_windows(rng, fast._Bw):
        got, want = fast.diagnose(R, F, Dn), ref.diagnose(R, F, Dn)
        if want is None:
            assert got is None
            continue
        kinds.add(got[0])
        assert got[:2] == want[:2]
        if got[0] == "mismatch":
            assert got[2] == pytest.approx(want[2], abs=1e-5)
            assert got[3] == pytest.approx(want[3], abs=1e-9) and got[4] == want[4]
        else:
            assert got[2:] == want[2:]
    assert {"mismatch", "lost", "none"} <= kinds
