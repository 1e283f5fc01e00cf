"""Navigation sensors, the EKF and the faults' injection and detection (docs/navigation.md,
docs/faults.md)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from mppidock.config import VesselParams, load_config
from mppidock.faults.config import FaultsConfig, fault_entries, parse_fault, with_faults
from mppidock.faults.detect import ThrusterFaultDetector
from mppidock.faults.schedule import InjectedFaults, draw_faults
from mppidock.navigation.config import NavigationConfig
from mppidock.navigation.ekf import NavEKF
from mppidock.navigation.navigator import Navigator, compose, invert
from mppidock.navigation.sensors import NavSensors
from mppidock.vessel.model import param_vector, rk4_single

DT = 0.1


def test_presets_navigation_on_only_in_realistic():
    assert not load_config("default").navigation.enabled
    assert not load_config("paper").navigation.enabled
    assert load_config("realistic").navigation.enabled


def test_gnss_rate_and_gauss_markov_bias_statistics():
    cfg = NavigationConfig(enabled=True, gnss_rate_hz=1.0, gnss_sigma=0.0,
                           gnss_bias_sigma=2.0, gnss_bias_tau_s=20.0)
    s = NavSensors(cfg, DT, np.random.default_rng(3))
    bias, fired = [], 0
    for k in range(200_000):
        r = s.sample(k, np.zeros(6))
        if r.gnss is not None:
            fired += 1
            bias.append(r.gnss[0])
    assert fired == 20_000  # 1 Hz at 10 Hz ticks
    b = np.asarray(bias)
    assert abs(b.std() - 2.0) < 0.15  # stationary std
    lag1 = np.corrcoef(b[:-1], b[1:])[0, 1]
    assert abs(lag1 - math.exp(-1.0 / 20.0)) < 0.02  # first-order correlation over 1 s


def test_sensor_faults_hooks():
    class F:
        def gnss_available(self, t):
            return t >= 1.0

        def gnss_offset(self, t):
            return np.array([3.0, 0.0])

        def compass_offset(self, t):
            return 0.1

    cfg = NavigationConfig(enabled=True, gnss_rate_hz=10.0, gnss_sigma=0.0,
                           gnss_bias_sigma=0.0, compass_sigma_deg=0.0)
    s = NavSensors(cfg, DT, np.random.default_rng(0), F())
    assert s.sample(0, np.zeros(6)).gnss is None  # outage before 1 s
    r = s.sample(10, np.zeros(6))
    assert r.gnss == pytest.approx([3.0, 0.0]) and r.compass == pytest.approx(0.1)


def test_compose_invert():
    a = np.array([1.0, -2.0, 0.7])
    b = np.array([0.3, 0.5, -2.0])
    assert compose(a, invert(a)) == pytest.approx(np.zeros(3), abs=1e-12)
    assert compose(invert(a), compose(a, b)) == pytest.approx(b, abs=1e-12)


def test_ekf_prediction_is_the_vessel_model():
    v = VesselParams()
    ekf = NavEKF(v, NavigationConfig(enabled=True), DT)
    ekf.initialize(np.array([1.0, 2.0]), 0.3)
    ekf.x[3:6] = [0.5, 0.1, 0.05]
    f = np.array([3.0, 1.0, -2.0, 0.5])
    want = rk4_single(ekf.x[:6].copy(), f, param_vector(v), np.zeros(5), DT, 1)
    ekf.predict(f)
    assert ekf.state == pytest.approx(want, abs=1e-12)


def test_ekf_static_vessel_converges_and_estimates_gyro_bias():
    cfg = NavigationConfig(enabled=True, gnss_rate_hz=5.0, gnss_bias_sigma=0.0,
                           gyro_bias_sigma=0.01, gyro_bias_walk=0.0)
    nav = Navigator(cfg, VesselParams(), DT, np.random.default_rng(1))
    truth = np.array([3.0, 4.0, 0.5, 0.0, 0.0, 0.0])
    nav.reset(truth)
    nav.sensors.gyro_bias = 0.01  # rad/s, a known bias the filter must find
    for k in range(1, 3000):
        est = nav.step(k, np.zeros(4), truth)
    assert math.hypot(est[0] - 3.0, est[1] - 4.0) < 0.3
    assert abs(math.degrees(est[2] - 0.5)) < 0.5
    assert nav.ekf.x[6] == pytest.approx(0.01, abs=0.002)
    s = nav.summary()
    assert s["position_error_mean_m"] > 0 and s["heading_error_p95_deg"] >= 0


def test_ekf_tracks_a_current():
    v = VesselParams()
    cfg = NavigationConfig(enabled=True, gnss_rate_hz=5.0, gnss_bias_sigma=0.0)
    nav = Navigator(cfg, v, DT, np.random.default_rng(2))
    x = np.zeros(6)
    nav.reset(x)
    p, w = param_vector(v), np.array([0.2, -0.1, 0.0, 0.0, 0.0])
    for k in range(1, 1500):
        x = rk4_single(x, np.zeros(4), p, w, DT, 4)
        nav.step(k, np.zeros(4), x)
    assert nav.ekf.x[7:9] == pytest.approx([0.2, -0.1], abs=0.03)


def test_fault_names_and_config():
    assert parse_fault("thruster-loss@12.5") == ("thruster-loss", 12.5)
    with pytest.raises(ValueError, match="unknown fault"):
        parse_fault("thruster-gone")
    with pytest.raises(ValueError, match="start time"):
        parse_fault("gnss-outage@-1")
    with pytest.raises(ValueError, match="navigation"):
        with_faults(load_config("default"), ["gnss-outage"])
    cfg = with_faults(load_config("realistic"), ["gnss-outage"])
    assert cfg.faults.names == ("gnss-outage",)
    with pytest.raises(ValueError, match="start_max_s"):
        FaultsConfig(start_min_s=10.0, start_max_s=5.0)

    from mppidock.evaluation.params import ConfigEntry

    es = fault_entries([ConfigEntry.load("default")], "thruster-loss,lidar-blackout")
    assert [e.name for e in es] == ["default+thruster-loss", "default+lidar-blackout"]


def test_draw_faults_seeded_and_actuation():
    v = VesselParams()
    cfg = FaultsConfig(names=("thruster-stuck", "two-thruster-loss", "lidar-blackout@3"))
    a = draw_faults(cfg, v, np.random.default_rng(5))
    b = draw_faults(cfg, v, np.random.default_rng(5))
    assert a == b
    stuck, two, black = a
    assert 5.0 <= stuck.start_s <= 30.0 and v.thrust_min <= stuck.value <= v.thrust_max
    assert len(set(two.thrusters)) == 2
    assert black.start_s == 3.0 and black.end_s == 8.0
    inj = InjectedFaults(a, v)
    assert inj.lidar_ok(2.9) and not inj.lidar_ok(3.0) and inj.lidar_ok(8.0)
    out = inj.actuate(np.full(4, 2.0), 100.0)
    for i in two.thrusters:
        assert out[i] == 0.0
    mism = InjectedFaults(draw_faults(FaultsConfig(names=("plant-mismatch",)), v,
                                      np.random.default_rng(0)), v)
    assert mism.plant_vessel(v).m11 == pytest.approx(1.3 * v.m11)


def _drive(detector, fault_at, stuck_thruster, steps=80, seed=0, value=0.0, gain=None,
           plant=None):
    v = VesselParams()
    p = param_vector(plant or v)
    rng = np.random.default_rng(seed)
    x = np.zeros(6)
    for k in range(steps):
        cmd = np.clip(3.0 * np.sin(0.05 * k + np.arange(4)) + 0.3 * rng.standard_normal(4),
                      -6, 6)
        applied = cmd.copy()
        t = (k + 1) * DT
        if fault_at is not None and k * DT >= fault_at:
            for j in np.atleast_1d(stuck_thruster):
                applied[j] = value if gain is None else gain * applied[j]
        x_new = rk4_single(x, applied, p, np.zeros(5), DT, 4)
        hit = detector.update(t, x, cmd, x_new, np.zeros(5))
        if hit is not None:
            return hit, t
        x = x_new
    return None, None


def test_detector_finds_a_stuck_thruster_and_not_a_healthy_one():
    v = VesselParams()
    for i in range(4):
        d = ThrusterFaultDetector(v, DT, 0.5, 1.0)
        hit, t = _drive(d, 2.0, i)
        assert hit == i and t - 2.0 <= 2.0
        assert d.failed[i] == 0.0
    d = ThrusterFaultDetector(v, DT, 0.5, 1.0)
    assert _drive(d, None, 0) == (None, None)
    d = ThrusterFaultDetector(v, DT, 0.5, 1.0)  # stuck at a value
    hit, t = _drive(d, 2.0, 1, value=4.0)
    assert hit == 1 and d.failed[1] == pytest.approx(4.0, abs=0.05)
    d = ThrusterFaultDetector(v, DT, 0.5, 1.0)  # reduced to half
    hit, t = _drive(d, 2.0, 2, gain=0.5)
    assert hit == 2 and d.gains[2] == pytest.approx(0.5, abs=0.05)
    d = ThrusterFaultDetector(v, DT, 0.5, 1.0)  # a stuck value first fitted wrong
    d.failed[1] = 2.5
    assert _drive(d, 0.0, 1, value=4.0) == (None, None)
    assert d.failed == {1: pytest.approx(4.0, abs=0.05)} and d.refits >= 1
    d = ThrusterFaultDetector(v, DT, 0.5, 1.0)  # two lost at once
    hit, t = _drive(d, 2.0, [0, 3])
    assert sorted(d.failed) == [0, 3] and t - 2.0 <= 2.0
    # a plant 30 % heavier and more damped than the model is no thruster fault
    k = 1.3
    heavy = dataclasses.replace(v, m11=v.m11 * k, m22=v.m22 * k, m33=v.m33 * k,
                                d11=v.d11 * k, d22=v.d22 * k, d33=v.d33 * k)
    d = ThrusterFaultDetector(v, DT, 0.5, 1.0)
    assert _drive(d, None, 0, plant=heavy, steps=300) == (None, None)


def test_short_realistic_episode_reports_navigation():
    from mppidock.sim.episode import EpisodeSpec, run_episode

    cfg = with_faults(load_config("default"), ["thruster-loss@0.5"])
    cfg = dataclasses.replace(cfg, faults=dataclasses.replace(cfg.faults, thruster=0))
    spec = EpisodeSpec(config=cfg, start=(0.0, -5.0, 0.0), dock=(10.0, -5.0, 0.0), seed=0,
                       duration=4.0)
    m = run_episode(spec).metrics
    assert "navigation" not in m
    f = m["faults"]
    assert f["injected"][0]["thrusters"] == [0]
    assert f["fault_detected_at_s"] is not None and f["fault_detected_at_s"] <= 2.5
    assert f["thrusters_failed"] == {"0": 0.0}
    nav = run_episode(dataclasses.replace(spec, config=load_config("realistic"),
                                          duration=2.0)).metrics["navigation"]
    assert nav["position_error_mean_m"] is not None and nav["filter_ms_per_step"] > 0


def test_every_outcome_has_a_summary_marker():
    from mppidock.evaluation.figures import OUTCOME_MARKERS
    from mppidock.sim.metrics import OUTCOMES

    assert set(OUTCOMES) <= set(OUTCOME_MARKERS)  # summary.png marks every outcome


def _tick_steps(local_tau_s, ticks=600, seed=2):
    """Per-tick position steps [m] of the filter's estimate and of the local frame, for a
    vessel at rest under the realistic sensors (1 m GNSS noise at 1 Hz)."""
    from mppidock.navigation.navigator import Navigator

    cfg = dataclasses.replace(load_config("realistic").navigation, local_tau_s=local_tau_s)
    nav = Navigator(cfg, VesselParams(), DT, np.random.default_rng(seed))
    truth = np.zeros(6)
    nav.reset(truth)
    ekf, local = [nav.ekf.x[:2].copy()], [nav.local_state[:2]]
    for k in range(1, ticks):
        x = nav.step(k, np.zeros(4), truth)
        ekf.append(nav.ekf.x[:2].copy())
        local.append(x[:2])
    step = lambda a: np.linalg.norm(np.diff(np.asarray(a)[100:], axis=0), axis=1)  # noqa: E731
    return step(ekf), step(local), nav


def test_local_frame_takes_up_the_gnss_jumps():
    ekf, local, nav = _tick_steps(60.0)
    # the filter jumps at every 1 Hz fix (up to ~0.2 m a tick); the local frame moves by
    # what follows the fix (the filter's velocity and current), a fraction of that
    assert np.max(ekf) > 0.1
    assert np.max(local) < 0.25 * np.max(ekf)
    # and it is the filter's estimate less the offset not yet let in
    assert np.allclose(nav.local_state[:2], nav.ekf.x[:2] - nav.offset)
    # local_tau_s = 0: the filter's estimate itself
    ekf0, local0, nav0 = _tick_steps(0.0)
    assert np.allclose(local0, ekf0) and not np.any(nav0.offset)


def test_filter_step_is_predict_then_the_updates_in_order_bit_for_bit():
    # NavEKF.step (one compiled call) against predict and the update_* methods, one by one,
    # with fixes accepted and rejected by the gate, on the realistic preset's settings
    cfg = load_config("realistic")
    rng = np.random.default_rng(5)
    a = NavEKF(cfg.vessel, cfg.navigation, DT)
    b = NavEKF(cfg.vessel, cfg.navigation, DT)
    a.initialize(np.array([1.0, -2.0]), 0.3)
    b.initialize(np.array([1.0, -2.0]), 0.3)
    for k in range(60):
        thrust = rng.uniform(-8.0, 8.0, 4)  # beyond the limits too: clipped alike
        gnss = rng.normal(0.0, 1.0, 2) + (40.0 if k % 7 == 3 else 0.0) if k % 3 == 0 else None
        compass = float(rng.normal(0.3, 0.05)) if k % 2 == 0 else None
        gyro = float(rng.normal(0.0, 0.01))
        speed = rng.normal(0.0, 0.05, 2) if k % 4 == 1 else None
        a.predict(thrust)
        before = a.x[:2].copy()
        if gnss is not None:
            a.update_gnss(gnss, 0.1 * k)
        moved = a.x[:2] - before
        if compass is not None:
            a.update_compass(compass)
        a.update_gyro(gyro)
        if speed is not None:
            a.update_speed(speed)
        jump = b.step(thrust, gnss, 0.1 * k, compass, gyro, speed)
        assert (jump is None) == (gnss is None)
        if jump is not None:
            assert np.array_equal(jump, moved)
        assert np.array_equal(a.x, b.x) and np.array_equal(a.P, b.P)
        assert (a.t_gnss, a.gnss_rejected) == (b.t_gnss, b.gnss_rejected)
    assert b.gnss_rejected > 0  # the jumps were gated out
