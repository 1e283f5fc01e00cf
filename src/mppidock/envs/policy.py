"""The MPPI baseline as a policy of the Gymnasium environments."""

from __future__ import annotations

import numpy as np


class MPPIPolicy:
    """``policy(observation, info) -> action``: mppidock's MPPI controller driving
    ``mppidock/Docking-v0`` (or ``DockingState-v0``).

    It reads what the controller reads in ``mppidock run``: the vessel's own state
    (``info["state"]``, world frame: the controller's disturbance observer works in the world
    frame) and the dock estimate the environment's perception gives (``info["dock_estimate"]``
    and ``info["estimate_status"]``, the same as the observation's ``dock_*`` entries in the
    world frame), never the true dock in ``Docking-v0``; each new LiDAR sweep of the
    environment (its loop's ``last_scan``, with the perception's estimate of it) goes into the
    controller's obstacle map, as in ``mppidock run`` (never the world's obstacle list). At
    each new episode (``info["tick"]`` 0, or a new seed) it restarts the controller on the
    episode's MPPI sampling stream (``episode_streams(info["seed"]).mppi``), so that with
    ``reset(seed=s)`` the environment runs the episode ``mppidock run --seed s`` runs
    (docs/gym.md, "Baseline").

    Parameters
    ----------
    env : gymnasium.Env
        The environment (wrappers allowed); its configuration sets the controller's.
    """

    def __init__(self, env) -> None:
        from mppidock.control.mppi import MPPIController

        base = env.unwrapped
        cfg = base.config
        self._mid, self._half = base._mid, base._half
        self._newton = base.action_scale == "newton"
        self.controller = MPPIController(cfg.vessel, cfg.mppi, cfg.cost, cfg.dock,
                                         np.random.default_rng(0), avoid=cfg.avoid)
        self._last: tuple[int, int] | None = None  # (tick, seed) of the last call
        self._base = base
        self._seen = None  # the last LiDAR sweep given to the controller's obstacle map

    def reset(self, seed: int) -> None:
        """Restart the controller for an episode of seed ``seed``."""
        from mppidock.sim.seeding import episode_streams

        self.controller.rng = episode_streams(seed).mppi
        self.controller.reset()  # its obstacle map and search too
        self._seen = None

    def __call__(self, observation, info: dict) -> np.ndarray:
        """The action ``(4,)`` (float64) for this tick (call it once per step): in [-1, 1],
        or the thrust [N] when the environment has ``action_scale="newton"``."""
        tick, seed = info["tick"], info["seed"]
        if tick == 0 or self._last is None or tick < self._last[0] or seed != self._last[1]:
            self.reset(seed)  # a new episode
        self._last = (tick, seed)
        loop = self._base.loop
        scan = loop.last_scan if loop is not None else None
        if scan is not None and scan is not self._seen:  # a new sweep: map its obstacles
            self.controller.observe(scan, loop.estimate)
            self._seen = scan
        target = info["dock_estimate"] if info["estimate_status"] != "none" else None
        thrust = self.controller.command(info["state"], target)  # N, within the limits
        if self._newton:
            return thrust
        return np.clip((thrust - self._mid) / self._half, -1.0, 1.0)
