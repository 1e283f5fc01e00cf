"""Own-ship navigation of one episode: sensors -> EKF -> the estimate the loop hands on.

:class:`Navigator` samples the sensors (:mod:`mppidock.navigation.sensors`) on every control
tick, runs the filter (:mod:`mppidock.navigation.ekf`) and keeps the navigation error
against the truth (a metric only: nothing downstream reads the truth). Near the berth it
switches to the dock-relative approach (docs/navigation.md, "Dock-relative approach"): the
tracked dock pose (full and fresh) is frozen as the *anchor*, every full LiDAR reading of
the dock gives a pose fix ``anchor o inv(reading) o scan pose`` (the vessel's pose relative
to the dock, from that scan alone, put on the anchor), and GNSS is not fused: the
vessel's estimate and the dock estimate stay in one frame, so GNSS bias, drift and jumps
do not become docking errors.
"""

from __future__ import annotations

import math
import time

import numpy as np

from mppidock.navigation.config import NavigationConfig
from mppidock.navigation.ekf import NavEKF
from mppidock.navigation.sensors import NavSensors

REANCHOR_M = 0.5  # m: the track moved this far from the anchor (it corrected itself)
REANCHOR_DEG = 5.0  # deg
# m^2: anchor only once the position variance (x plus y) has come down this far from the
# first fix's (2 x (gnss_sigma^2 + gnss_bias_sigma^2)): a few GNSS fixes fused
ANCHOR_VAR_M2 = 0.5


def compose(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Pose ``a o b``: ``b`` (x, y, psi) given in ``a``'s frame, expressed in ``a``'s parent."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return np.array([a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1],
                     math.remainder(a[2] + b[2], 2 * math.pi)])


