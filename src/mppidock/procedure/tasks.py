"""The procedure's tasks as small explicit state machines (pure Python, no simulator).

A task is fed, once per control tick, what the vessel knows: the time, its state and the
dock estimate perception gives (never the true berth). :meth:`update` returns the
:class:`Goal` to steer to this tick and moves the task between its states; every transition
is an :class:`Event` ``(t, task, state, reason)`` in :attr:`events`. The driver
(:mod:`mppidock.procedure.driver`) runs a task over the docking loop. docs/procedure.md has
the state diagrams.

:class:`DockingTask` (Nav2 ``DockRobot``)::

    stage --reached--> detect --berth seen where the database says--> approach
      ^                  |  timeout: failed(904)                        | within tolerance
      |                  v                                              v
      +---reached--- retry <--trigger (timeout, jump, clearance, funnel)-- hold --held--> docked
                       | more than max_retries: failed(905)
    stage / retry not reached in max_staging_time: failed(903)

:class:`UndockingTask` (Nav2 ``UndockRobot``): ``undock -> undocked`` (or ``failed(905)``
after ``undock_timeout``). :class:`StationKeepingTask`: ``keep -> kept`` after its duration,
scored with the VRX station-keeping formula. :class:`HoldTask`: stay in the berth.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from mppidock.procedure import codes
from mppidock.world.frames import wrap_angle


class Goal(NamedTuple):
    """What to steer to this tick: ``mode`` ``"pose"`` (go to / hold ``pose``) or
    ``"dock"`` (dock in the berth at ``pose``, the perceived one)."""

    mode: str
    pose: np.ndarray


@dataclass(frozen=True)
class Event:
    """One transition: at time ``t`` [s] the task ``task`` entered ``state`` because of
    ``reason``; ``error_code`` on entering ``failed``."""

    t: float
    task: str
    state: str
    reason: str
    error_code: int = codes.NONE
    retries: int = 0

    def to_dict(self) -> dict:
        d = {"t": round(float(self.t), 3), "task": self.task, "state": self.state,
             "reason": self.reason, "num_retries": self.retries}
        if self.state == "failed":
            d["error_code"] = self.error_code
            d["error_name"] = codes.error_name(self.error_code)
        return d


@dataclass(frozen=True)
class DockingParams:
    """Settings of :class:`DockingTask` (docs/procedure.md, "Settings"). The timeouts and
    the retry count are Nav2 ``opennav_docking``'s defaults; the tolerances are this
    project's, sized to the 1 m vessel and its 4 m berth."""

    max_retries: int = 3  # Nav2 opennav_docking default
    initial_perception_timeout: float = 5.0  # s, Nav2 default
    dock_approach_timeout: float = 30.0  # s, Nav2 default
    max_staging_time: float = 300.0  # s, to reach the staging pose (mppidock; Nav2 1000 s)
    staging_tolerance_m: float = 0.5  # m, staging pose reached (mppidock)
    staging_tolerance_deg: float = 10.0  # deg
    staging_speed_mps: float = 0.15  # m/s, and slow enough to look
    detect_tolerance_m: float = 1.0  # m, berth seen within this of its database pose
    detect_tolerance_deg: float = 10.0  # deg
    jump_tolerance_m: float = 0.5  # m, estimate moved this far from the detected pose: retry
    jump_tolerance_deg: float = 10.0  # deg
    clearance_critical_m: float = 0.25  # m, perceived hull clearance: retry (CostConfig.d_crit)
    funnel_length_m: float = 2.0  # m, the funnel reaches this far out from the open face
    funnel_margin_m: float = 0.25  # m, kept between the hull side and the side walls
    funnel_heading_deg: float = 45.0  # deg, heading off the axis allowed in the funnel
    # docked: the success criteria of mppidock.sim.metrics held hold_s against the estimate
    dock_pos_m: float = 0.3  # m (DOCK_POS_M)
    dock_heading_deg: float = 15.0  # deg (DOCK_HEADING_DEG)
    dock_speed_mps: float = 0.1  # m/s (DOCK_SPEED_MPS)
    dock_yaw_rate: float = 0.1  # rad/s (DOCK_YAW_RATE)
    hold_s: float = 10.0  # s (SimConfig.hold_s, the VRX docking task's time in the bay)
    prior_sigma_m: float = 0.5  # m, the database pose as perception's prior
    prior_sigma_deg: float = 5.0  # deg


