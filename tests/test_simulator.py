"""Simulator episode loop: start checks, collisions, LiDAR timing, seeds, backends."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mppidock.config import DockConfig, LidarConfig, PlantOptions
from mppidock.sim.backends import EmbeddedBackend, make_backend
from mppidock.sim.simulator import Simulator
from mppidock.vessel.model import IPSI, IU
from mppidock.world.collision import CollisionChecker
from mppidock.world.geometry import World, compose, relative

WORLD = World()  # paper's dock at (10, -5), yaw 0
CENTER = (10.0, -5.0, 0.0)


@pytest.mark.parametrize("pose", [
    (10.0, -7.0, 0.0),  # on the starboard wall's center line
    (12.0, -5.0, 0.0),  # across the back wall
    (10.0, -5.0 - 1.95 + 0.24, 0.0),  # 1 cm into the starboard wall's inner face
    (8.0, -7.0, math.pi / 4),  # over the starboard wall's open end
])
def test_reset_rejects_a_start_overlapping_a_wall(pose):
    sim = Simulator(WORLD)
    with pytest.raises(ValueError, match=r"overlaps an obstacle.*clearance -?\d"):
        sim.reset(pose)


def test_reset_rejects_bad_poses_and_velocities():
    sim = Simulator(WORLD)
    with pytest.raises(ValueError, match="start pose must be three finite numbers.*nan"):
        sim.reset([0.0, math.nan, 0.0])
    with pytest.raises(ValueError, match="start pose must be three finite numbers"):
        sim.reset([0.0, 0.0])
    with pytest.raises(ValueError, match="start velocity must be three finite numbers.*inf"):
        sim.reset([0.0, 0.0, 0.0], [math.inf, 0.0, 0.0])


def test_reset_state_and_first_observation():
    sim = Simulator(WORLD, seed=3)
    obs = sim.reset([2.0, -4.0, 4.0], start_velocity=[0.5, 0.0, 0.1])
    np.testing.assert_allclose(obs.state, [2.0, -4.0, 4.0 - 2 * math.pi, 0.5, 0.0, 0.1])
    assert obs.t == 0.0 and not obs.collided
    np.testing.assert_array_equal(obs.thrust, np.zeros(4))
    assert obs.clearance == pytest.approx(CollisionChecker(WORLD).clearance(obs.state))
    assert obs.scan is not None and obs.scan.stamp == 0.0  # a sweep at reset
    np.testing.assert_array_equal(obs.scan.pose, obs.state[:3])


def test_driving_into_the_back_wall_ends_in_a_collision():
    sim = Simulator(WORLD)
    obs = sim.reset(CENTER)
    assert obs.clearance == pytest.approx(1.45)  # bow 0.5 m ahead, back face at 1.95 m
    history = [obs]
    while not obs.collided and obs.t < 10.0:
        obs = sim.step([6.0, 6.0, 0.0, 0.0])
        history.append(obs)
    assert obs.collided and obs.clearance <= 0.0
    assert all(o.clearance > 0 and not o.collided for o in history[:-1])
    assert obs.t < 3.0  # 1.45 m at up to 2 m/s
    # It stopped on the wall: bow within one step's travel past the inner face.
    bow_x = relative(WORLD.dock.pose, obs.state[:3])[0] + 0.5
    assert 1.95 <= bow_x < 1.95 + 0.1 * obs.state[IU] + 1e-9
    assert obs.clearance == pytest.approx(CollisionChecker(WORLD).clearance(obs.state))
    with pytest.raises(RuntimeError, match="reset"):
        sim.step(np.zeros(4))
    # A reset starts a fresh episode.
    obs = sim.reset(CENTER)
    assert not obs.collided and not sim.step(np.zeros(4)).collided


def test_sideways_into_a_side_wall_collides_too():
    sim = Simulator(WORLD)
    sim.reset(compose(WORLD.dock.pose, (0.0, 1.0, 0.0)))
    obs = None
    for _ in range(100):
        obs = sim.step([0.0, 0.0, 6.0, 6.0])  # sway to port
        if obs.collided:
            break
    assert obs.collided
    assert relative(WORLD.dock.pose, obs.state[:3])[1] + 0.25 >= 1.95  # port side on the wall


def test_lidar_sweeps_every_0_2_s_and_at_reset():
    sim = Simulator(WORLD, dt=0.1)  # 5 Hz LiDAR, 10 Hz control
    assert sim.scan_every == 2
    obs = sim.reset([5.0, -5.0, 0.0])
    stamps = [obs.scan.stamp]
    for k in range(1, 11):
        obs = sim.step([1.0, 1.0, 0.0, 0.0])
        assert obs.t == pytest.approx(0.1 * k)
        if k % 2 == 0:
            assert obs.scan is not None
            stamps.append(obs.scan.stamp)
            np.testing.assert_array_equal(obs.scan.pose, obs.state[:3])  # taken after the step
        else:
            assert obs.scan is None
    np.testing.assert_allclose(stamps, [0.0, 0.2, 0.4, 0.6, 0.8, 1.0])


def test_lidar_rate_must_divide_the_control_rate():
    fast = Simulator(WORLD, lidar=LidarConfig(rate_hz=10.0))
    fast.reset([5.0, -5.0, 0.0])
    assert all(fast.step(np.zeros(4)).scan is not None for _ in range(3))
    with pytest.raises(ValueError, match="whole multiple of dt"):
        Simulator(WORLD, lidar=LidarConfig(rate_hz=3.0))


def test_same_seed_same_episode_and_scans_use_the_simulator_stream():
    def episode(seed):
        sim = Simulator(WORLD, seed=seed, plant=PlantOptions(thruster_lag_s=0.1))
        obs = [sim.reset([5.0, -4.0, 0.1])]
        obs += [sim.step([3.0, 2.0, 1.0, -1.0]) for _ in range(6)]
        return [o.scan.ranges for o in obs if o.scan is not None], obs[-1].state

    scans_a, state_a = episode(7)
    scans_b, state_b = episode(7)
    scans_c, _ = episode(8)
    assert len(scans_a) == 4
    for a, b in zip(scans_a, scans_b, strict=True):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(state_a, state_b)
    fin = np.isfinite(scans_a[0])
    assert not np.array_equal(scans_a[0][fin], scans_c[0][fin])
    # A Generator passed in is the one used.
    rng = np.random.default_rng(7)
    sim = Simulator(WORLD, seed=rng)
    assert sim.rng is rng


def test_plant_options_are_used():
    euler = Simulator(WORLD, plant=PlantOptions(integrator="euler", substeps=1))
    rk4 = Simulator(WORLD, plant=PlantOptions(integrator="rk4", substeps=4))
    for sim in (euler, rk4):
        sim.reset([5.0, -5.0, 0.0], [0.0, 0.0, 1.0])
    a, b = euler.step(np.zeros(4)), rk4.step(np.zeros(4))
    # Euler over one 0.1 s step: psi = r dt = 0.1 exactly; RK4 sees the yaw rate decay.
    assert a.state[IPSI] == pytest.approx(0.1, abs=1e-15)
    assert b.state[IPSI] == pytest.approx(1.5 / 1.35 * (1 - math.exp(-0.09)), rel=1e-6)


def test_backends():
    backend = make_backend("embedded", WORLD, Simulator(WORLD).vessel, LidarConfig())
    assert isinstance(backend, EmbeddedBackend) and backend.name == "embedded"
    assert backend.clearance(CENTER) == pytest.approx(1.45)
    assert backend.collides((12.0, -5.0, 0.0))
    assert backend.cast(CENTER).shape == (3600,)
    with pytest.raises(ValueError, match="unknown backend 'gazebo'; expected one of embedded"):
        make_backend("gazebo", WORLD, Simulator(WORLD).vessel, LidarConfig())


def test_dock_at_another_pose():
    world = World(dock=DockConfig(x=-4.0, y=3.0, yaw=-2.0))
    sim = Simulator(world)
    obs = sim.reset(world.docked_pose())
    assert obs.clearance == pytest.approx(1.45)
    bow = obs.scan.ranges[1800]
    assert bow == pytest.approx(1.95, abs=0.5)  # noisy (sigma 0.1 m), on the back wall


def test_thrust_rate_limit_ramps_the_applied_thrust():
    """PlantOptions.thrust_rate_limit: at most rate * h N of change per sub-step, so a step
    command of 6 N at 20 N/s takes 0.3 s; the motion equals the unlimited plant fed the
    ramp itself; 0 (the default) applies the command at once."""
    rate, cmd = 20.0, np.array([6.0, -6.0, 1.0, 0.0])
    sim = Simulator(WORLD, plant=PlantOptions(thrust_rate_limit=rate))
    free = Simulator(WORLD, plant=PlantOptions(substeps=1))
    for s in (sim, free):
        s.reset([5.0, -5.0, 0.0])
    h = sim.dt / sim.plant.substeps
    expect = np.zeros(4)
    for _ in range(4):
        before = expect.copy()
        ramp = []
        for _ in range(sim.plant.substeps):
            expect = np.clip(cmd, expect - rate * h, expect + rate * h)
            ramp.append(expect.copy())
        obs = sim.step(cmd)
        np.testing.assert_allclose(sim.thrust, expect, atol=1e-12)
        np.testing.assert_allclose(obs.thrust, np.mean(ramp, axis=0), atol=1e-12)
        assert np.abs(sim.thrust - before).max() <= rate * sim.dt + 1e-12
    np.testing.assert_allclose(sim.thrust, [6.0, -6.0, 1.0, 0.0])  # reached after 0.3 s
    # substep by substep, the same as the unlimited plant fed that ramp
    ref = Simulator(WORLD, plant=PlantOptions(substeps=1), dt=h)
    ref.reset([5.0, -5.0, 0.0])
    sim.reset([5.0, -5.0, 0.0])
    expect = np.zeros(4)
    for _ in range(3):
        for _ in range(sim.plant.substeps):
            expect = np.clip(cmd, expect - rate * h, expect + rate * h)
            ref.step(expect)
        sim.step(cmd)
    np.testing.assert_allclose(sim.state, ref.state, atol=1e-12)
    free.step(cmd)
    np.testing.assert_array_equal(free.thrust, cmd)
    with pytest.raises(ValueError, match="thrust_rate_limit"):
        PlantOptions(thrust_rate_limit=-1.0)


# --- the scalar fast paths give numpy's numbers ---------------------------------------------

def test_dock_errors_and_hypot_pair_give_numpys_numbers():
    # dock_errors works on Python floats with a compiled hypot; the success criteria and the
    # logs must see exactly what numpy's scalar formulas give (math.hypot would not).
    from mppidock.sim.metrics import dock_errors, hypot_pair

    rng = np.random.default_rng(5)
    for _ in range(2000):
        s = np.concatenate([rng.normal(0, 30, 2), rng.uniform(-7, 7, 1), rng.normal(0, 2, 3)])
        d = np.array([*rng.normal(0, 30, 2), rng.uniform(-4, 4)])
        dpsi = (s[2] - d[2] + np.pi) % (2 * np.pi) - np.pi
        want = (float(np.hypot(s[0] - d[0], s[1] - d[1])), float(abs(np.degrees(dpsi))),
                float(np.hypot(s[3], s[4])), float(abs(s[5])))
        assert tuple(dock_errors(s, d)) == want
        a, b = rng.normal(0, 50, 2)
        assert hypot_pair(a, b, b, a) == (float(np.hypot(a, b)), float(np.hypot(b, a)))


@pytest.mark.parametrize("n", [1, 3, 4, 7])
def test_held_mean_sums_sub_step_by_sub_step(n):
    from mppidock.sim.simulator import _held_mean

    rng = np.random.default_rng(n)
    for _ in range(200):
        cmd = rng.normal(0, 3, 4)
        total = np.zeros(4)
        for _ in range(n):
            total += cmd
        assert _held_mean(cmd, n).tolist() == (total / n).tolist()
