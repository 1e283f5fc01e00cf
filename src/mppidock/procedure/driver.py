"""Runs the procedure's tasks (:mod:`mppidock.procedure.tasks`) over one docking loop.

One :class:`~mppidock.sim.loop.DockingLoop` simulates a whole procedure (one task, or a
mission's phases one after the other), so the vessel's state carries over from phase to
phase. :class:`ProcedureRun` builds it from a dock database:

* the world holds every berth of the database: the berth of the first docking task is the
  loop's berth (at its true pose), every other berth is three wall boxes among the
  obstacles (its walls as LiDAR and collision see them);
* the controller is a :class:`~mppidock.procedure.controller.ProcedureController` and the
  perception a :class:`~mppidock.perception.DockPerception` with the berth asked for's
  width and depth and its database pose as the prior; both are replaced when a docking
  task asks for another berth;
* each tick the task decides the goal from the vessel's state and the perceived berth;
  :meth:`ProcedureRun.run_task` steps the loop until the task ends, the loop ends
  (collision, error) or the time limit passes.

The loop's own success monitor watches the loop's berth; its end (a completed hold) is put
off with ``hold_after`` so that the tasks decide when a procedure ends. Ground truth (the
true berth poses) is read only for the metrics (:func:`docking_truth`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from mppidock.procedure import codes
from mppidock.procedure.tasks import DockingTask, Task

# The loop's success monitor keeps watching this long after the loop's berth was held
# (bounds.MAX_DURATION_S, one day): the tasks end the procedure, never the monitor.
HOLD_AFTER_S = 86_400.0


@dataclass(frozen=True)
class Perturbation:
    """A fault injected into the first approach (docs/procedure.md, "Retry experiment").

    ``kind`` ``"jump"``: the dock estimate is shifted by ``magnitude`` m sideways (across
    the berth axis) for ``duration`` s; ``"dropout"``: the four thrusters give no thrust for
    ``duration`` s. Either starts the first time the vessel comes within ``at_m`` m of the
    true berth center while a docking task is in ``approach``, and only once.
    """

    kind: str = "jump"
    magnitude: float = 1.0  # m
    duration: float = 3.0  # s
    at_m: float = 3.0  # m

    def __post_init__(self) -> None:
        if self.kind not in ("jump", "dropout"):
            raise ValueError(f"perturbation kind must be 'jump' or 'dropout', got {self.kind!r}")
        for name in ("magnitude", "duration", "at_m"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"perturbation {name} must be a finite number >= 0, got {v!r}")


class _ShiftedPerception:
    """A perception whose estimates are shifted while :attr:`offset` is set."""

    def __init__(self, inner) -> None:
        self.inner = inner
        self.offset: np.ndarray | None = None

    def _shift(self, est):
        if self.offset is None or est.status == "none":
            return est
        o = self.offset
        walls = est.walls.copy()
        if len(walls):
            walls[:, [0, 2]] += o[0]
            walls[:, [1, 3]] += o[1]
        return dataclasses.replace(est, center=est.center + o, entry=est.entry + o,
                                   walls=walls)

    def update(self, scan):
        return self._shift(self.inner.update(scan))

    def predict(self, t):
        return self._shift(self.inner.predict(t))

    def reset(self):
        self.inner.reset()


def berth_perception(config, berth, params):
    """The :class:`~mppidock.perception.DockPerception` of ``berth``: its width and depth,
    its database pose as the prior with ``params``' sigmas."""
    from mppidock.perception import DockPerception

    return DockPerception(berth.dock_config(config.dock), config.perception, prior=berth.pose,
                          prior_sigma=(params.prior_sigma_m, math.radians(params.prior_sigma_deg)))


def procedure_spec(config, database, first_id: str, start, *, seed: int = 0,
                   true_pose=None, disturbance=None, duration: float = 600.0,
                   obstacles: tuple = (), scenario: str = "procedure"):
    """The :class:`~mppidock.sim.spec.EpisodeSpec` of a procedure whose first (or only)
    docking berth is ``first_id``: the loop's berth at ``true_pose`` (default its database
    pose) with its width and depth, the other berths' walls and ``obstacles`` around it."""
    from mppidock.config import Disturbance
    from mppidock.sim.spec import EpisodeSpec

    berth = database.get(first_id)
    cfg = dataclasses.replace(config, dock=berth.dock_config(config.dock))
    dock = tuple(float(v) for v in (berth.pose if true_pose is None else true_pose))
    walls = database.wall_obstacles(config.dock, except_id=first_id)
    return EpisodeSpec(config=cfg, start=tuple(float(v) for v in start), dock=dock,
                       seed=seed, scenario=scenario, duration=duration,
                       hold_after=HOLD_AFTER_S,
                       disturbance=disturbance if disturbance is not None else Disturbance(),
                       obstacles=walls + tuple(obstacles))