def _pose_error(state, pose) -> tuple[float, float]:
    """(distance [m], |heading error| [rad]) of ``state`` from ``pose``."""
    return (float(math.hypot(state[0] - pose[0], state[1] - pose[1])),
            float(abs(wrap_angle(state[2] - pose[2]))))


def _speed(state) -> float:
    return float(math.hypot(state[3], state[4]))


def in_dock_frame(state, pose) -> tuple[float, float, float]:
    """``state``'s ``(x, y, heading)`` in the frame of the berth at ``pose`` (``+x`` into
    the berth, the open face at ``x = -depth / 2``)."""
    c, s = math.cos(pose[2]), math.sin(pose[2])
    dx, dy = state[0] - pose[0], state[1] - pose[1]
    return c * dx + s * dy, -s * dx + c * dy, float(wrap_angle(state[2] - pose[2]))


def estimate_pose(estimate) -> np.ndarray | None:
    """``(3,)`` pose of a DockEstimate-like ``estimate``, ``None`` without a berth."""
    if estimate is None or getattr(estimate, "status", "none") == "none":
        return None
    c = np.asarray(estimate.center, dtype=float)
    p = np.array([c[0], c[1], float(estimate.theta)])
    return p if np.all(np.isfinite(p)) else None


class Task:
    """Bookkeeping every task shares: the state, its entry time, the events."""

    name = "task"
    terminal = ()

    def __init__(self, state: str) -> None:
        self.state = state
        self.events: list[Event] = []
        self.error_code = codes.NONE
        self.num_retries = 0
        self.t_state: float | None = None  # entry time of the current state
        self._pending = (state, "task started")
        self.started_at: float | None = None
        self.ended_at: float | None = None

    def _begin(self, t: float) -> None:
        if self.started_at is None:
            self.started_at = t
            state, reason = self._pending
            self._enter(t, state, reason)

    def _enter(self, t: float, state: str, reason: str, code: int = codes.NONE) -> None:
        self.state = state
        self.t_state = t
        if state == "failed":
            self.error_code = code
        if state in self.terminal:
            self.ended_at = t
        self.events.append(Event(t, self.name, state, reason, code, self.num_retries))

    def fail(self, t: float, code: int, reason: str) -> None:
        """End the task in ``failed`` with ``code`` (a :mod:`~mppidock.procedure.codes`)."""
        if not self.done:
            self._begin(t)
            self._enter(t, "failed", reason, code)

    @property
    def done(self) -> bool:
        return self.state in self.terminal

    @property
    def success(self) -> bool:
        return self.done and self.state != "failed"

    def elapsed(self, t: float) -> float:
        return t - (self.t_state if self.t_state is not None else t)


