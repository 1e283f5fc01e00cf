"""Gymnasium environments for surface-vessel docking: a thin driver over the docking loop.

:class:`DockingEnv` (``mppidock/Docking-v0``) steps a :class:`~mppidock.sim.loop.DockingLoop`
one control period (``SimConfig.dt``, 0.1 s) per :meth:`~DockingEnv.step` with the agent's
thrust; the loop keeps the simulator, the LiDAR perception, the success monitor (the same
hold rule as ``mppidock run``) and the 10 Hz log. :class:`DockingStateEnv`
(``mppidock/DockingState-v0``) is the same task with the true dock pose in the observation
and no LiDAR at all (nothing is cast). docs/gym.md describes the spaces, the reward, the
episode end and every option.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from mppidock.envs.action_box import ActionBox
from mppidock.envs.observe import _clip_pose, _clip_velocity, sector_minima
from mppidock.envs.options import (
    _WALL_CLOCK_KEYS,
    ACTION_SCALES,
    AGE_BOUND,
    COLLISION_PENALTY,
    DEFAULT_SECTORS,
    EPISODE_OPTIONS,
    MAKE_OPTIONS,
    POSE_BOUND,
    SUCCESS_BONUS,
    VELOCITY_BOUND,
    check_options,
    episode_spec,
    has_display,
)
from mppidock.envs.render import RenderMixin
from mppidock.envs.slots import _NoController, _NoPerception, _one_thread, _TruePerception
from mppidock.errors import ParameterError, ParameterUnavailable
from mppidock.sim.metrics import STATUS_CODE, hypot_pair
from mppidock.world.frames import relative_values


class DockingEnv(RenderMixin, gym.Env):
    """``mppidock/Docking-v0``: dock a fully actuated surface vessel into a U-shaped berth
    seen only through its 2D LiDAR.

    Parameters (keyword arguments of ``gymnasium.make``; docs/gym.md, "Arguments")
    ----------
    render_mode : {"rgb_array", "human"} or None
    config : str or Config
        Built-in preset (``default``, ``paper``), a TOML file, or a ``Config``.
    scenario : {"front", "side", "behind"}
        Start family (default ``front``).
    random_start : bool
        False (default): the scenario's fixed start, as ``mppidock run --scenario``; True:
        the start drawn from the family as ``mppidock eval`` draws it for the seed.
    start, dock : (x, y, yaw), optional
        World start pose (overrides the scenario) and dock pose [m, m, rad].
    current, wind : float or (magnitude, direction or None), optional
        Current speed [m/s] and wind force [N]; a missing direction is drawn from the seed
        as ``mppidock run --current SPEED`` draws it.
    lidar : dict, optional
        ``LidarConfig`` fields to override (noise, range, beams, rate).
    duration : float, optional
        Time limit [s] (default the configuration's, 150 s).
    lidar_sectors : int
        Sectors of the downsampled scan (default 36).
    reward_weights : dict, optional
        ``{term: weight}`` multiplying the docking cost terms in the reward (default 1 for
        every stage term: the configuration's cost).
    success_bonus, collision_penalty : float
        Added / subtracted at the end (default 100 each).
    action_scale : {"unit", "newton"}
        ``unit`` (default): actions in [-1, 1] scaled to the thrust limits; ``newton``: the
        thrust itself [N] in ``[thrust_min, thrust_max]`` (what reproduces ``mppidock run``
        bit for bit: ``f / 6 * 6`` is not always ``f`` in floating point).
    perception : bool
        True (default): the dock estimate of mppidock's LiDAR perception is observed
        (``dock_status``, ``dock_pose``, ``dock_age``). False: no perception runs and the
        observation is the LiDAR sectors, velocities and last command only.
    """

    metadata = {"render_modes": ["rgb_array"] + (["human"] if has_display() else []),
                "render_fps": 10}
    uses_lidar = True

    def __init__(self, render_mode: str | None = None, **kwargs: Any) -> None:
        from mppidock.config import COST_TERM_NAMES, Config, load_config
        from mppidock.control.field import build_field
        from mppidock.control.state_costs import StateCoster
        from mppidock.control.terms import TERMS

        cls = type(self).__name__
        make = {k: kwargs.pop(k) for k in MAKE_OPTIONS if k in kwargs}
        self._defaults = check_options(kwargs, EPISODE_OPTIONS + MAKE_OPTIONS,
                                       f"{cls} (gymnasium.make)")
        if render_mode is not None and render_mode not in ("rgb_array", "human"):
            raise ParameterError("render_mode", "{render_mode} must be 'rgb_array', 'human' or "
                                 "None, got {got!r}", got=render_mode)
        if render_mode == "human" and not has_display():
            raise ParameterUnavailable("render_mode", "{render_mode} 'human' needs a display "
                                       "(no DISPLAY or WAYLAND_DISPLAY); use 'rgb_array'")
        self.render_mode = render_mode
        cfg = make.get("config")
        if cfg is None or isinstance(cfg, str):
            try:
                cfg = load_config(cfg)
            except ValueError as exc:
                raise ParameterError("config", "{config}: {why}", why=str(exc)) from exc
        elif not isinstance(cfg, Config):
            raise ParameterError("config", "{config} must be a preset name, a TOML file or a "
                                 "Config, got {got!r}", got=cfg)
        self.config = cfg
        sectors = make.get("lidar_sectors", DEFAULT_SECTORS)
        if isinstance(sectors, bool) or not isinstance(sectors, (int, np.integer)) \
                or not 1 <= sectors <= cfg.lidar.n_beams:
            raise ParameterError("lidar_sectors", "{lidar_sectors} must be an integer in 1.."
                                 "{n} (the beams), got {got!r}", n=cfg.lidar.n_beams,
                                 got=sectors)
        self.lidar_sectors = int(sectors)
        weights = make.get("reward_weights") or {}
        if not isinstance(weights, dict):
            raise ParameterError("reward_weights", "{reward_weights} must be a dict "
                                 "{{term: weight}}, got {got!r}", got=weights)
        stage = [t.name for t in TERMS if not t.terminal]
        for name, w in weights.items():
            if name not in stage:
                raise ParameterError("reward_weights", "unknown term {name!r} in "
                                     "{reward_weights}; expected one of {expected}",
                                     name=name, expected=", ".join(stage))
            if isinstance(w, bool) or not isinstance(w, (int, float)) or not math.isfinite(w):
                raise ParameterError("reward_weights", "{reward_weights}[{name!r}] must be a "
                                     "finite number, got {got!r}", name=name, got=w)
        # A term weighted 0 (here or in the configuration) is skipped by the evaluator.
        self.reward_weights = np.array([float(weights.get(n, 1.0)) if n in stage else 0.0
                                        for n in COST_TERM_NAMES])
        self._shaped = bool(np.any(self.reward_weights != 0.0))
        off = tuple(n for n, w in zip(COST_TERM_NAMES, self.reward_weights, strict=True)
                    if w == 0.0)
        self._reward_cost = dataclasses.replace(cfg.cost, disabled_terms=tuple(
            dict.fromkeys(cfg.cost.disabled_terms + off)))
        # The kernel's own stage costs, compiled (control/state_costs.py; the numpy
        # evaluator's numbers to 1e-9, ~100x faster on one state).
        self._reward_terms = StateCoster(self._reward_cost, cfg.dock, cfg.vessel,
                                         build_field(cfg.dock, cfg.cost))
        self._term_names = COST_TERM_NAMES
        for name in ("success_bonus", "collision_penalty"):
            v = make.get(name, SUCCESS_BONUS if name == "success_bonus" else COLLISION_PENALTY)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ParameterError(name, "{" + name + "} must be a finite number, got "
                                     "{got!r}", got=v)
            setattr(self, name, float(v))
        perceive = make.get("perception", True)
        if not isinstance(perceive, (bool, np.bool_)):
            raise ParameterError("perception", "{perception} must be True or False, got "
                                 "{got!r}", got=perceive)
        self.perception = bool(perceive)
        self.dt = cfg.sim.dt
        v = cfg.vessel
        self._mid = (v.thrust_max + v.thrust_min) / 2.0  # N
        self._half = (v.thrust_max - v.thrust_min) / 2.0  # N
        scale = make.get("action_scale", "unit")
        if scale not in ACTION_SCALES:
            raise ParameterError("action_scale", "{action_scale} must be one of {expected}, "
                                 "got {got!r}", expected=", ".join(ACTION_SCALES), got=scale)
        self.action_scale = scale
        if scale == "unit":
            self._low, self._high = -1.0, 1.0
        else:
            self._low, self._high = float(v.thrust_min), float(v.thrust_max)
        self.action_space = ActionBox(self._low, self._high, (4,), dtype=np.float32)
        self.observation_space = self._make_observation_space()
        self.loop = None
        self._no_limit = None  # reset's thread-limit check: a reusable no-op context
        self._loop_key = None
        self._episode = 0
        self._seed: int | None = None
        self._renderer = None
        self._window = None

    # ----------------------------------------------------------------- spaces
    def _make_observation_space(self) -> spaces.Dict:
        full = self._full_observation_space()
        if self.perception:
            return full
        return spaces.Dict({k: v for k, v in full.items() if not k.startswith("dock_")})

    def _full_observation_space(self) -> spaces.Dict:
        vb = np.full(3, VELOCITY_BOUND, np.float32)
        pb = np.array([POSE_BOUND, POSE_BOUND, math.pi], np.float32)
        return spaces.Dict({
            "velocity": spaces.Box(-vb, vb, dtype=np.float32),
            "dock_status": spaces.Discrete(3),
            "dock_pose": spaces.Box(-pb, pb, dtype=np.float32),
            "dock_age": spaces.Box(0.0, AGE_BOUND, (1,), dtype=np.float32),
            "last_command": spaces.Box(-1.0, 1.0, (4,), dtype=np.float32),
            "lidar": spaces.Box(0.0, self._max_range_bound(), (self.lidar_sectors,),
                                dtype=np.float32),
        })

    def _max_range_bound(self) -> float:
        return float(self.config.lidar.max_range)

    # ----------------------------------------------------------------- episode set-up
    def _episode_spec(self, seed: int, opts: dict):
        return episode_spec(self.config, seed, opts, self._max_range_bound())

    def _build_loop(self, spec):
        from mppidock.sim.loop import DockingLoop

        perception = None
        if not self.uses_lidar:
            perception = _TruePerception(spec.dock, spec.config.dock.entry_offset)
        elif not self.perception:
            perception = _NoPerception()
        return DockingLoop(spec, controller=_NoController(), perception=perception,
                           warm_up=None, scans=self.uses_lidar)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start an episode. ``seed`` is the episode seed of ``mppidock run --seed``
        (without one, the next seed is drawn from the environment's generator);
        ``options`` override the make-time options for this episode (docs/gym.md)."""
        from mppidock.sim.seeding import check_seed

        super().reset(seed=seed)
        opts = dict(self._defaults)
        opts.update(check_options(options, EPISODE_OPTIONS, "reset(options=...)"))
        if seed is None:
            seed = int(self.np_random.integers(0, 2**31 - 1))
        else:
            try:
                seed = check_seed(seed)
            except ValueError as exc:
                raise ParameterError("seed", "{seed}: {why}", why=str(exc)) from exc
        spec = self._episode_spec(seed, opts)
        key = (spec.config, spec.dock, spec.disturbance, spec.obstacles)
        if self.loop is None or key != self._loop_key:
            if self.loop is not None:
                self.loop.close()
                self.loop = None
            self.loop = self._build_loop(spec)
            self._loop_key = key
            self._close_renderer()
        else:
            self.loop.spec = spec  # start, seed, scenario and time limit: reset applies them
        try:
            obs = self.loop.reset(start=spec.start, seed=seed)
        except ValueError as exc:
            raise ParameterError("start", "{start}: {why}", why=str(exc)) from exc
        self._seed = seed
        self._episode += 1
        self._command = np.zeros(4)  # N, the last command applied
        self._action = np.zeros(4)  # the last (clipped) action
        self._clipped_total = 0
        self._path = 0.0
        self._max_speed = float(np.hypot(obs.state[3], obs.state[4]))
        self._min_clear = float(obs.clearance)
        self._sectors = None
        self._sector_stamp = None
        threads = _one_thread(self.uses_lidar and self.perception)
        # No limit needed at the episode's start (one thread each already, or no
        # perception): none asked on its steps (each ask is a round of library calls)
        self._no_limit = threads if isinstance(threads, contextlib.nullcontext) else None
        with threads:
            self.loop.perceive()
        if self.loop.outcome == "error":
            raise RuntimeError(f"the docking loop failed: {self.loop.error}")
        self._last_obs = obs
        info = self._info(obs, {}, 0)
        return self._observation(obs), info

    # ----------------------------------------------------------------- step
    def step(self, action):
        """Apply ``action`` (4 numbers in [-1, 1], scaled to the thrust limits; with
        ``action_scale="newton"`` the thrust [N]) for one control period. Values outside the
        box are clipped (counted in ``info``); NaN raises ``ValueError``."""
        loop = self.loop
        if loop is None:
            raise RuntimeError("call reset() before step()")
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != (4,):
            raise ParameterError("action", "{action} must be 4 numbers (the action space "
                                 "{space}), got shape {got}", space=self.action_space,
                                 got=np.shape(action))
        values = a.tolist()
        if any(map(math.isnan, values)):
            raise ParameterError("action", "{action} contains NaN: {got}", got=values)
        # On Python floats: the numbers of np.minimum / np.maximum and of the scalar-array
        # products and sums (no NaN here), without six small numpy calls per step
        lo, hi, mid, half = self._low, self._high, self._mid, self._half
        clipped = [min(max(v, lo), hi) for v in values]
        n_clipped = sum(c != v for c, v in zip(clipped, values, strict=True))
        self._clipped_total += n_clipped
        if self.action_scale == "unit":
            thrust = np.array([mid + half * c for c in clipped])
            unit = np.array(clipped)
        else:
            thrust = np.array(clipped)
            unit = np.array([(c - mid) / half for c in clipped])
        prev_state = self._last_obs.state
        threads = self._no_limit
        if threads is None:
            threads = _one_thread(self.uses_lidar and self.perception)
        with threads:
            res = loop.step(thrust)
            if not loop.done:
                loop.perceive()  # the next tick's estimate, for the observation
        if loop.outcome == "error":
            raise RuntimeError(f"the docking loop failed: {loop.error}")
        obs = res.observation if res.observation is not None else self._last_obs
        x, y, _, u, v, _ = obs.state.tolist()
        moved, speed = hypot_pair(x - float(prev_state[0]), y - float(prev_state[1]), u, v)
        if res.observation is not None:
            self._path += moved
        self._max_speed = max(self._max_speed, speed)
        self._min_clear = min(self._min_clear, float(obs.clearance))
        if self._shaped:
            terms = self._reward_terms(obs.state[None, :], loop.dock_pose,
                                thrust=thrust[None, :], prev_thrust=self._command[None, :])[0]
            contrib = -self.dt * self.reward_weights * terms
        else:  # every weight 0: the sparse reward (bonus and penalty only)
            contrib = np.zeros(len(self._term_names))
        reward = float(np.add.reduce(contrib))  # contrib.sum(): the same reduction
        outcome = loop.outcome
        if outcome == "docked":
            reward += self.success_bonus
        elif outcome == "collided":
            reward -= self.collision_penalty
        self._command = thrust
        self._action = unit
        self._last_obs = obs
        info = self._info(obs, dict(zip(self._term_names, contrib.tolist(), strict=True)),
                          n_clipped)
        terminated = outcome in ("docked", "collided")
        truncated = outcome == "timeout"
        if self.render_mode == "human":
            self.render()
        return self._observation(obs), reward, terminated, truncated, info

    # ----------------------------------------------------------------- observation, info
    def _dock_part(self, obs) -> dict:
        est = self.loop.estimate
        status = STATUS_CODE[est.status]
        if status:
            # est.pose's numbers as Python floats (relative_values, _clip_pose: relative's
            # and np.clip's numbers without a dozen small numpy calls per step)
            cx, cy = np.asarray(est.center, dtype=float)[:2].tolist()
            theta = float(est.theta)
            if not (math.isfinite(cx) and math.isfinite(cy) and math.isfinite(theta)):
                status = 0  # defensive: a detected dock without a finite pose reads as none
        if status:
            x, y, psi = obs.state[:3].tolist()
            pose = _clip_pose(relative_values(x, y, psi, cx, cy, theta))
            age = min(max(obs.t - est.stamp, 0.0), AGE_BOUND)
        else:
            pose, age = np.zeros(3, np.float32), 0.0
        return {"dock_status": np.int64(status), "dock_pose": pose,
                "dock_age": np.array([age], dtype=np.float32)}

    def _lidar_sectors(self) -> np.ndarray:
        scan = self.loop.last_scan
        if self._sectors is None or scan.stamp != self._sector_stamp:
            self._sectors = sector_minima(scan.ranges, scan.max_range, self.lidar_sectors)
            self._sector_stamp = scan.stamp
        return self._sectors.copy()

    def _observation(self, obs) -> dict:
        vel = _clip_velocity(obs.state)
        out = {"velocity": vel, **(self._dock_part(obs) if self.perception else {}),
               "last_command": self._action.astype(np.float32)}
        if self.uses_lidar:
            out["lidar"] = self._lidar_sectors()
        return out

    def _info(self, obs, reward_terms: dict, n_clipped: int) -> dict:
        loop = self.loop
        est = loop.estimate
        est_pose = est.pose
        seen = est.status != "none" and all(map(math.isfinite, est_pose.tolist()))
        e = loop.errors(obs)
        d = loop.spec.disturbance
        info = {
            "t": float(obs.t), "tick": int(loop.index), "seed": int(self._seed),
            "state": obs.state.copy(),  # true world [x, y, psi, u, v, r]
            "dock_true": np.array(loop.dock_pose, dtype=float),  # a copy
            "estimate_status": est.status if seen else "none",
            "dock_estimate": est_pose if seen else np.zeros(3),  # est.pose: a new float array
            "current": [d.current_speed, d.current_dir], "wind": [d.wind_force, d.wind_dir],
            "position_error_m": e[0], "heading_error_deg": e[1], "speed_mps": e[2],
            "yaw_rate_radps": e[3], "clearance_m": float(obs.clearance),
            "min_clearance_m": self._min_clear, "max_speed_mps": self._max_speed,
            "path_length_m": self._path, "holding_s": loop.monitor.holding * self.dt,
            "reward_terms": reward_terms, "clipped": n_clipped,
            "clipped_total": self._clipped_total, "outcome": loop.outcome,
        }
        if loop.done:
            m = loop.metrics().to_dict()
            info["metrics"] = {k: v for k, v in m.items() if k not in _WALL_CLOCK_KEYS}
        return info

    # --------------------------------------------- closing (rendering: envs/render.py)
    def close(self) -> None:
        self._close_renderer()
        if self._window is not None:
            import matplotlib.pyplot as plt

            plt.close(self._window[0])
            self._window = None
        if self.loop is not None:
            self.loop.close()
            self.loop = None


class DockingStateEnv(DockingEnv):
    """``mppidock/DockingState-v0``: :class:`DockingEnv` with the true dock pose in the
    observation instead of the perceived one, and no LiDAR (nothing is cast, no perception
    runs): for quick RL experiments. Same options, without ``lidar`` / ``lidar_sectors``."""

    uses_lidar = False

    def _make_observation_space(self) -> spaces.Dict:
        full = self._full_observation_space()
        return spaces.Dict({k: full[k] for k in ("velocity", "dock_pose", "last_command")})

    def _observation(self, obs) -> dict:
        x, y, psi = obs.state[:3].tolist()
        dx, dy, dyaw = np.asarray(self.loop.dock_pose, dtype=float)[:3].tolist()
        return {"velocity": _clip_velocity(obs.state),
                "dock_pose": _clip_pose(relative_values(x, y, psi, dx, dy, dyaw)),
                "last_command": self._action.astype(np.float32)}