@dataclass
class PhaseRecord:
    """What one task did: its rows of the loop's log and its end."""

    name: str
    task: Task
    first_row: int
    last_row: int = -1  # exclusive
    collided: bool = False
    berth_id: str | None = None
    true_pose: np.ndarray | None = None


class ProcedureRun:
    """One loop that runs tasks one after the other (see the module docstring).

    Parameters
    ----------
    spec : EpisodeSpec
        From :func:`procedure_spec`.
    database : DockDatabase
    first_id : str
        The berth the loop's berth is (the spec's dock).
    rollouts_kept : int
        Rollouts the controller keeps (the figures' snapshots).
    perturbation : Perturbation, optional
    on_event : callable, optional
        ``on_event(event)`` for every task transition as it happens (the command's log).
    true_poses : dict, optional
        ``{id: (3,)}`` true berth poses where they differ from the database (metrics only).
    """

    def __init__(self, spec, database, first_id: str, *, rollouts_kept: int = 0,
                 perturbation: Perturbation | None = None, true_poses=None,
                 notice: Callable[[str], None] | None = None, observers=(),
                 on_event: Callable | None = None) -> None:
        from mppidock.procedure.controller import ProcedureController
        from mppidock.procedure.tasks import DockingParams
        from mppidock.sim.loop import DockingLoop
        from mppidock.sim.seeding import episode_streams

        self.spec = spec
        self.database = database
        cfg = self.config = spec.config
        self.true_poses = {b.id: b.pose for b in database.berths}
        self.true_poses[first_id] = np.asarray(spec.dock, dtype=float)
        self.true_poses.update({k: np.asarray(v, float) for k, v in (true_poses or {}).items()})
        self._streams = episode_streams(spec.seed)
        self.rollouts_kept = rollouts_kept
        first = database.get(first_id)
        self._dims = (first.width, first.depth)
        self.controller = ProcedureController(cfg.vessel, cfg.mppi, cfg.cost, cfg.dock,
                                              self._streams.mppi,
                                              n_rollouts_kept=rollouts_kept, avoid=cfg.avoid)
        self._perception = _ShiftedPerception(berth_perception(cfg, first, DockingParams()))
        self.loop = DockingLoop(spec, controller=self.controller, perception=self._perception,
                                rollouts_kept=rollouts_kept, notice=notice,
                                observers=observers)
        self.perturbation = perturbation
        self.perturbed_at: float | None = None
        self.on_event = on_event  # on_event(Event) for every transition, as it happens
        self.phases: list[PhaseRecord] = []
        self.row_phase: list[int] = []  # phase index of each logged row
        self.row_state: list[str] = []  # task state of each logged row

    def reset(self):
        return self.loop.reset()

    def close(self) -> None:
        self.loop.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # ----------------------------------------------------------------- berths
    def use_berth(self, berth, params) -> None:
        """Perceive (and dock in) ``berth`` from now on: a new perception with its prior,
        and a new controller when its dimensions differ from the current one's."""
        cfg = self.config
        self._perception.inner = berth_perception(cfg, berth, params)
        self._perception.inner.reset()
        if (berth.width, berth.depth) != self._dims:
            from mppidock.procedure.controller import ProcedureController

            self._dims = (berth.width, berth.depth)
            ctrl = ProcedureController(cfg.vessel, cfg.mppi, cfg.cost,
                                       berth.dock_config(cfg.dock), self._streams.mppi,
                                       n_rollouts_kept=self.rollouts_kept, avoid=cfg.avoid)
            ctrl.reset()
            self.controller = self.loop.controller = ctrl

    # ----------------------------------------------------------------- stepping
    def _perturb(self, task, state, t) -> bool:
        """Start / end the perturbation; True while the thrusters are out."""
        p = self.perturbation
        if p is None:
            return False
        if self.perturbed_at is None:
            if isinstance(task, DockingTask) and task.state == "approach":
                true = self.true_poses[task.berth.id]
                if math.hypot(state[0] - true[0], state[1] - true[1]) <= p.at_m:
                    self.perturbed_at = t
        active = self.perturbed_at is not None and t - self.perturbed_at < p.duration
        if p.kind == "jump":
            if active:
                pose = self.true_poses[task.berth.id] if isinstance(task, DockingTask) else None
                yaw = pose[2] if pose is not None else 0.0
                self._perception.offset = p.magnitude * np.array([-math.sin(yaw),
                                                                  math.cos(yaw)])
            else:
                self._perception.offset = None
            return False
        return active

    def run_task(self, task: Task, name: str, time_limit: float,
                 berth_id: str | None = None) -> PhaseRecord:
        """Step the loop until ``task`` ends, the loop ends or ``time_limit`` [s] of this
        task passes; returns the phase's record."""
        loop = self.loop
        rec = PhaseRecord(name, task, len(self.row_phase), berth_id=berth_id,
                          true_pose=self.true_poses.get(berth_id) if berth_id else None)
        index = len(self.phases)
        self.phases.append(rec)
        t0 = loop.observation.t if loop.observation is not None else 0.0
        seen = 0

        def said():
            nonlocal seen
            if self.on_event is not None:
                for e in task.events[seen:]:
                    self.on_event(e)
            seen = len(task.events)

        while not task.done:
            said()
            if loop.done:
                t = float(self.row_t_last())
                # a collision after the loop's own berth was held ends the loop as "docked"
                if loop.outcome == "collided" or getattr(loop.observation, "collided", False):
                    rec.collided = True
                    task.fail(t, codes.FAILED_TO_CONTROL, "the hull touched a wall or an "
                              "obstacle (collision)")
                else:
                    task.fail(t, codes.UNKNOWN, f"the simulation ended ({loop.outcome}: "
                              f"{loop.error})")
                break
            estimate = loop.perceive()
            if estimate is None:
                continue  # perception raised: the loop is done (outcome error)
            obs = loop.observation
            t = float(obs.t)
            if t - t0 > time_limit:
                task.fail(t, codes.UNKNOWN, f"the task's time limit {time_limit:g} s passed")
                break
            goal = task.update(t, obs.state, estimate)
            if task.done and task.state == "failed":
                break
            out = self._perturb(task, obs.state, t)
            self.controller.set_goal(goal.pose if goal.mode == "pose" else None)
            self.row_phase.append(index)
            self.row_state.append(task.state)
            if out:
                loop.step(np.zeros(4))
            else:
                loop.step(target=goal.pose)
            if task.done:
                break
        said()
        self._perception.offset = None
        rec.last_row = len(self.row_phase)
        return rec

    def row_t_last(self) -> float:
        log = self.loop.log()
        return float(log["t"][-1]) if len(log["t"]) else 0.0

    def finish(self) -> None:
        """End the loop (if still running): its log and metrics can then be read."""
        if not self.loop.done:
            self.loop.interrupt()

    def rows(self) -> tuple[np.ndarray, list[str]]:
        """``(phase index (n,), task state (n,))`` of every row of the loop's log (a
        collision's extra row takes the last phase)."""
        n = len(self.loop.log()["t"])
        ph = list(self.row_phase[:n]) + [self.row_phase[-1] if self.row_phase else 0] * max(
            0, n - len(self.row_phase))
        st = list(self.row_state[:n]) + [self.row_state[-1] if self.row_state else ""] * max(
            0, n - len(self.row_state))
        return np.asarray(ph, dtype=int), st


def docking_truth(log: dict, rows: slice, true_pose, hold_s: float, dt: float) -> dict:
    """The ground-truth verdict on a docking phase (metrics only): whether the last
    ``hold_s`` of its rows met the success criteria of :mod:`mppidock.sim.metrics` against
    the true berth, and the final errors."""
    from mppidock.sim.metrics import dock_errors, is_docked

    t = log["t"][rows]
    if len(t) == 0:
        return {"true_docked": False, "position_error_m": None, "heading_error_deg": None}
    X = np.column_stack([log[c][rows] for c in ("x", "y", "psi", "u", "v", "r")])
    errs = [dock_errors(x, np.asarray(true_pose, float)) for x in X]
    n = int(round(hold_s / dt))
    tail = errs[-n:] if len(errs) >= n else []
    return {"true_docked": bool(tail) and all(is_docked(e) for e in tail),
            "position_error_m": errs[-1][0], "heading_error_deg": errs[-1][1]}


__all__ = ["HOLD_AFTER_S", "Perturbation", "PhaseRecord", "ProcedureRun", "docking_truth",
           "procedure_spec", "berth_perception"]