class DockingTask(Task):
    """Dock in the berth ``berth`` (a :class:`~mppidock.procedure.database.Berth`) of
    dimensions ``width`` x ``depth``, for a vessel of ``length`` x ``beam`` [m]
    (see the module docstring for the states)."""

    name = "dock"
    terminal = ("docked", "failed")

    def __init__(self, berth, params: DockingParams | None = None, *,
                 vessel_length: float = 1.0, vessel_beam: float = 0.5,
                 wall_thickness: float = 0.1) -> None:
        super().__init__("stage")
        self.berth = berth
        self.p = params or DockingParams()
        self.length, self.beam, self.thickness = vessel_length, vessel_beam, wall_thickness
        self.db_pose = berth.pose
        self.staging = berth.staging_pose()
        self.reference: np.ndarray | None = None  # the berth pose accepted at detection
        self.target: np.ndarray | None = None  # the berth pose steered to (latest seen)
        self.t_approach: float | None = None

    # ----------------------------------------------------------------- checks
    def _staged(self, x) -> bool:
        d, h = _pose_error(x, self.staging)
        return (d <= self.p.staging_tolerance_m
                and h <= math.radians(self.p.staging_tolerance_deg)
                and _speed(x) <= self.p.staging_speed_mps)

    def _agrees(self, pose) -> bool:
        if pose is None:
            return False
        d, h = _pose_error(pose, self.db_pose)
        return d <= self.p.detect_tolerance_m and h <= math.radians(self.p.detect_tolerance_deg)

    def _within(self, x, pose) -> bool:
        d, h = _pose_error(x, pose)
        p = self.p
        return (d <= p.dock_pos_m and h <= math.radians(p.dock_heading_deg)
                and _speed(x) <= p.dock_speed_mps and abs(x[5]) <= p.dock_yaw_rate)

    def perceived_clearance(self, x, pose) -> float:
        """[m] least distance of the hull points to the berth's walls placed at the
        perceived ``pose`` (negative inside a wall)."""
        from mppidock.config import DockConfig
        from mppidock.control.field import wall_clearance

        hl, hw = self.length / 2, self.beam / 2
        hull = np.array([[hl, hw], [-hl, hw], [-hl, -hw], [hl, -hw], [0.0, hw], [0.0, -hw]])
        c, s = math.cos(x[2]), math.sin(x[2])
        pts = hull @ np.array([[c, s], [-s, c]]) + np.asarray(x[:2], float)
        cb, sb = math.cos(pose[2]), math.sin(pose[2])
        d = pts - pose[:2]
        local = np.column_stack([cb * d[:, 0] + sb * d[:, 1], -sb * d[:, 0] + cb * d[:, 1]])
        dock = DockConfig(width=self.berth.width, depth=self.berth.depth,
                          wall_thickness=self.thickness)
        return float(np.min(wall_clearance(local, dock)))

    def outside_funnel(self, x, pose) -> str | None:
        """Why the vessel is outside the funnel about the berth axis close in (``None``
        when inside it or not yet close in)."""
        xl, yl, hl = in_dock_frame(x, pose)
        if xl < -self.berth.depth / 2 - self.p.funnel_length_m:
            return None  # not close in yet
        half = self.berth.width / 2 - self.beam / 2 - self.thickness / 2 - self.p.funnel_margin_m
        if abs(yl) > half:
            return f"outside the funnel: {abs(yl):.2f} m off the berth axis (at most {half:.2f} m)"
        if abs(hl) > math.radians(self.p.funnel_heading_deg):
            return (f"outside the funnel: heading {math.degrees(abs(hl)):.0f} deg off the "
                    f"berth axis (at most {self.p.funnel_heading_deg:g} deg)")
        return None

    def _trigger(self, t, x, pose) -> str | None:
        """The retry trigger that fires now, or ``None``."""
        p = self.p
        if self.state == "approach" and t - self.t_approach > p.dock_approach_timeout:
            return (f"approach timeout: not within the docking tolerances "
                    f"{p.dock_approach_timeout:g} s after the approach began")
        if pose is not None:
            d, h = _pose_error(pose, self.reference)
            if d > p.jump_tolerance_m or h > math.radians(p.jump_tolerance_deg):
                return (f"dock estimate jumped {d:.2f} m / {math.degrees(h):.1f} deg from the "
                        f"detected pose (tolerance {p.jump_tolerance_m:g} m / "
                        f"{p.jump_tolerance_deg:g} deg)")
        ref = pose if pose is not None else self.target
        clear = self.perceived_clearance(x, ref)
        if clear < p.clearance_critical_m:
            return (f"clearance {clear:.2f} m to the perceived walls below the critical "
                    f"{p.clearance_critical_m:g} m")
        return self.outside_funnel(x, ref)

    def _retry(self, t: float, reason: str) -> None:
        self.num_retries += 1
        if self.num_retries > self.p.max_retries:
            self._enter(t, "failed", f"{reason}; no retries left (max_retries "
                        f"{self.p.max_retries})", codes.FAILED_TO_CONTROL)
        else:
            self._enter(t, "retry", reason)

    # ----------------------------------------------------------------- the machine
    def update(self, t: float, x, estimate) -> Goal:
        """Advance on the vessel's state ``x`` ``(6,)`` and the dock ``estimate`` at time
        ``t`` [s]; the goal to steer to this tick."""
        self._begin(t)
        x = np.asarray(x, dtype=float)
        pose = estimate_pose(estimate)
        p = self.p
        if self.state in ("stage", "retry"):
            if self._staged(x):
                self._enter(t, "detect", "staging pose reached")
            elif self.elapsed(t) > p.max_staging_time:
                self._enter(t, "failed", f"staging pose not reached in "
                            f"{p.max_staging_time:g} s", codes.FAILED_TO_STAGE)
        if self.state == "detect":
            if self._agrees(pose):
                self.reference = pose.copy()
                self.target = pose.copy()
                self.t_approach = t
                d, h = _pose_error(pose, self.db_pose)
                self._enter(t, "approach", f"berth seen {d:.2f} m / {math.degrees(h):.1f} deg "
                            "from its database pose")
            elif self.elapsed(t) > p.initial_perception_timeout:
                others = [np.hypot(*(np.asarray(c, float) - self.db_pose[:2]))
                          for c, _ in getattr(estimate, "berths", ()) or ()]
                why = ("no berth seen" + (f" where the database says (the nearest berth in "
                                          f"view is {min(others):.2f} m from it)"
                                          if others else "")) if pose is None else (
                    "the berth seen is {:.2f} m / {:.1f} deg from its database pose".format(
                        *(lambda e: (e[0], math.degrees(e[1])))(_pose_error(pose, self.db_pose))))
                self._enter(t, "failed", f"{why} within initial_perception_timeout "
                            f"{p.initial_perception_timeout:g} s", codes.FAILED_TO_DETECT_DOCK)
        if self.state in ("approach", "hold"):
            if pose is not None:
                self.target = pose.copy()
            why = self._trigger(t, x, pose)
            if why is not None:
                self._retry(t, why)
            elif self.state == "approach" and self._within(x, self.target):
                self._enter(t, "hold", "within the docking tolerances of the perceived berth")
            elif self.state == "hold":
                if not self._within(x, self.target):
                    self.t_approach = t  # a new approach: its own timeout
                    self._enter(t, "approach", "left the docking tolerances")
                elif self.elapsed(t) >= p.hold_s - 1e-9:
                    self._enter(t, "docked", f"held {p.hold_s:g} s")
        if self.state in ("approach", "hold", "docked"):
            return Goal("dock", self.target)
        return Goal("pose", self.staging)


