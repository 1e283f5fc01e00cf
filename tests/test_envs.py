"""The Gymnasium environments: API conformance, seeding, options, bad input, the baseline."""

from __future__ import annotations

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env, data_equivalence

import mppidock.envs  # noqa: F401 - registers the environments
from mppidock.envs import MPPIPolicy
from mppidock.errors import ParameterError

IDS = ("mppidock/Docking-v0", "mppidock/DockingState-v0")


def _no_warnings(fn, *args, **kwargs):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = fn(*args, **kwargs)
    assert [str(w.message) for w in caught] == []
    return out


@pytest.mark.parametrize("env_id", IDS)
def test_check_env_passes_without_warnings(env_id):
    env = gym.make(env_id, duration=5.0)
    try:
        _no_warnings(check_env, env.unwrapped)
    finally:
        env.close()


@pytest.mark.parametrize("env_id", IDS)
def test_passive_checker_is_silent_over_an_episode(env_id):
    def episode():
        env = gym.make(env_id, duration=3.0)  # PassiveEnvChecker is on by default
        env.action_space.seed(1)
        env.reset(seed=1)
        n, done = 0, False
        while not done:
            _, _, term, trunc, _ = env.step(env.action_space.sample())
            done, n = term or trunc, n + 1
        env.close()
        return n

    assert _no_warnings(episode) == 31  # ticks 0..30; the 31st step hits the time limit


def _rollout(env, seed, actions, options=None):
    obs, info = env.reset(seed=seed, options=options)
    out = [(obs, 0.0, info)]
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        out.append((obs, r, info))
        if term or trunc:
            break
    return out


@pytest.mark.parametrize("env_id", IDS)
def test_same_seed_and_actions_give_identical_observations_rewards_infos(env_id):
    env = gym.make(env_id, scenario="side", current=0.1, wind=2.0)
    actions = np.random.default_rng(3).uniform(-1, 1, (25, 4))
    a = _rollout(env, 7, actions)
    _rollout(env, 8, actions)  # another episode in between
    b = _rollout(env, 7, actions)
    env.close()
    assert len(a) == len(b) == 26
    for (oa, ra, ia), (ob, rb, ib) in zip(a, b, strict=True):
        assert data_equivalence(oa, ob, exact=True)
        assert ra == rb
        assert data_equivalence(ia, ib, exact=True)


def test_lidar_noise_depends_on_the_seed():
    env = gym.make("mppidock/Docking-v0")
    o1, _ = env.reset(seed=1)
    o2, _ = env.reset(seed=2)
    env.close()
    assert not np.array_equal(o1["lidar"], o2["lidar"])


def test_reset_without_seed_continues_the_seeded_generator():
    env = gym.make("mppidock/DockingState-v0", current=0.2)
    env.reset(seed=5)
    _, i1 = env.reset()
    env.reset(seed=5)
    _, i2 = env.reset()
    env.close()
    assert i1["seed"] == i2["seed"] != 5
    assert i1["current"] == i2["current"]


def _run_log(scenario, seed, duration):
    from mppidock.config import load_config
    from mppidock.sim.episode import EpisodeSpec, run_episode
    from mppidock.sim.scenarios import scenario_start

    cfg = load_config("default")
    dock = tuple(cfg.dock.pose)
    spec = EpisodeSpec(config=cfg, start=tuple(float(v) for v in scenario_start(scenario, dock)),
                       dock=dock, seed=seed, scenario=scenario, duration=duration)
    res = run_episode(spec)
    cols = ("x", "y", "psi", "u", "v", "r", "f0", "f1", "f2", "f3")
    return np.column_stack([res.log[c] for c in cols]), res.metrics


def _env_log(scenario, seed, duration, action_scale):
    env = gym.make("mppidock/Docking-v0", scenario=scenario, duration=duration,
                   action_scale=action_scale)
    policy = MPPIPolicy(env)
    base = env.unwrapped
    obs, info = env.reset(seed=seed)
    done = False
    while not done:
        obs, _, term, trunc, info = env.step(policy(obs, info))
        done = term or trunc
    log = base.loop.log()
    env.close()
    cols = ("x", "y", "psi", "u", "v", "r", "f0", "f1", "f2", "f3")
    return np.column_stack([log[c] for c in cols]), info


@pytest.mark.slow
@pytest.mark.parametrize("scenario, seed", [("front", 0), ("side", 1), ("behind", 2)])
def test_mppi_policy_reproduces_mppidock_run_bit_for_bit(scenario, seed):
    """The first 8 s (80 ticks) of ``mppidock run --scenario S --seed N``, tick by tick."""
    ref, metrics = _run_log(scenario, seed, 8.0)
    got, info = _env_log(scenario, seed, 8.0, "newton")
    assert ref.shape == got.shape == (81, 10)
    assert np.array_equal(ref, got)
    assert info["outcome"] == metrics["outcome"] == "timeout"
    assert info["metrics"]["position_error_m"] == metrics["position_error_m"]


