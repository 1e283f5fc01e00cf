"""Detector + tracker in the world frame: :class:`DockPerception`.

The dock does not move, so the state is the constant pose ``x = (cx, cy, theta)`` with a
small random-walk process noise (a Kalman filter with ``F = I``, ``H = I``). Each scan's
detection is a measurement with the detector's covariance; partial readings carry large
variances along what they do not determine, so they update only what they see. Ambiguous
readings (a wall seen alone) are associated with the track through whichever hypothesis is
nearest in Mahalanobis distance. Measurements outside the gate are rejected, except that an
unambiguous reading that disagrees replaces a track built only on ambiguous ones, an
unambiguous full reading replaces a track that never saw a full one, and
``track_reinit_after`` full readings in a row replace any track (the dock really moved).
"""

from __future__ import annotations

import math

import numpy as np

from mppidock.config import DockConfig
from mppidock.perception.config import PerceptionConfig
from mppidock.perception.detector import detect_dock
from mppidock.perception.estimate import DockEstimate, entry_point, wrap_angle

_VAR_FLOOR = np.array([0.01 ** 2, 0.01 ** 2, math.radians(0.1) ** 2])  # m^2, m^2, rad^2
_VAR_CAP = 1.0e4  # variance given to undetermined / non-finite entries
_DEFAULT = PerceptionConfig()


def _sanitize(cov: np.ndarray) -> np.ndarray:
    """A symmetric positive-definite copy of a measurement covariance."""
    c = np.array(cov, dtype=float)
    if not np.all(np.isfinite(c)):
        c = np.where(np.isfinite(c), c, 0.0)
        bad = ~np.isfinite(np.diag(np.asarray(cov, float)))
        c[np.diag_indices(3)] = np.where(bad, _VAR_CAP, np.diag(c))
    c = 0.5 * (c + c.T)
    d = np.clip(np.diag(c), _VAR_FLOOR, _VAR_CAP)
    c[np.diag_indices(3)] = d
    # keep it positive definite (the detector's c-theta cross terms are zero, so rarely needed)
    w, v = np.linalg.eigh(c)
    if w.min() <= 0:
        c = (v * np.maximum(w, 1e-12)) @ v.T
    return c