@dataclass(frozen=True)
class UndockingParams:
    """Settings of :class:`UndockingTask` (docs/procedure.md, "Undocking": why the
    tolerances are wider than Nav2's 0.05 m / 0.05 rad)."""

    tolerance_m: float = 0.25  # m, staging pose reached
    tolerance_rad: float = 0.0873  # rad (5 deg)
    speed_mps: float = 0.1  # m/s
    undock_timeout: float = 60.0  # s


class UndockingTask(Task):
    """Leave the berth ``berth`` along its axis to its staging pose."""

    name = "undock"
    terminal = ("undocked", "failed")

    def __init__(self, berth, params: UndockingParams | None = None) -> None:
        super().__init__("undock")
        self.berth = berth
        self.p = params or UndockingParams()
        self.staging = berth.staging_pose()
        self.max_lateral_m = 0.0  # largest offset from the berth axis while close in

    def update(self, t: float, x, estimate=None) -> Goal:
        self._begin(t)
        x = np.asarray(x, dtype=float)
        xl, yl, _ = in_dock_frame(x, self.berth.pose)
        if xl > -self.berth.depth / 2 - 2.0:
            self.max_lateral_m = max(self.max_lateral_m, abs(yl))
        if self.state == "undock":
            d, h = _pose_error(x, self.staging)
            if d <= self.p.tolerance_m and h <= self.p.tolerance_rad \
                    and _speed(x) <= self.p.speed_mps:
                self._enter(t, "undocked", f"staging pose reached within {d:.2f} m / "
                            f"{math.degrees(h):.1f} deg")
            elif self.elapsed(t) > self.p.undock_timeout:
                self._enter(t, "failed", f"staging pose not reached in "
                            f"{self.p.undock_timeout:g} s", codes.FAILED_TO_CONTROL)
        return Goal("pose", self.staging)