@pytest.mark.slow
def test_mppi_policy_with_unit_actions_matches_to_rounding():
    ref, _ = _run_log("side", 3, 8.0)
    got, _ = _env_log("side", 3, 8.0, "unit")
    assert ref.shape == got.shape
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-9)


def test_async_vector_env_with_two_workers():
    envs = gym.make_vec("mppidock/DockingState-v0", num_envs=2, vectorization_mode="async",
                        duration=2.0)
    try:
        obs, info = envs.reset(seed=[0, 1])
        assert obs["velocity"].shape == (2, 3)
        assert list(info["seed"]) == [0, 1]
        for _ in range(25):  # past the time limit: both reset themselves
            obs, rew, term, trunc, info = envs.step(envs.action_space.sample())
        assert rew.shape == (2,) and envs.observation_space.contains(obs)
    finally:
        envs.close()


# --- options -------------------------------------------------------------------------------

def test_unknown_options_name_the_option():
    with pytest.raises(ParameterError, match="unknown option 'sceanrio'") as exc:
        gym.make("mppidock/Docking-v0", sceanrio="side")
    assert exc.value.field == "sceanrio"
    env = gym.make("mppidock/DockingState-v0")
    with pytest.raises(ParameterError, match="unknown option 'wnd'") as exc:
        env.reset(options={"wnd": 1.0})
    assert exc.value.field == "wnd"
    with pytest.raises(ParameterError, match="can only be given to gymnasium.make"):
        env.reset(options={"lidar_sectors": 8})
    with pytest.raises(ParameterError, match="lidar"):
        env.reset(options={"lidar": {"noise": 0.0}})
    env.close()


@pytest.mark.parametrize("kwargs, field", [
    ({"scenario": "left"}, "scenario"), ({"dock": (1.0, 2.0)}, "dock"),
    ({"current": -0.1}, "current"), ({"wind": (1.0, float("nan"))}, "wind"),
    ({"duration": 0}, "duration"), ({"lidar_sectors": 0}, "lidar_sectors"),
    ({"reward_weights": {"speed": 1.0}}, "reward_weights"), ({"action_scale": "N"},
                                                              "action_scale"),
    ({"random_start": "yes"}, "random_start"), ({"config": "nosuch"}, "config"),
    ({"perception": 1}, "perception"),
])
def test_bad_option_values_fail_with_their_name(kwargs, field):
    with pytest.raises(ParameterError) as exc:
        gym.make("mppidock/Docking-v0", **kwargs).reset(seed=0)
    assert exc.value.field == field


def test_start_inside_a_wall_is_refused():
    env = gym.make("mppidock/DockingState-v0")
    with pytest.raises(ParameterError, match="overlaps") as exc:
        env.reset(options={"start": (12.0, -5.0, 0.0)}, seed=0)  # on the back wall
    assert exc.value.field == "start"
    env.close()


def test_reset_options_apply_to_that_episode_only():
    env = gym.make("mppidock/DockingState-v0", scenario="front")
    _, info = env.reset(seed=0, options={"dock": (3.0, 4.0, 1.0), "current": (0.2, 0.5),
                                         "wind": (3.0, None), "scenario": "behind"})
    assert info["dock_true"].tolist() == [3.0, 4.0, 1.0]
    assert info["current"] == [0.2, 0.5]
    assert info["wind"][0] == 3.0 and info["wind"][1] != 0.0  # drawn from the seed
    from mppidock.sim.scenarios import scenario_start

    assert np.allclose(info["state"][:3], scenario_start("behind", (3.0, 4.0, 1.0)))
    _, info = env.reset(seed=0)
    assert info["dock_true"].tolist() == [10.0, -5.0, 0.0] and info["current"] == [0.0, 0.0]
    env.close()


def test_disturbance_direction_is_drawn_as_mppidock_run_draws_it():
    from mppidock.evaluation.params import draw_disturbance
    from mppidock.sim.seeding import episode_streams

    env = gym.make("mppidock/DockingState-v0", current=0.15, wind=4.0)
    _, info = env.reset(seed=11)
    env.close()
    d = draw_disturbance(episode_streams(11).disturbance, 0.15, 4.0, None, None)
    assert info["current"] == [d.current_speed, d.current_dir]
    assert info["wind"] == [d.wind_force, d.wind_dir]


