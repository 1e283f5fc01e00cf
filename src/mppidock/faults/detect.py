"""Thruster fault detection from the model's prediction residual (docs/faults.md).

Each tick the model (:func:`~mppidock.vessel.model.rk4_single`, with the controller's
disturbance estimate) predicts the velocity from the previous state and the command; the
residual body force ``tau = M (nu - nu_pred) / dt`` is what the thrusters did not do. A
failed thruster ``i`` leaves ``tau = b_i e_i`` with ``b_i`` the column of ``B`` and ``e_i``
the thrust it did not deliver. Over a sliding window the detector fits that one-thruster
model for every live thruster by least squares, and declares thruster ``i`` failed when

* its fit explains at least ``EXPLAINED`` of the residual energy of the window, and
* ``|mean e_i| > detect_threshold_n``,

for the best-explaining thruster. The delivered thrust ``f_cmd_i + e_i`` (the latest ticks) is its
new fixed value (zero when within ``ZERO_BAND`` of zero): the controller's thrust limits
for it are set to that value (:attr:`failed`).

The disturbance observer of the controller absorbs a lasting residual in ~2 s, so the
window is short (``detect_window_s``, 1 s by default).
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from mppidock.config import VesselParams
from mppidock.vessel.model import param_vector, rk4_single, thrust_matrix

EXPLAINED = 0.7  # -, share of the window's residual energy the one-thruster fit must explain
ZERO_BAND = 0.5  # N, a delivered thrust this close to zero is taken as zero
LATEST = 1  # ticks the delivered thrust is averaged over (the latest only: the onset)


class ThrusterFaultDetector:
    """Residual-based thruster fault detector of one episode.

    Parameters
    ----------
    vessel : VesselParams
        The controller's model.
    dt : float
        Control period [s].
    threshold : float
        ``FaultsConfig.detect_threshold_n`` [N].
    window_s : float
        ``FaultsConfig.detect_window_s`` [s].
    """

    def __init__(self, vessel: VesselParams, dt: float, threshold: float,
                 window_s: float) -> None:
        self.vessel = vessel
        self.dt = float(dt)
        self.threshold = float(threshold)
        self.n = max(2, int(round(window_s / dt)))
        self._p = param_vector(vessel)
        self._B = thrust_matrix(vessel)
        self._m = np.array([vessel.m11, vessel.m22, vessel.m33])
        # normalise the residual per axis by what one newton of thrust gives it, so the
        # moment (N m) and the forces (N) weigh alike
        self._wt = 1.0 / np.array([1.0, 1.0, max(vessel.thruster_arm_a,
                                                 vessel.thruster_arm_b) / 2])
        self.reset()

    def reset(self) -> None:
        self._res: deque = deque(maxlen=self.n)  # (tau (3,), cmd (4,))
        self.failed: dict[int, float] = {}  # thruster -> delivered thrust [N]
        self.detected_at: dict[int, float] = {}  # thruster -> time [s]

    def update(self, t: float, prev_state: np.ndarray, prev_cmd: np.ndarray,
               state: np.ndarray, disturbance: np.ndarray) -> int | None:
        """Add the tick at time ``t`` (state ``state`` reached from ``prev_state`` under
        ``prev_cmd``); returns the thruster newly declared failed, else ``None``."""
        f = np.clip(np.asarray(prev_cmd, float), self.vessel.thrust_min, self.vessel.thrust_max)
        for i, v in self.failed.items():
            f[i] = v
        pred = rk4_single(np.asarray(prev_state, float), f, self._p,
                          np.asarray(disturbance, float), self.dt, 4)
        tau = self._m * (np.asarray(state[3:6], float) - pred[3:6]) / self.dt
        self._res.append((tau * self._wt, f))
        if len(self._res) < self.n or len(self.failed) >= 4:
            return None
        R = np.array([r for r, _ in self._res])  # (n, 3)
        F = np.array([c for _, c in self._res])  # (n, 4)
        total = float(np.sum(R * R))
        if total <= 0.0:
            return None
        best, best_frac, best_e = None, 0.0, 0.0
        for i in range(4):
            if i in self.failed:
                continue
            b = self._B[:, i] * self._wt
            e = R @ b / float(b @ b)  # (n,) thrust not delivered, per tick
            frac = 1.0 - float(np.sum((R - np.outer(e, b)) ** 2)) / total
            if frac > best_frac:
                best, best_frac, best_e = i, frac, e
        if best is None or best_frac < EXPLAINED:
            return None
        # tau = b_i (f_delivered - f_cmd): e_i is what was delivered beyond the command
        miss = float(np.mean(best_e))
        if abs(miss) <= self.threshold:
            return None
        # the thrust delivered now: the latest LATEST ticks (the window may straddle the onset)
        delivered = float(np.mean(F[-LATEST:, best] + best_e[-LATEST:]))
        if abs(delivered) < ZERO_BAND:
            delivered = 0.0
        self.failed[best] = delivered
        self.detected_at[best] = float(t)
        self._res.clear()
        return best