VRX_BASE = 0.75  # the VRX station-keeping score's base: d + 0.75^d |dpsi| (VRX task docs)


def vrx_score(d, dpsi) -> np.ndarray:
    """The VRX station-keeping pose error ``d + 0.75^d |dpsi|`` (``d`` [m], ``dpsi``
    [rad]); the task's score is its mean over time (lower is better)."""
    d = np.asarray(d, dtype=float)
    return d + VRX_BASE ** d * np.abs(np.asarray(dpsi, dtype=float))


class StationKeepingTask(Task):
    """Hold ``pose`` (world ``(x, y, yaw)``; ``None``: the pose at the first tick) for
    ``duration`` [s]; :attr:`errors` keeps ``(t, d, |dpsi|)`` of every tick."""

    name = "station_keep"
    terminal = ("kept", "failed")

    def __init__(self, pose=None, duration: float = 60.0) -> None:
        super().__init__("keep")
        self.pose = None if pose is None else np.asarray(pose, dtype=float)
        self.duration = float(duration)
        self.errors: list[tuple[float, float, float]] = []

    def update(self, t: float, x, estimate=None) -> Goal:
        self._begin(t)
        x = np.asarray(x, dtype=float)
        if self.pose is None:
            self.pose = x[:3].copy()
        if self.state == "keep":
            d, h = _pose_error(x, self.pose)
            self.errors.append((t, d, h))
            if self.elapsed(t) >= self.duration - 1e-9:
                self._enter(t, "kept", f"held the pose {self.duration:g} s")
        return Goal("pose", self.pose)

    def scores(self) -> dict:
        """Mean / p95 position and heading error and the VRX score of the ticks so far."""
        if not self.errors:
            return {"vrx_score": None, "mean_position_error_m": None,
                    "p95_position_error_m": None, "mean_heading_error_deg": None,
                    "p95_heading_error_deg": None}
        e = np.array(self.errors)
        return {"vrx_score": float(np.mean(vrx_score(e[:, 1], e[:, 2]))),
                "mean_position_error_m": float(np.mean(e[:, 1])),
                "p95_position_error_m": float(np.percentile(e[:, 1], 95)),
                "mean_heading_error_deg": float(np.degrees(np.mean(e[:, 2]))),
                "p95_heading_error_deg": float(np.degrees(np.percentile(e[:, 2], 95)))}


class HoldTask(Task):
    """Stay docked in ``berth`` for ``duration`` [s] (steering to the perceived berth)."""

    name = "hold"
    terminal = ("held", "failed")

    def __init__(self, berth, duration: float = 30.0) -> None:
        super().__init__("hold")
        self.berth = berth
        self.duration = float(duration)
        self.target = berth.pose

    def update(self, t: float, x, estimate=None) -> Goal:
        self._begin(t)
        pose = estimate_pose(estimate)
        if pose is not None:
            self.target = pose
        if self.state == "hold" and self.elapsed(t) >= self.duration - 1e-9:
            self._enter(t, "held", f"stayed {self.duration:g} s")
        return Goal("dock", self.target)


__all__ = ["DockingParams", "DockingTask", "Event", "Goal", "HoldTask", "StationKeepingTask",
           "Task", "UndockingParams", "UndockingTask", "vrx_score"]
