"""Thruster fault detection from the model's prediction residual (docs/faults.md).

Each tick the model (:func:`~mppidock.vessel.model.rk4_single`, with the controller's
disturbance estimate of one window and ``LATEST`` ticks before, from before the observer
began to absorb a new fault) predicts the velocity from the previous state and the command; the
residual body force ``tau = M (nu - nu_pred) / dt`` is what the model did not explain.
Over a sliding window (``detect_window_s``) the detector compares hypotheses, each a
least-squares fit with one parameter per thruster ``i`` (``b_i`` its column of ``B``,
``f_i`` its command per tick, axes weighed per newton of thrust):

* *stuck* ``i``: ``tau_k = b_i (v - f_ik)``, the thruster delivers a constant ``v``
  (zero: lost);
* *reduced* ``i``: ``tau_k = b_i (g - 1) f_ik``, it delivers a fraction ``g`` of the command;
* *stuck again* for a thruster already declared stuck: its value is re-fitted (when the
  first fit was off, e.g. the observer had taken up part of the fault), no new fault;
* *pair* ``i, j``: ``tau_k = -(b_i f_ik + b_j f_jk)``, two thrusters lost at once (no
  parameter; taken when it explains ``PAIR_MARGIN`` more than the best single);
* *mismatch* (no fault, the nuisance): ``tau_k = alpha (B f_k) + beta (D nu_k)``, a plant
  heavier / lighter, more / less damped or with other thrust than the model (two
  parameters shared by all axes).

A thruster is declared failed when its best hypothesis explains at least ``EXPLAINED`` of
the window's residual energy, ``MARGIN`` more than the mismatch hypothesis, and the thrust
it did not deliver averages more than ``detect_threshold_n``. The window may straddle the
fault's onset, so the kind (stuck or reduced) and its ``v`` or ``g`` are then fitted on the
latest ``LATEST`` ticks alone; that is what the controller assumes the thruster
delivers (:attr:`failed`, :attr:`gains`). The window is short because the disturbance
observer absorbs a lasting residual within ~2 s.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from mppidock.config import VesselParams
from mppidock.vessel.model import param_vector, rk4_single, thrust_matrix

EXPLAINED = 0.8  # -, share of the window's residual energy a fault hypothesis must explain
MARGIN = 0.15  # -, and this much more than the mismatch hypothesis
ZERO_BAND = 0.5  # N, a stuck value this close to zero is taken as zero
LATEST = 4  # ticks the failed thruster's kind and value are fitted on
LOST_GAIN = 0.25  # -, a reduced thruster delivering less than this share is taken as lost
PAIR_MARGIN = 0.05  # -, two lost thrusters must explain this much more than the best single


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
        self._d = np.array([vessel.d11, vessel.d22, vessel.d33])
        # the residual per axis in newtons of one thruster's worth (the moment over the arm)
        self._wt = 1.0 / np.array([1.0, 1.0, max(vessel.thruster_arm_a,
                                                 vessel.thruster_arm_b) / 2])
        self.reset()

    def reset(self) -> None:
        self._res: deque = deque(maxlen=self.n)  # (tau (3,) weighted, cmd (4,), D nu (3,))
        # the controller's disturbance estimates of the last window and LATEST ticks: the
        # prediction uses the oldest, from before the observer began to absorb a new fault
        self._dist: deque = deque(maxlen=self.n + LATEST)
        self.failed: dict[int, float] = {}  # stuck thruster -> delivered thrust [N]
        self.gains: dict[int, float] = {}  # reduced thruster -> delivered fraction
        self.detected_at: dict[int, float] = {}  # thruster -> time [s]
        self.refits = 0  # times a failed thruster's stuck value was fitted again

    @property
    def faulty(self) -> list[int]:
        """Every thruster declared failed (stuck or reduced), sorted."""
        return sorted(set(self.failed) | set(self.gains))

    def delivered(self, cmd: np.ndarray) -> np.ndarray:
        """What the thrusters deliver for ``cmd`` (4,) as the detector knows them."""
        f = np.clip(np.asarray(cmd, float), self.vessel.thrust_min, self.vessel.thrust_max)
        for i, g in self.gains.items():
            f[i] *= g
        for i, v in self.failed.items():
            f[i] = v
        return f

    def update(self, t: float, prev_state: np.ndarray, prev_cmd: np.ndarray,
               state: np.ndarray, disturbance: np.ndarray) -> int | None:
        """Add the tick at time ``t`` (state ``state`` reached from ``prev_state`` under
        ``prev_cmd``); returns the thruster newly declared failed, else ``None``."""
        f = self.delivered(prev_cmd)
        x0 = np.asarray(prev_state, float)
        self._dist.append(np.array(disturbance, dtype=float))
        pred = rk4_single(x0, f, self._p, self._dist[0], self.dt, 4)
        tau = self._m * (np.asarray(state[3:6], float) - pred[3:6]) / self.dt
        self._res.append((tau * self._wt, f, self._d * x0[3:6] * self._wt))
        if len(self._res) < self.n or len(self.faulty) >= 4:
            return None
        R = np.array([r for r, _, _ in self._res])  # (n, 3)
        F = np.array([c for _, c, _ in self._res])  # (n, 4)
        Dn = np.array([d for _, _, d in self._res])  # (n, 3)
        total = float(np.sum(R * R))
        if total <= 1e-12:
            return None
        # the nuisance: alpha B f + beta D nu
        Bf = (F @ self._B.T) * self._wt
        A = np.column_stack([Bf.ravel(), Dn.ravel()])
        coef, *_ = np.linalg.lstsq(A, R.ravel(), rcond=None)
        mism = 1.0 - float(np.sum((R.ravel() - A @ coef) ** 2)) / total
        best = None  # (explained, thruster, kind, parameter, mean missing thrust)
        for i in range(4):
            if i in self.gains:
                continue
            b = self._B[:, i] * self._wt
            bb = float(b @ b)
            proj = R @ b / bb  # (n,) thrust delivered beyond the command, per tick
            fi = F[:, i]
            # stuck: proj = v - f  ->  v = mean(proj + f)
            v = float(np.mean(proj + fi))
            miss_s = v - fi
            frac_s = 1.0 - float(np.sum((R - np.outer(miss_s, b)) ** 2)) / total
            # reduced: proj = (g - 1) f
            ff = float(fi @ fi)
            g1 = float(proj @ fi) / ff if ff > 1e-9 else 0.0
            miss_r = g1 * fi
            frac_r = 1.0 - float(np.sum((R - np.outer(miss_r, b)) ** 2)) / total
            hyps = [(frac_s, "stuck", v, miss_s)]
            if i not in self.failed:  # a failed thruster: only its stuck value is re-fitted
                hyps.append((frac_r, "reduced", 1.0 + g1, miss_r))
            for frac, kind, par, miss in hyps:
                if best is None or frac > best[0]:
                    best = (frac, i, kind, par, float(np.mean(np.abs(miss))))
        # two thrusters lost at once: no parameter, the residual is -(b_i f_i + b_j f_j)
        live = [i for i in range(4) if i not in self.failed and i not in self.gains]
        pair = None
        if best is not None and best[1] in self.failed:
            live = []  # a re-fit of a failed thruster explains it first
        for a in range(len(live)):
            for c in range(a + 1, len(live)):
                i, j = live[a], live[c]
                bi, bj = self._B[:, i] * self._wt, self._B[:, j] * self._wt
                model = -(np.outer(F[:, i], bi) + np.outer(F[:, j], bj))
                frac = 1.0 - float(np.sum((R - model) ** 2)) / total
                miss = float(np.mean(np.abs(F[:, i]) + np.abs(F[:, j])))
                if pair is None or frac > pair[0]:
                    pair = (frac, i, j, miss)
        if (pair is not None and pair[0] >= EXPLAINED and pair[0] >= mism + MARGIN
                and pair[0] > (best[0] if best else 0.0) + PAIR_MARGIN
                and pair[3] > self.threshold):
            for i in pair[1:3]:
                self.failed[i] = 0.0
                self.detected_at[i] = float(t)
            self._res.clear()
            return pair[1]
        if best is None:
            return None
        frac, i, kind, par, miss = best
        if frac < EXPLAINED or frac < mism + MARGIN or miss <= self.threshold:
            return None
        if i in self.failed:
            # the failed thruster's value was off (fitted while the observer took up part
            # of the fault): re-fitted, not a new fault
            self.failed[i] = 0.0 if abs(par) < ZERO_BAND else float(
                np.clip(par, self.vessel.thrust_min, self.vessel.thrust_max))
            self.refits += 1
            self._res.clear()
            return None
        # the window may straddle the onset: what the thruster delivers now, and how (stuck
        # or reduced), from the latest LATEST ticks alone
        b = self._B[:, i] * self._wt
        proj = R[-LATEST:] @ b / float(b @ b)
        fi = F[-LATEST:, i]
        v = float(np.mean(proj + fi))
        err_s = float(np.sum((proj + fi - v) ** 2))
        ff = float(fi @ fi)
        g = 1.0 + (float(proj @ fi) / ff if ff > 1e-9 else 0.0)
        err_r = float(np.sum((proj + fi - g * fi) ** 2))
        kind, par = ("stuck", v) if err_s <= err_r or ff <= 1e-9 else ("reduced", g)
        if kind == "stuck":
            self.failed[i] = 0.0 if abs(par) < ZERO_BAND else float(
                np.clip(par, self.vessel.thrust_min, self.vessel.thrust_max))
        else:
            self.gains[i] = float(np.clip(par, 0.0, 1.0))
            if self.gains[i] < LOST_GAIN:  # delivers (almost) nothing: lost
                del self.gains[i]
                self.failed[i] = 0.0
        self.detected_at[i] = float(t)
        self._res.clear()
        return i
