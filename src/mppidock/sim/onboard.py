"""What sits between the plant and the controller when navigation or faults are on: the
navigation filter's estimate instead of the truth, the injected faults, and their handling
(docs/navigation.md, docs/faults.md).

:class:`DockingLoop` builds an :class:`Onboard` only when ``config.navigation.enabled`` or
``config.faults.names`` is set (:func:`build_onboard`); otherwise nothing here runs and an
episode is what it always was.

Per tick the loop asks it, in order: the scan to perceive (``None`` in a LiDAR blackout; the
scan's pose is the filter's), the state the controller sees, the command to apply (the
controller's, or the brake law while slowing down for a LiDAR blackout or after an abort),
and what the plant delivers (thruster faults); after the plant step it runs the filter,
the thruster fault detector and the abort rules.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from mppidock.vessel.authority import DIRECTIONS, authority, docking_need, hold_margin, shortfall
from mppidock.vessel.model import THRUSTER_NAMES, thrust_matrix

BRAKE_TIME_S = 1.0  # s, the brake law's time constant (tau = -M nu / BRAKE_TIME_S)
# N: the least hold margin (mppidock.vessel.authority.hold_margin: how far a diagnosed stuck
# value lies inside the range the other thrusters can cancel) docking goes on with: ten
# times the detector's stuck-value fit error, at most 0.003 N over the 29 stuck thrusters
# of the 10-per-family campaign (docs/faults.md, "Abort"); a value fitted within that of
# the edge may be beyond it. (A surge thruster stuck at 5.82 N, margin 0.18 N, docked.)
HOLD_MARGIN_N = 0.05


def build_onboard(spec, streams):
    """An :class:`Onboard` for ``spec``, or ``None`` when navigation and faults are off."""
    cfg = spec.config
    if not cfg.navigation.enabled and not cfg.faults.names:
        return None
    return Onboard(cfg, streams)


class Onboard:
    """Navigation, faults and their handling of one episode."""

    def __init__(self, cfg, streams) -> None:
        from mppidock.faults.detect import ThrusterFaultDetector
        from mppidock.faults.schedule import InjectedFaults, draw_faults

        self.cfg = cfg
        self.fcfg = cfg.faults
        self.dt = cfg.sim.dt
        self._streams = streams
        self.injected = InjectedFaults(draw_faults(cfg.faults, cfg.vessel, streams.faults),
                                       cfg.vessel)
        self.nav = None
        if cfg.navigation.enabled:
            from mppidock.navigation.navigator import Navigator

            self.nav = Navigator(cfg.navigation, cfg.vessel, cfg.sim.dt, streams.navigation,
                                 faults=self.injected)
        self.detector = ThrusterFaultDetector(cfg.vessel, cfg.sim.dt,
                                              cfg.faults.detect_threshold_n,
                                              cfg.faults.detect_window_s)
        self._B = thrust_matrix(cfg.vessel)
        self._m = np.array([cfg.vessel.m11, cfg.vessel.m22, cfg.vessel.m33])
        self._clear()

    def plant_vessel(self):
        """The plant's parameters (the controller keeps ``config.vessel``)."""
        return self.injected.plant_vessel(self.cfg.vessel)

    def respawn(self, streams) -> None:
        """New episode streams (a reset with a new seed): faults and sensors drawn again."""
        from mppidock.faults.schedule import InjectedFaults, draw_faults

        self._streams = streams
        self.injected = InjectedFaults(draw_faults(self.fcfg, self.cfg.vessel, streams.faults),
                                       self.cfg.vessel)
        if self.nav is not None:
            self.nav.sensors.rng = streams.navigation
            self.nav.sensors.faults = self.injected

    def _clear(self) -> None:
        # the navigation estimate (6,) in its local frame (docs/navigation.md, "Local frame")
        self.est: np.ndarray | None = None
        self._prev: tuple | None = None  # (state the controller saw, command) of last tick
        self.t_scan = 0.0  # time of the last scan perceived
        self.abort_at: float | None = None
        self.abort_reason: str | None = None
        self.slowed_s = 0.0  # time spent braking for a LiDAR blackout
        self.trim: np.ndarray | None = None  # (4,) added to the controller's command [N]
        self.braking = False

    # ------------------------------------------------------------------ the loop's calls
    def reset(self, obs, controller) -> None:
        self._clear()
        self.detector.reset()
        if self.nav is not None:
            self.est = self.nav.reset(obs.state)
        if hasattr(controller, "thrust_limits"):
            controller.thrust_limits = None

    def state(self, obs) -> np.ndarray:
        """The state the controller and perception see."""
        return obs.state if self.est is None else self.est

    def scan(self, obs):
        """The scan to perceive (``None``: none this tick, or a blackout)."""
        scan = obs.scan
        if scan is None or not self.injected.lidar_ok(obs.t):
            return None
        self.t_scan = obs.t
        if self.est is not None:
            scan = dataclasses.replace(scan, pose=self.est[:3].copy())
        return scan

    def perceived(self, scan, estimate, perception) -> None:
        """After ``perception.update(scan)``: the dock-relative pose fix."""
        if self.nav is not None:
            self.nav.dock_reading(scan.pose, estimate,
                                  getattr(perception, "last_measurement", None))
            self.est = self.nav.local_state

    def lidar_lost(self, t: float) -> bool:
        return t - self.t_scan > self.fcfg.lidar_lost_s

    def nav_lost(self) -> bool:
        return self.nav is not None and self.nav.gnss_lost_s() > self.fcfg.gnss_lost_s

    def command(self, t: float, state: np.ndarray, cmd: np.ndarray, controller) -> np.ndarray:
        """The command to apply: the controller's, or the brake law (after an abort, or
        while the LiDAR is lost: slow down and hold until it is back)."""
        self.braking = False
        if not self.fcfg.handling:
            return cmd
        if self.abort_at is not None or self.lidar_lost(t):
            out = self._brake(state, controller)
            if self.abort_at is None:
                self.slowed_s += self.dt
            applied = getattr(controller, "applied", None)
            if applied is not None:
                applied(state, self._virtual(out))
            self.braking = True
            return out
        if self.trim is None:
            return cmd
        out = np.asarray(cmd, float) + self.trim
        for i, v in self.detector.failed.items():
            out[i] = v  # stuck: what it delivers whatever it is told
        return out

    # ------------------------------------------------------------------ stuck thrusters
    def _stuck(self) -> dict[int, float]:
        return {i: v for i, v in self.detector.failed.items() if v != 0.0}

    def _update_trim(self) -> None:
        """The constant thrust of the live thrusters that cancels the stuck ones' push
        (bounded least squares, ``B (trim + stuck) ~ 0``); ``None`` with none stuck."""
        if not self._stuck():
            self.trim = None
            return
        f, _ = self._allocate(np.zeros(3))
        trim = f.copy()
        for i in self.detector.failed:
            trim[i] = 0.0
        self.trim = trim

    def _controller_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """The per-thruster limits the controller plans within: a stuck thruster as lost
        (its push is cancelled by :attr:`trim`, added to every command), the others
        less their trim."""
        lo, hi = self._limits()
        for i in self.detector.failed:
            lo[i] = hi[i] = 0.0
        if self.trim is not None:
            live = lo < hi
            lo[live] -= self.trim[live]
            hi[live] -= self.trim[live]
        return lo, hi

    def _virtual(self, out: np.ndarray) -> np.ndarray:
        """A command applied to the plant as the controller plans it (trim taken off, a
        stuck thruster at zero)."""
        if self.trim is None:
            return out
        v = np.asarray(out, float) - self.trim
        for i in self.detector.failed:
            v[i] = 0.0
        return v

    def _limits(self) -> tuple[np.ndarray, np.ndarray]:
        """Per-thruster limits as the detector knows the thrusters [N]."""
        v = self.cfg.vessel
        lo, hi = np.full(4, v.thrust_min), np.full(4, v.thrust_max)
        for i, g in self.detector.gains.items():
            lo[i], hi[i] = v.thrust_min * g, v.thrust_max * g
        for i, val in self.detector.failed.items():
            lo[i] = hi[i] = val
        return lo, hi

    def _brake(self, state: np.ndarray, controller) -> np.ndarray:
        """Bounded least-squares thrust for ``tau = -M nu / BRAKE_TIME_S`` (stop). Only a
        thruster stuck at a nonzero value is held at it; one taken as lost or reduced is
        still commanded within its full limits (harmless if it is gone, and a false alarm
        then cannot leave a stuck thruster's push unopposed)."""
        v = self.cfg.vessel
        lo, hi = np.full(4, v.thrust_min), np.full(4, v.thrust_max)
        for i, val in self.detector.failed.items():
            if val != 0.0:
                lo[i] = hi[i] = val
        return self._allocate(-self._m * state[3:6] / BRAKE_TIME_S, (lo, hi))[0]

    def _allocate(self, tau: np.ndarray, limits=None) -> tuple[np.ndarray, float]:
        """``f`` within ``limits`` (default the known ones) minimising ``|B f - tau|``,
        and that residual."""
        from scipy.optimize import lsq_linear

        lo, hi = self._limits() if limits is None else limits
        f = lo.copy()
        live = hi > lo
        rest = tau - self._B[:, ~live] @ lo[~live]
        if live.any():
            sol = lsq_linear(self._B[:, live], rest, bounds=(lo[live], hi[live]))
            f[live] = sol.x
        return f, float(np.linalg.norm(self._B @ f - tau))

    def plant_command(self, cmd: np.ndarray, t: float) -> np.ndarray:
        """What the plant receives (thruster faults)."""
        return self.injected.actuate(cmd, t)

    def stepped(self, k: int, t: float, seen: np.ndarray, cmd: np.ndarray, obs,
                controller) -> bool:
        """After the plant step to tick ``k`` (time ``t``): filter, detector, abort rules.
        ``seen`` is the state the controller saw at the previous tick, ``cmd`` the command
        applied then. Returns True when an abort's hold is over (the episode ends)."""
        if self.nav is not None:
            self.est = self.nav.step(k, cmd, obs.state)
        now = self.state(obs)
        if not self.fcfg.handling:
            return False
        dist = getattr(controller, "disturbance", None)
        dist = np.zeros(5) if dist is None else dist
        if self.abort_at is None:
            seen_diagnoses = self.detector.diagnoses
            self.detector.update(t, seen, cmd, now, dist)
            if self.detector.diagnoses != seen_diagnoses:
                if getattr(controller, "disturbance", None) is not None:
                    # the observer had absorbed part of the fault: restart it from the
                    # detector's reference, from before the fault (docs/faults.md)
                    controller.disturbance = self.detector.reference.copy()
                self._update_trim()
            if self.detector.faulty and hasattr(controller, "thrust_limits"):
                controller.thrust_limits = self._controller_limits()  # new, or re-fitted
            failed = self.detector.faulty
            if len(failed) >= 2:
                self._abort(t, self._two_failed_reason(failed))
            elif self.detector.diagnoses != seen_diagnoses and failed:
                reason = self._hold_reason()  # a new fault, or a stuck value fitted again
                if reason is not None:
                    self._abort(t, reason)
            if self.abort_at is None and self.lidar_lost(t) and self.nav_lost():
                self._abort(t, "navigation (GNSS) and LiDAR both lost")
        return self.abort_at is not None and t >= self.abort_at + self.fcfg.abort_hold_s

    def _two_failed_reason(self, failed: list[int]) -> str:
        """Two thrusters failed: what authority is left (mppidock.vessel.authority)."""
        auth = authority(self._B, *self._limits())
        k = int(np.argmin(auth))
        unit = "N m" if DIRECTIONS[k][1] == "N" else "N"
        least = 0.0 if abs(auth[k]) < 1e-6 else float(auth[k])  # no "-0.00" from the LP
        return (f"thrusters {failed[0]} and {failed[1]} failed: two thrusters lost leave no "
                f"safe docking authority (least authority {least:.2f} {unit} along "
                f"{DIRECTIONS[k]})")

    def _hold_reason(self) -> str | None:
        """Why one failed thruster ends the docking, or ``None`` (mppidock.vessel.authority,
        the thrusters within their limits as known): stuck at a value whose hold margin is
        below :data:`HOLD_MARGIN_N`, or leaving less authority than docking needs
        (:func:`~mppidock.vessel.authority.docking_need`) in some direction."""
        v = self.cfg.vessel
        lo, hi = self._limits()
        (i,) = self.detector.faulty
        name = THRUSTER_NAMES[i]
        if i in self._stuck():
            val = self._stuck()[i]
            h = hold_margin(self._B, lo, hi, i, val, v.thrust_min, v.thrust_max)
            if h.margin < HOLD_MARGIN_N:
                why = ("the others cannot cancel it, so the vessel cannot hold still"
                       if h.margin < 0 else
                       f"within {HOLD_MARGIN_N} N (the stuck-value fit's error) of what they can")
                return f"thruster {i} {h.describe(name)}: {why}"
            what, auth = h.describe(name), h.authority
        else:
            what, auth = f"{name} failed", authority(self._B, lo, hi)
        short = shortfall(auth, docking_need(v))
        if short is None:
            return None
        return (f"thruster {i} {what}: it can hold, but {short} (the vessel could not make "
                "way to the berth)")

    def _abort(self, t: float, reason: str) -> None:
        self.abort_at, self.abort_reason = t, reason

    # ------------------------------------------------------------------ metrics
    def navigation_summary(self) -> dict | None:
        return None if self.nav is None else self.nav.summary()

    def faults_summary(self) -> dict | None:
        if not self.fcfg.names and not self.detector.faulty and self.abort_at is None:
            return None  # nothing injected, nothing detected
        det = self.detector.detected_at
        first = min(det.values()) if det else None
        start = self.injected.first_start()
        return {
            "injected": [e.to_dict() for e in self.injected.events],
            "fault_detected_at_s": first,
            "detection_delay_s": (first - start if first is not None and start is not None
                                  else None),
            "thrusters_failed": {str(i): v for i, v in sorted(self.detector.failed.items())},
            "thrusters_reduced": {str(i): g for i, g in sorted(self.detector.gains.items())},
            "aborted_at_s": self.abort_at,
            "abort_reason": self.abort_reason,
            "slowed_s": self.slowed_s,
        }