class DockPerception:
    """Tracks the berth across scans.

    Parameters
    ----------
    dock : DockConfig
        Nominal dimensions only (its pose is never read).
    config : PerceptionConfig
        Detector and tracker settings.
    """

    def __init__(self, dock: DockConfig, config: PerceptionConfig = _DEFAULT) -> None:
        self.dock = dock
        self.config = config
        self.reset()

    def reset(self) -> None:
        """Forget the track."""
        self._x: np.ndarray | None = None  # (3,) cx, cy, theta
        self._p: np.ndarray | None = None  # (3, 3)
        self._t_p = 0.0  # time P was propagated to
        self._t_update = 0.0  # stamp of the last accepted scan
        self._last: DockEstimate | None = None  # last accepted measurement
        self._full = False  # a full measurement has been fused
        self._confirmed = False  # an unambiguous measurement has been fused
        self._rejects = 0  # consecutive gated-out full measurements
        self._missed = False  # the latest scan did not update the track
        self._others: tuple = ()  # the last accepted scan's readings the track did not take
        self.last_measurement: DockEstimate = DockEstimate.none()

    # ---------------------------------------------------------------- public
    @property
    def has_track(self) -> bool:
        return self._x is not None

    def update(self, scan) -> DockEstimate:
        """Detect the dock in ``scan`` and fuse it; returns the tracked estimate at
        ``scan.stamp`` (the last one, marked stale, when the scan shows no dock).

        Raises
        ------
        ValueError
            On a scan with mismatched shapes (see :func:`detect_dock`).
        """
        meas = detect_dock(scan, self.dock, self.config)
        self.last_measurement = meas
        t = float(scan.stamp)
        if not math.isfinite(t):
            t = self._t_p
        if meas.status == "none":
            self._missed = True
            return self._output(t)
        if self._x is None:
            self._init(meas, t)
            return self._output(t)
        self._propagate(t)
        r = _sanitize(meas.covariance)
        s_inv = np.linalg.inv(self._p + r)
        readings = ((meas.center, meas.theta),) + tuple(meas.hypotheses)
        best = None
        for i, (c, th) in enumerate(readings):
            y = np.array([c[0] - self._x[0], c[1] - self._x[1],
                          float(wrap_angle(th - self._x[2]))])
            d2 = float(y @ s_inv @ y)
            if best is None or d2 < best[0]:
                best = (d2, y, i)
        d2, y, chosen = best
        unambiguous = len(meas.hypotheses) == 0
        if d2 <= self.config.track_gate_chi2:
            k = self._p @ s_inv
            self._x = self._x + k @ y
            self._x[2] = float(wrap_angle(self._x[2]))
            p = (np.eye(3) - k) @ self._p
            self._p = 0.5 * (p + p.T)
            self._accept(meas, t, unambiguous, readings[:chosen] + readings[chosen + 1:])
            return self._output(t)
        # outside the gate
        full = meas.status == "full"
        if unambiguous and (not self._confirmed or (full and not self._full)):
            # an unambiguous reading beats a track built on ambiguous ones, and a full view
            # beats a track built on partial views
            self._init(meas, t)
            return self._output(t)
        if full:
            self._rejects += 1
            if self._rejects >= self.config.track_reinit_after:
                self._init(meas, t)
                return self._output(t)
        self._missed = True
        return self._output(t)

    def predict(self, t: float) -> DockEstimate:
        """The tracked estimate at time ``t`` [s] without a new scan (``age_s`` and the
        covariance grow; the track itself is not changed)."""
        return self._output(float(t))

    # ---------------------------------------------------------------- internals
    def _q(self, dt: float) -> np.ndarray:
        c = self.config
        return np.diag([c.track_q_pos ** 2, c.track_q_pos ** 2, c.track_q_theta ** 2]) * dt

    def _propagate(self, t: float) -> None:
        dt = max(0.0, t - self._t_p)
        self._p = self._p + self._q(dt)
        self._t_p = max(self._t_p, t)

    def _init(self, meas: DockEstimate, t: float) -> None:
        self._x = np.array([meas.center[0], meas.center[1], meas.theta], dtype=float)
        self._p = _sanitize(meas.covariance)
        self._t_p = t
        self._full = False
        self._confirmed = False
        self._accept(meas, t, len(meas.hypotheses) == 0, tuple(meas.hypotheses))

    def _accept(self, meas: DockEstimate, t: float, unambiguous: bool, others: tuple) -> None:
        self._last = meas
        self._others = tuple((np.array(c, dtype=float), float(th)) for c, th in others)
        self._t_update = t
        self._rejects = 0
        self._missed = False
        self._full = self._full or meas.status == "full"
        self._confirmed = self._confirmed or unambiguous

    def _output(self, t: float) -> DockEstimate:
        if self._x is None:
            nan2 = np.full(2, np.nan)
            return DockEstimate(status="none", center=nan2, theta=float("nan"),
                                entry=nan2.copy(), stamp=t, stale=self._missed)
        last = self._last
        age = max(0.0, t - self._t_update)
        p = self._p + self._q(max(0.0, t - self._t_p))
        center = self._x[:2].copy()
        theta = float(self._x[2])
        stale = self._missed or age > self.config.track_stale_after_s
        quality = float(last.quality * math.exp(-age / self.config.track_quality_decay_s))
        return DockEstimate(
            status="full" if self._full else "partial", center=center, theta=theta,
            entry=entry_point(center, theta, self.dock.entry_offset), walls=last.walls,
            wall_normals=last.wall_normals, wall_labels=last.wall_labels,
            inliers=last.inliers, covariance=p, quality=quality, stamp=self._t_update,
            stale=stale, age_s=age, hypotheses=() if self._confirmed else self._others)


__all__ = ["DockPerception"]