def invert(a: np.ndarray) -> np.ndarray:
    """The inverse pose of ``a``: ``a o invert(a) = 0``."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return np.array([-c * a[0] - s * a[1], s * a[0] - c * a[1], -a[2]])


class Navigator:
    """Sensors and filter of one episode.

    Parameters
    ----------
    config : NavigationConfig
    vessel : VesselParams
        The controller's model (the filter's).
    dt : float
        Control period [s].
    rng : numpy.random.Generator
        The episode's navigation stream.
    faults : object, optional
        Fault hooks for the sensors (:class:`~mppidock.navigation.sensors.NavSensors`).
    """

    def __init__(self, config: NavigationConfig, vessel, dt: float, rng: np.random.Generator,
                 faults=None) -> None:
        self.config = config
        self.dt = float(dt)
        self.sensors = NavSensors(config, dt, rng, faults)
        self.ekf = NavEKF(vessel, config, dt)
        self._pos_err: list[float] = []
        self._psi_err: list[float] = []
        self.anchor: np.ndarray | None = None  # frozen dock pose of the dock-relative mode
        self.fixes = 0  # dock-relative pose fixes fused
        # m: world (x, y) of the filter's estimate minus the local frame's (GNSS corrections
        # not yet let in: docs/navigation.md, "Local frame")
        self.offset = np.zeros(2)
        self.t = 0.0
        self._t_filter = 0.0
        self._n_filter = 0

    def reset(self, state: np.ndarray) -> np.ndarray:
        """Start at ``t = 0`` (true ``state`` (6,), sampled only by the sensors)."""
        self.sensors.reset()
        self.ekf = NavEKF(self.ekf.vessel, self.config, self.dt)
        self._pos_err, self._psi_err = [], []
        self.anchor, self.fixes = None, 0
        self.offset = np.zeros(2)
        self._t_filter, self._n_filter = 0.0, 0
        reading = self.sensors.sample(0, state)
        # the first fix (the GNSS and the compass sample at t = 0, outages aside)
        gnss = reading.gnss if reading.gnss is not None else np.zeros(2)
        psi = reading.compass if reading.compass is not None else 0.0
        self.ekf.initialize(gnss, psi, 0.0)
        if reading.gnss is None:
            self.ekf.P[:2, :2] = np.eye(2) * 1e4  # nothing known
            self.ekf.t_gnss = None
        # the other readings of t = 0 (the fix and the heading started the filter)
        if reading.gyro is not None:
            self.ekf.update_gyro(reading.gyro)
        if reading.speed is not None:
            self.ekf.update_speed(reading.speed)
        self.t = 0.0
        self._record(state)
        return self.local_state

    @property
    def local_state(self) -> np.ndarray:
        """``(6,)`` the estimate in the local frame: the filter's, less :attr:`offset`."""
        x = self.ekf.state
        x[:2] -= self.offset
        return x

    def step(self, k: int, thrust: np.ndarray, state: np.ndarray) -> np.ndarray:
        """Tick ``k``: predict over the last period under ``thrust`` (the command, as the
        controller knows it) and fuse the readings of the true ``state``."""
        reading = self.sensors.sample(k, state)
        t0 = time.perf_counter()
        # predict and the readings' updates in one compiled call (NavEKF.step)
        r = reading
        gnss = r.gnss if self.anchor is None else None
        jump = self.ekf.step(thrust, gnss, r.t, r.compass, r.gyro, r.speed)
        if jump is not None:
            self.offset += jump  # the jump: let in over local_tau_s
        self._t_filter += time.perf_counter() - t0
        self._n_filter += 1
        self.t = reading.t
        self._record(state)
        tau = self.config.local_tau_s
        self.offset *= math.exp(-self.dt / tau) if tau > 0 else 0.0
        return self.local_state

    def _record(self, state: np.ndarray) -> None:
        # on Python floats (the float64 values numpy's scalars hold: the same numbers)
        x0, x1, x2 = self.ekf.x[:3].tolist()
        s0, s1, s2 = np.asarray(state, dtype=float)[:3].tolist()
        self._pos_err.append(math.hypot(x0 - s0, x1 - s1))
        self._psi_err.append(abs(math.degrees(math.remainder(x2 - s2, 2 * math.pi))))

    # ---------------------------------------------------------------- the dock
    def dock_reading(self, scan_pose: np.ndarray, tracked, measurement) -> None:
        """After a scan: the tracked estimate ``tracked`` and the scan's own reading
        ``measurement`` (DockEstimates in the world frame as seen from ``scan_pose``, the
        filter's pose at the scan). Anchors (a full, fresh track within
        ``dock_relative_radius``, once the position variance is below ``ANCHOR_VAR_M2``;
        again when the track has moved ``REANCHOR_M`` from the anchor), fuses the pose fix
        of a full reading, or lets go (beyond 1.5 x the radius, or the track lost)."""
        c = self.config
        if not c.dock_relative or tracked is None:
            return
        if tracked.status == "none" or not all(map(
                math.isfinite, np.asarray(tracked.center, dtype=float).tolist())):
            self.anchor = None
            return
        pos = self.ekf.x[:2] - self.offset  # in the local frame, as the track
        d = math.hypot(tracked.center[0] - pos[0], tracked.center[1] - pos[1])
        pose_t = np.array([tracked.center[0], tracked.center[1], tracked.theta], dtype=float)
        if d > 1.5 * c.dock_relative_radius:
            self.anchor = None
        elif (tracked.status == "full" and not tracked.stale and d < c.dock_relative_radius
              and self.ekf.P[0, 0] + self.ekf.P[1, 1] < ANCHOR_VAR_M2):
            if (self.anchor is None or math.hypot(*(pose_t[:2] - self.anchor[:2])) > REANCHOR_M
                    or abs(math.remainder(pose_t[2] - self.anchor[2], 2 * math.pi))
                    > math.radians(REANCHOR_DEG)):
                self.anchor = pose_t
        if self.anchor is None or measurement is None or measurement.status != "full":
            return
        seen = np.array([measurement.center[0], measurement.center[1], measurement.theta],
                        dtype=float)
        if not all(map(math.isfinite, seen.tolist())):
            return
        # the vessel's pose in the dock frame from this scan alone, put on the anchor (the
        # scan, the track and so the fix are in the local frame: the filter's is offset)
        fix = compose(self.anchor, compose(invert(seen), np.asarray(scan_pose, dtype=float)))
        fix[:2] += self.offset
        self.ekf.update_pose(fix)
        self.fixes += 1

    # ---------------------------------------------------------------- status
    def gnss_lost_s(self) -> float:
        """Time since the last fused GNSS fix [s] (inf before the first)."""
        t = self.ekf.t_gnss
        return math.inf if t is None else self.t - t

    def summary(self) -> dict:
        """``metrics.json``'s ``navigation`` table (docs/outputs.md)."""
        pe = np.asarray(self._pos_err)
        he = np.asarray(self._psi_err)
        return {
            "position_error_mean_m": float(pe.mean()) if pe.size else None,
            "position_error_p95_m": float(np.percentile(pe, 95)) if pe.size else None,
            "heading_error_mean_deg": float(he.mean()) if he.size else None,
            "heading_error_p95_deg": float(np.percentile(he, 95)) if he.size else None,
            "final_position_error_m": float(pe[-1]) if pe.size else None,
            "gnss_rejected": int(self.ekf.gnss_rejected),
            "dock_fixes": int(self.fixes),
            "filter_ms_per_step": (1000 * self._t_filter / self._n_filter
                                   if self._n_filter else None),
        }