def test_random_start_is_the_eval_family_draw():
    from mppidock.config import load_config
    from mppidock.evaluation.families import FAMILIES, StartSampler
    from mppidock.sim.seeding import episode_streams
    from mppidock.world.geometry import compose, relative

    cfg = load_config("default")
    env = gym.make("mppidock/DockingState-v0", scenario="side", random_start=True)
    for seed in (0, 1):
        _, info = env.reset(seed=seed)
        local = StartSampler(cfg.dock, cfg.vessel).sample("side", episode_streams(seed).start)
        assert np.array_equal(info["state"][:3], compose(cfg.dock.pose, local))
        assert FAMILIES["side"].contains(relative(cfg.dock.pose, info["state"][:3]))
    env.close()


def test_lidar_option_changes_the_sensor():
    env = gym.make("mppidock/Docking-v0", lidar_sectors=12)
    o1, _ = env.reset(seed=1, options={"lidar": {"noise_sigma": 0.0}})
    o2, _ = env.reset(seed=2, options={"lidar": {"noise_sigma": 0.0}})
    assert o1["lidar"].shape == (12,)
    assert np.array_equal(o1["lidar"], o2["lidar"])  # no noise: the seed no longer matters
    assert o1["lidar"].max() == 50.0  # no return within range: reported as max_range
    env.close()


# --- bad input, episode end ----------------------------------------------------------------

def test_actions_outside_the_box_are_clipped_and_counted():
    env = gym.make("mppidock/DockingState-v0")
    env.reset(seed=0)
    obs, _, _, _, info = env.step(np.array([2.0, -3.0, 0.5, 1.0]))
    assert info["clipped"] == 2 and info["clipped_total"] == 2
    assert obs["last_command"].tolist() == [1.0, -1.0, 0.5, 1.0]
    assert env.unwrapped.loop.log()["f0"][-1] == 6.0  # thrust_max
    _, _, _, _, info = env.step(np.array([np.inf, 0.0, 0.0, 0.0]))
    assert info["clipped"] == 1 and info["clipped_total"] == 3
    with pytest.raises(ValueError, match="NaN"):
        env.step(np.array([0.0, np.nan, 0.0, 0.0]))
    with pytest.raises(ValueError, match="4 numbers"):
        env.step(np.zeros(3))
    env.close()


def test_collision_terminates_with_the_penalty():
    env = gym.make("mppidock/DockingState-v0", start=(10.0, -7.5, 0.0), collision_penalty=50.0)
    env.reset(seed=0)  # just outside the starboard wall, pushed sideways into it
    for _ in range(100):
        _, r, term, trunc, info = env.step(np.array([0.0, 0.0, 1.0, 1.0]))
        if term or trunc:
            break
    env.close()
    assert term and not trunc and info["outcome"] == "collided"
    assert r < -50.0 + 1.0 and info["metrics"]["collided"] is True


def test_time_limit_truncates():
    env = gym.make("mppidock/DockingState-v0", duration=0.5)
    env.reset(seed=0)
    ends = [env.step(np.zeros(4))[2:4] for _ in range(6)]
    assert ends[-1] == (False, True) and all(e == (False, False) for e in ends[:-1])
    env.close()


def test_reward_is_the_negative_weighted_cost_terms():
    env = gym.make("mppidock/DockingState-v0", reward_weights={"dock_goal": 2.0, "velocity": 0})
    env.reset(seed=0)
    _, r, _, _, info = env.step(np.zeros(4))
    terms = info["reward_terms"]
    assert terms["velocity"] == 0.0 and terms["dock_goal"] < 0.0
    assert r == pytest.approx(sum(terms.values()))
    env.close()
    plain = gym.make("mppidock/DockingState-v0")
    plain.reset(seed=0)
    _, _, _, _, info0 = plain.step(np.zeros(4))
    plain.close()
    assert terms["dock_goal"] == pytest.approx(2.0 * info0["reward_terms"]["dock_goal"])


def test_state_env_casts_no_lidar():
    env = gym.make("mppidock/DockingState-v0")
    env.reset(seed=0)
    for _ in range(3):
        env.step(np.zeros(4))
    loop = env.unwrapped.loop
    assert loop.last_scan is None and not loop.sim.scans
    assert set(env.observation_space.spaces) == {"velocity", "dock_pose", "last_command"}
    env.close()


