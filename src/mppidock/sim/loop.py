"""The docking loop every driver shares: one tick sense -> perceive -> control -> act.

:class:`DockingLoop` owns the simulator, the perception, the controller, the success
monitor, the termination rules and the 10 Hz log; a driver decides only when to call it and
what to do with what it returns. :func:`~mppidock.sim.episode.run_episode` is one such
driver; an agent (a Gymnasium environment) supplies the thrust itself; a procedure changes
the target and the controller between phases and reads :attr:`DockingLoop.monitor`::

    with DockingLoop(spec) as loop:    # builds Simulator, DockPerception, MPPIController
        obs = loop.reset()             # Observation at t = 0 (warms the controller up once)
        while not loop.done:
            estimate = loop.perceive() # optional: what the agent may look at first
            tick = loop.step()         # or loop.step(thrust) or loop.step(target=pose)
        metrics, log = loop.metrics(), loop.log()

One tick ``k`` (time ``k dt``): perceive the current observation (once), get the thrust
(from the controller, or the caller's), log the row, call the observers, judge the logged
state (:class:`~mppidock.sim.metrics.SuccessMonitor`), and unless that ended the episode
step the plant. A collision logs the state it happened in as one more row and ends the
episode. An exception inside a tick ends it with outcome ``error``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import numpy as np

from mppidock.sim.metrics import (
    LOG_COLUMNS,
    DockErrors,
    EpisodeMetrics,
    LoopTiming,
    SuccessMonitor,
    dock_errors,
    dock_errors_values,
    log_row,
)
from mppidock.sim.spec import EpisodeSpec, check_spec
from mppidock.sim.ticks import LogTable, Observer, Tick, TickResult
from mppidock.sim.warmup import PROCESS_WARM_UP, WarmUp

if TYPE_CHECKING:
    from mppidock.perception import DockEstimate
    from mppidock.sensors.lidar import Scan
    from mppidock.sim.simulator import Observation

__all__ = ["DockingLoop", "LogTable", "SuccessMonitor", "Tick", "TickResult"]


class DockingLoop:
    """One docking episode, stepped one control period at a time.

    Parameters
    ----------
    spec : EpisodeSpec
        What to run.
    controller : object, optional
        ``command(state (6,), target) -> (4,)`` with an attribute ``last`` (an
        ``MPPIStep`` or ``None``); default an ``MPPIController`` on the spec's MPPI stream.
        A given controller keeps its own generator. Replaceable between ticks
        (:attr:`controller`).
    perception : object, optional
        ``update(scan) -> DockEstimate``, ``predict(t) -> DockEstimate``, ``reset()``;
        default ``DockPerception(config.dock, config.perception)``.
    rollouts_kept : int
        Rollouts the default controller keeps in ``last`` (for plotting; 0: none).
    backend_options : dict, optional
        Passed to the simulator's backend (``{"gui": True}`` for the PyBullet GUI).
    observers : sequence of callable, optional
        ``observer(tick)`` after each tick's row is logged, before the plant steps; one
        that raises ends the episode as ``error``. :attr:`observers` is a plain list.
    warm_up : WarmUp or None
        Compiles the controller on :meth:`reset`, outside the loop's timing (default the
        process-wide :data:`~mppidock.sim.warmup.PROCESS_WARM_UP`); ``None`` skips it (the
        first controller call then compiles, inside the first tick).
    notice : callable, optional
        ``notice(message)`` for one-time messages: the compile notice, said here when
        ``warm_up`` will have to compile (:meth:`WarmUp.announce`); default silent.
    scans : bool
        The simulator takes LiDAR sweeps (default). ``False`` casts nothing: every tick
        then asks ``perception.predict`` (for a driver whose perception does not read
        scans, e.g. the state-only Gymnasium environment).

    Raises
    ------
    ValueError
        On a bad spec (poses, seed, duration, hold-after, backend); a start overlapping a
        wall is reported by :meth:`reset`.
    """

    def __init__(self, spec: EpisodeSpec, *, controller=None, perception=None,
                 rollouts_kept: int = 0, backend_options: dict | None = None,
                 observers: Sequence[Observer] = (), warm_up: WarmUp | None = PROCESS_WARM_UP,
                 notice: Callable[[str], None] | None = None, scans: bool = True) -> None:
        from mppidock.sim.parts import build_parts
        from mppidock.sim.seeding import episode_streams

        check_spec(spec)
        if warm_up is not None and notice is not None:
            # before the simulator's and controller's kernels load
            warm_up.announce(notice, spec.config.mppi.precision)
        self.spec = spec
        cfg = self.config = spec.config
        self.dock_pose: np.ndarray = spec.dock_config().pose  # (3,) true dock, criteria only
        self._dock_xyz = tuple(np.asarray(self.dock_pose, dtype=float)[:3].tolist())
        parts = build_parts(spec, episode_streams(spec.seed), controller=controller,
                            perception=perception, rollouts_kept=rollouts_kept,
                            backend_options=backend_options, scans=scans)
        self.world, self.sim, self.onboard = parts.world, parts.sim, parts.onboard
        self._obstacle_checker = parts.obstacle_checker  # hull to obstacles only (a metric)
        self._built_controller = parts.built_controller  # the default one, built here
        self.perception = parts.perception
        self.controller = parts.controller
        self.observers: list[Observer] = list(observers)
        self.warm_up = warm_up
        self.monitor = SuccessMonitor(cfg.sim.dt, cfg.sim.hold_s, spec.hold_after)
        # The next tick's input (after a tick that ended without acting: the one it logged).
        self.observation: Observation | None = None
        self.estimate: DockEstimate | None = None  # the latest perceived estimate
        self.last_scan: Scan | None = None  # the latest scan perceived
        self._resets = 0
        self._closed = False
        self._clear()

    def _clear(self) -> None:
        self._rows = LogTable(len(LOG_COLUMNS))
        self._index = 0
        self._perceived = False
        self._outcome: str | None = None
        self._error: str | None = None
        self._collided = False
        self._t0: float | None = None
        self._wall = 0.0
        self._t_perc = self._t_ctrl = self._t_sim = 0.0
        self._n_scans = 0
        self._min_obstacle = float("inf")
        self._errors_of = None  # (observation, its DockErrors): errors()'s last answer

    @property
    def done(self) -> bool:
        """The episode is over (also False before the first :meth:`reset`)."""
        return self._outcome is not None

    @property
    def outcome(self) -> str | None:
        """``docked``, ``collided``, ``timeout`` or ``error`` once done, else ``None``."""
        return self._outcome

    @property
    def error(self) -> str | None:
        """``"ExceptionType: message"`` of a tick that raised, else ``None``."""
        return self._error

    @property
    def index(self) -> int:
        """Number of the next tick (plant steps taken so far)."""
        return self._index

    @property
    def max_ticks(self) -> int:
        """Tick index at which the time limit ends an episode that has not docked."""
        return int(round(self.spec.time_limit / self.config.sim.dt))

    def reset(self, *, start=None, seed: int | None = None) -> Observation:
        """Start the episode: place the vessel, take the first scan, warm up (once).

        Parameters
        ----------
        start : (3,) array_like, optional
            New world start pose ``(x, y, psi)``; replaces ``spec.start``.
        seed : int, optional
            New episode seed; replaces ``spec.seed``.

        Returns
        -------
        Observation
            The state and first scan at ``t = 0``.

        Notes
        -----
        Each reset re-spawns the LiDAR stream (and the default controller's sampling stream)
        from ``spec.seed`` and resets perception, controller and monitor: an episode depends
        only on its spec.

        Raises
        ------
        ValueError
            A bad start or seed, or a start whose hull overlaps a wall.
        """
        import dataclasses

        from mppidock.sim.seeding import episode_streams

        if self._closed:
            raise RuntimeError("the loop is closed")
        changes = {}
        if start is not None:
            changes["start"] = tuple(float(v) for v in np.asarray(start, float).reshape(-1))
        if seed is not None:
            changes["seed"] = seed
        if changes:
            spec = dataclasses.replace(self.spec, **changes)
            check_spec(spec)
            self.spec = spec
        if self._resets or seed is not None:
            streams = episode_streams(self.spec.seed)
            self.sim.rng = streams.lidar
            if self._built_controller is not None:
                self._built_controller.rng = streams.mppi
            if self.onboard is not None:
                self.onboard.respawn(streams)
        self._clear()
        obs = self.sim.reset(self.spec.start)  # raises ValueError on a start in a wall
        self._resets += 1
        self._track_obstacles(obs.state)
        self.observation, self.estimate, self.last_scan = obs, None, obs.scan
        self.perception.reset()
        self.controller.reset()
        self.monitor.reset()
        if self.onboard is not None:
            self.onboard.reset(obs, self.controller)
        if self.warm_up is not None:
            self.warm_up(self.config, obs)
        return obs

    def _track_obstacles(self, state: np.ndarray) -> None:
        if self._obstacle_checker is not None:
            self._min_obstacle = min(self._min_obstacle,
                                     self._obstacle_checker.clearance(state[:3]))

    def errors(self, obs: Observation | None = None) -> DockErrors:
        """:func:`~mppidock.sim.metrics.dock_errors` of ``obs`` (default the current
        observation) against the true dock: for the success criteria and metrics only.
        Remembered for the last observation asked (a driver and the next tick share it)."""
        obs = self.observation if obs is None else obs
        if self._errors_of is None or self._errors_of[0] is not obs:
            state = obs.state
            if type(state) is np.ndarray and state.shape == (6,) and state.dtype == float:
                # dock_errors' numbers with the dock's floats taken once
                self._errors_of = (obs, dock_errors_values(*state.tolist(), *self._dock_xyz))
            else:
                self._errors_of = (obs, dock_errors(state, self.dock_pose))
        return self._errors_of[1]

    def _check_running(self) -> None:
        if self.observation is None:
            raise RuntimeError("call reset() before stepping the loop")
        if self._outcome is not None:
            raise RuntimeError(f"the episode is over (outcome {self._outcome}); call reset() "
                               "for a new one")

    def _perceive(self) -> DockEstimate:
        if self._perceived:
            return self.estimate
        clock = time.perf_counter
        if self._t0 is None:
            self._t0 = clock()
        ta = clock()
        obs = self.observation
        onboard = self.onboard
        scan = obs.scan if onboard is None else onboard.scan(obs)
        if scan is not None:
            self.last_scan = scan
            estimate = self.perception.update(scan)
            self._n_scans += 1
            if onboard is not None:
                onboard.perceived(scan, estimate, self.perception)
            # The controller's obstacle map sees the scan and what perception made of it
            # (never the world's obstacle list).
            observe = getattr(self.controller, "observe", None)
            if observe is not None:
                observe(scan, estimate)
        else:
            estimate = self.perception.predict(obs.t)
        self._t_perc += clock() - ta
        self.estimate, self._perceived = estimate, True
        return estimate

    def perceive(self) -> DockEstimate | None:
        """The dock estimate of the current observation (perceived once per tick;
        :meth:`step` does it when not done yet).

        Returns
        -------
        DockEstimate or None
            ``None`` when perception raised: the episode then ended as ``error``.
        """
        self._check_running()
        try:
            return self._perceive()
        except Exception as exc:  # noqa: BLE001 - recorded as the episode's outcome
            self._finish("error", exc)
            return None

    def step(self, thrust=None, *, target=None) -> TickResult:
        """Run one tick.

        Parameters
        ----------
        thrust : (4,) array_like, optional
            Thrust command [N] to apply (an agent's); ``None`` asks the controller.
        target : DockEstimate or (3,) array_like, optional
            What the controller steers to this tick (a procedure's goal); default the
            perceived dock (the true dock with ``spec.oracle_dock``). Only without
            ``thrust``.

        Returns
        -------
        TickResult

        Raises
        ------
        ValueError
            A thrust that is not 4 finite numbers, both ``thrust`` and ``target``, or a
            ``target`` with an unknown status or a non-finite pose
            (:func:`~mppidock.control.mppi.dock_pose`); raised before the tick runs. (A
            perceived estimate that is not finite ends the episode as ``error``.)
        TypeError
            A ``target`` that is neither a DockEstimate nor a pose.
        RuntimeError
            Before :meth:`reset` or after the episode ended.
        """
        self._check_running()
        cmd = None
        if thrust is not None:
            if target is not None:
                raise ValueError("target steers the controller; give thrust or target, "
                                 "not both")
            cmd = np.array(thrust, dtype=float).reshape(-1)
            if cmd.shape != (4,) or not all(map(math.isfinite, cmd.tolist())):
                raise ValueError(f"thrust must be 4 finite numbers [N], got {cmd.tolist()}")
        if target is not None:
            from mppidock.control.mppi import dock_pose

            dock_pose(target)  # the caller's target, checked before the tick
        tick = None
        try:
            estimate = self._perceive()
            obs = self.observation
            onboard = self.onboard
            seen = obs.state if onboard is None else onboard.state(obs)
            mppi = None
            if cmd is None:
                tb = time.perf_counter()
                if target is None:
                    target = self.dock_pose if self.spec.oracle_dock else estimate
                cmd = self.controller.command(seen, target)
                if onboard is not None:
                    cmd = onboard.command(obs.t, seen, cmd, self.controller)
                self._t_ctrl += time.perf_counter() - tb
                mppi = getattr(self.controller, "last", None)
            e = self.errors(obs)
            phase = getattr(self.controller, "phase", None) if thrust is None else None
            self._rows.append(log_row(obs, cmd, estimate, e, mppi, phase))
            tick = Tick(self._index, obs.t, obs.state, cmd, estimate, mppi, e, self.last_scan)
            for observer in self.observers:
                observer(tick)
            # an abort declared is the end of the approach: the success hold is not counted
            # while its brake runs (docs/faults.md, "Abort")
            aborting = onboard is not None and onboard.abort_at is not None
            if not aborting and self.monitor.update(self._index, obs.t, e):
                return self._finish("docked", tick=tick)
            if self._index >= self.max_ticks and not self.monitor.docked:
                return self._finish("timeout", tick=tick)
            tc = time.perf_counter()
            new = self.sim.step(cmd if onboard is None else onboard.plant_command(cmd, obs.t))
            self._t_sim += time.perf_counter() - tc
            self._index += 1
            aborted = onboard is not None and onboard.stepped(self._index, new.t, seen, cmd,
                                                               new, self.controller)
            self._track_obstacles(new.state)
            self.observation, self._perceived = new, False
            if new.collided:
                self._collided = True
                self._rows.append(log_row(new, cmd, estimate, self.errors(new)))
                self.monitor.collided()
                return self._finish("docked" if self.monitor.docked else "collided",
                                    tick=tick, observation=new)
            if aborted:
                return self._finish("aborted", tick=tick, observation=new)
            return TickResult(tick, new, False, None)
        except Exception as exc:  # noqa: BLE001 - recorded as the episode's outcome
            return self._finish("error", exc, tick=tick)

    def interrupt(self) -> None:
        """End a running episode now with outcome ``interrupted`` (the driver was stopped:
        Ctrl-C); its log and metrics are what was simulated until then. No-op once done."""
        if self.observation is not None and self._outcome is None:
            self._finish("interrupted")

    def _finish(self, outcome: str, exc: Exception | None = None, *, tick=None,
                observation=None) -> TickResult:
        self._outcome = outcome
        if exc is not None:
            self._error = f"{type(exc).__name__}: {exc}"
        self._wall = time.perf_counter() - self._t0 if self._t0 is not None else 0.0
        return TickResult(tick, observation, True, outcome)

    def _table(self) -> np.ndarray:
        return self._rows.table()

    def log(self) -> dict[str, np.ndarray]:
        """The log so far: ``{column: (n,) array}`` for every column of
        :data:`~mppidock.sim.metrics.LOG_COLUMNS` (``n`` may be 0)."""
        table = self._table()
        return {name: table[:, i] for i, name in enumerate(LOG_COLUMNS)}

    def metrics(self) -> EpisodeMetrics:
        """The finished episode's metrics (``startup_s`` left ``None``).

        Raises
        ------
        RuntimeError
            While the episode is still running.
        """
        if self._outcome is None:
            raise RuntimeError("the episode is still running (or was never reset)")
        table = self._table()
        steps = max(1, table.shape[0])
        timing = LoopTiming(perception_per_scan=1000 * self._t_perc / max(1, self._n_scans),
                            control_per_step=1000 * self._t_ctrl / steps,
                            plant_lidar_per_step=1000 * self._t_sim / steps)
        min_obstacle = (self._min_obstacle if self._obstacle_checker is not None
                        and np.isfinite(self._min_obstacle) else None)
        m = EpisodeMetrics.from_log(table, self.spec, self.monitor, outcome=self._outcome,
                                    collided=self._collided, error=self._error,
                                    wall_time_s=self._wall, timing_ms=timing,
                                    min_obstacle_clearance_m=min_obstacle)
        if self.onboard is not None:
            import dataclasses

            m = dataclasses.replace(m, navigation=self.onboard.navigation_summary(),
                                    faults=self.onboard.faults_summary())
        return m

    def close(self) -> None:
        """Release the simulator's backend (idempotent)."""
        if not self._closed:
            self._closed = True
            self.sim.close()

    def __enter__(self) -> DockingLoop:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