def test_rgb_array_render_is_the_video_top_view():
    env = gym.make("mppidock/DockingState-v0", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    env.close()
    assert frame.shape == (360, 480, 3) and frame.dtype == np.uint8
    assert frame.std() > 0


def test_gym_baseline_example_runs(capsys):
    from test_examples import _load

    baseline = _load("gym_baseline")
    assert baseline.main(["--env", "DockingState-v0", "--episodes", "1", "--duration",
                          "1"]) == 0
    assert "docked 0/1 (0.0 %)" in capsys.readouterr().out


def test_perception_off_observes_the_lidar_alone():
    env = gym.make("mppidock/Docking-v0", perception=False, lidar_sectors=8)
    obs, info = env.reset(seed=0)
    assert set(obs) == {"velocity", "last_command", "lidar"} and obs["lidar"].shape == (8,)
    obs, _, _, _, info = env.step(np.zeros(4))
    assert info["estimate_status"] == "none" and env.observation_space.contains(obs)
    env.close()


def test_human_rendering_needs_a_display(monkeypatch):
    from mppidock.errors import ParameterUnavailable

    monkeypatch.setattr("sys.platform", "linux")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(ParameterUnavailable, match="needs a display") as exc:
        mppidock.envs.DockingStateEnv(render_mode="human")
    assert exc.value.field == "render_mode"


def test_module_qualified_id_imports_and_registers():
    env = gym.make("mppidock.envs:mppidock/DockingState-v0")
    assert env.spec.id == "mppidock/DockingState-v0"
    env.close()


def test_lidar_dropout_condition_reaches_the_observation():
    env = gym.make("mppidock/Docking-v0", lidar_sectors=12)
    obs, _ = env.reset(seed=0, options={"lidar": {"dropout": 1.0}})
    env.close()
    assert np.all(obs["lidar"] == 50.0)  # every beam dropped: no return anywhere


# --- obstacles and the harbour --------------------------------------------------------------

def test_obstacles_option_takes_objects_tables_and_strings():
    from mppidock.world.geometry import Circle

    env = gym.make("mppidock/Docking-v0", obstacles=["circle:2,-12,0.5"])
    env.reset(seed=0, options={"obstacles": [Circle(2.0, -12.0, 0.5),
                                             {"shape": "box", "x": 0.0, "y": 5.0, "yaw": 0.0,
                                              "length": 3.0, "width": 1.0}]})
    obs = env.unwrapped.loop.spec.obstacles
    assert [type(o).__name__ for o in obs] == ["Circle", "Box"]
    assert env.unwrapped.loop.world.obstacles == obs  # in the simulated world
    env.reset(seed=0)
    assert len(env.unwrapped.loop.world.obstacles) == 1  # the make-time one again
    with pytest.raises(ParameterError) as exc:
        env.reset(seed=0, options={"obstacles": ["circle:1,2"]})
    assert exc.value.field == "obstacles"
    with pytest.raises(ParameterError, match="opening") as exc:  # inside the berth
        env.reset(seed=0, options={"obstacles": ["circle:10,-5,0.3"]})
    env.close()


@pytest.mark.slow
def test_mppi_policy_in_the_harbour_reproduces_mppidock_run():
    """``mppidock run --scenario harbour --seed 3``'s first 8 s, tick by tick: the same
    harbour and start, and the policy maps the obstacles from the same sweeps."""
    from mppidock.cli import build_parser
    from mppidock.commands.run import build_spec
    from mppidock.sim.episode import run_episode

    args = build_parser().parse_args(["run", "--scenario", "harbour", "--seed", "3",
                                      "--duration", "8"])
    spec = build_spec(args)
    assert spec.obstacles  # the harbour's quay, boats and pilings
    res = run_episode(spec)
    cols = ("x", "y", "psi", "u", "v", "r", "f0", "f1", "f2", "f3", "obstacle_cells")
    ref = np.column_stack([res.log[c] for c in cols])
    env = gym.make("mppidock/Docking-v0", scenario="harbour", duration=8.0,
                   action_scale="newton")
    policy = MPPIPolicy(env)
    obs, info = env.reset(seed=3)
    assert env.unwrapped.loop.spec.obstacles == spec.obstacles
    done = False
    cells = []
    while not done:
        action = policy(obs, info)
        cells.append(len(policy.controller.map.cells))
        obs, _, term, trunc, info = env.step(action)
        done = term or trunc
    log = env.unwrapped.loop.log()
    env.close()
    got = np.column_stack([log[c] for c in cols[:-1]])
    assert np.array_equal(ref[:, :-1], got)
    assert max(cells) > 0  # the policy did map obstacles
    assert cells == ref[:len(cells), -1].astype(int).tolist()


@pytest.mark.parametrize("low, high", [(-1.0, 1.0), (-2.5, 4.0),
                                       (np.array([-1.0, 0.0, -3.0, 0.1], np.float32),
                                        np.array([1.0, 2.0, 0.5, 0.2], np.float32))])
def test_action_box_samples_what_gymnasium_box_samples(low, high):
    """The fast ``sample`` draws Gymnasium's values bit for bit from the same seed."""
    from gymnasium import spaces

    from mppidock.envs.action_box import ActionBox

    fast = ActionBox(low, high, (4,), dtype=np.float32)
    ref = spaces.Box(low, high, (4,), dtype=np.float32)
    fast.seed(11)
    ref.seed(11)
    a = np.array([fast.sample() for _ in range(2000)])
    b = np.array([ref.sample() for _ in range(2000)])
    assert a.dtype == b.dtype == np.float32
    assert np.array_equal(a, b)
    assert all(fast.contains(x) for x in a[:50])


def test_action_box_takes_gymnasiums_path_for_other_boxes():
    """A box that is not bounded on both sides, or a mask, goes to ``Box.sample``."""
    from gymnasium import spaces

    from mppidock.envs.action_box import ActionBox

    half = ActionBox(np.array([0.0, -np.inf]), np.array([1.0, 2.0]), dtype=np.float64)
    ref = spaces.Box(np.array([0.0, -np.inf]), np.array([1.0, 2.0]), dtype=np.float64)
    half.seed(4)
    ref.seed(4)
    assert np.array_equal(np.array([half.sample() for _ in range(200)]),
                          np.array([ref.sample() for _ in range(200)]))
    with pytest.raises(gym.error.Error, match="mask"):
        ActionBox(-1.0, 1.0, (4,), dtype=np.float32).sample(mask=np.ones(4))


def test_environment_action_space_is_the_fast_box():
    from mppidock.envs.action_box import ActionBox

    for env_id in ("mppidock/DockingState-v0", "mppidock/Docking-v0"):
        env = gym.make(env_id)
        assert isinstance(env.action_space, ActionBox)
        env.close()


def test_lidar_sectors_are_numpys_reduceat_minima():
    # the compiled sector minima against np.minimum.reduceat of the clipped ranges: misses,
    # NaN, ranges past the maximum, zeros of either sign and negatives (numpy's path)
    from mppidock.envs.observe import sector_minima

    def numpy_minima(r, mr, sectors):
        r = np.clip(np.where(np.isfinite(r) & (r <= mr), r, mr), 0.0, mr)
        return np.minimum.reduceat(r, (np.arange(sectors) * r.shape[0]) // sectors).astype(
            np.float32)

    rng = np.random.default_rng(2)
    for case in range(400):
        n = int(rng.choice([3600, 360, 37]))
        sectors = int(rng.integers(1, n + 1)) if case % 3 else 36
        r = rng.uniform(0.01, 60.0, n)
        m = rng.random(n)
        r[m < 0.2] = np.inf
        r[(m > 0.2) & (m < 0.25)] = np.nan
        if case % 4 == 0:
            r[(m > 0.25) & (m < 0.27)] = -0.0
            r[(m > 0.27) & (m < 0.3)] = 0.0
        want, got = numpy_minima(r, 50.0, sectors), sector_minima(r, 50.0, sectors)
        assert got.dtype == np.float32 and np.array_equal(got, want)
        assert np.array_equal(np.signbit(got), np.signbit(want))


def test_observation_clips_on_floats_give_np_clips_numbers():
    # _clip_velocity / _clip_pose (Python floats) against the numpy expressions they
    # replaced, on values inside, at and beyond the bounds, -0.0 and NaN
    from mppidock.envs.observe import POSE_BOUND, VELOCITY_BOUND, _clip_pose, _clip_velocity

    rng = np.random.default_rng(4)
    edges = [0.0, -0.0, math.nan, math.inf, -math.inf, VELOCITY_BOUND, -POSE_BOUND,
             POSE_BOUND * 1.5, math.pi, -math.pi - 1e-9, 4.0]
    for _ in range(300):
        v = np.concatenate([rng.normal(0.0, 8.0, 3), rng.choice(edges, 3)])
        rng.shuffle(v)
        state = np.concatenate([rng.normal(size=3), v[:3]])
        want = np.minimum(np.maximum(state[3:6], -VELOCITY_BOUND), VELOCITY_BOUND)
        assert _clip_velocity(state).tobytes() == want.astype(np.float32).tobytes()
        rel = v[3:] * np.array([100.0, 100.0, 1.0])
        pose = np.minimum(np.maximum(rel, -POSE_BOUND), POSE_BOUND)
        pose[2] = min(max(pose[2], -math.pi), math.pi)
        assert _clip_pose(rel).tobytes() == pose.astype(np.float32).tobytes()
