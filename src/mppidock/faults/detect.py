"""Thruster fault detection from the model's prediction residual (docs/faults.md,
"Handling": the reference, the detection threshold, the hypotheses, the model selection,
the excitation rule and the confirmation counts are written out there).

Each tick the model (:func:`~mppidock.vessel.model.rk4_single`) predicts the velocity from
the previous state and the command, with a *reference* disturbance (the controller's
estimate of ``n + MIN_TICKS`` ticks before, **frozen** once the residual exceeds
:meth:`ThrusterFaultDetector.noise_threshold`: a *suspicion*); the residual body force
``tau = M (nu - nu_pred) / dt`` is what the model did not explain. Over the suspicion's
ticks (at most ``detect_window_s``) least-squares hypotheses are compared, forces and
moment weighed per newton of thrust (``b_i`` thruster ``i``'s column of ``B``, ``f_i`` its
command per tick): *none* (``tau_k = 0``), *lost* ``i`` (``-b_i f_ik``), *stuck* ``i``
(``b_i (v - f_ik)``), *reduced* ``i`` (``b_i (g - 1) f_ik``), a *re-fit* of a stuck
thruster's value, a *pair* ``i, j`` lost (``-(b_i f_ik + b_j f_jk)``) and the no-fault
*mismatch* (``alpha (B f_k) + beta (D nu_k) + c`` within the bounds below). They are ranked
by the Bayesian information criterion ``N log(SS / N + s0^2) + k log N`` (``s0 =
NOISE_FLOOR``); the best must explain ``EXPLAINED`` of the window and differ from the
bounded mismatch (``DISTINCT_N``, else it is *unresolved*), and is declared after
``CONFIRM`` consecutive ticks (``CONFIRM_MORE`` for a second fault, a pair or a re-fit;
``RELEASE`` whole windows for a weak first pair). After a diagnosis :attr:`reference` is
what the controller's disturbance estimate is reset to (docs/faults.md,
"Reconfiguration"). The compiled sums are in :mod:`mppidock.faults.detect_kernels`.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from mppidock.config import VesselParams
from mppidock.faults import detect_rules as rules
from mppidock.faults.boxlsq import box_lsq, mismatch_fits
from mppidock.faults.detect_kernels import (
    max_norm,
    predict_and_gain,
    signature,
    unexplainable,
    window_sums,
)
from mppidock.faults.window import Window, solve3
from mppidock.vessel.model import param_vector, thrust_matrix

# the mismatch fit's bounds: alpha, beta, the constant per axis
_MISMATCH_LIM = np.array([rules.ALPHA_MAX, rules.BETA_MAX] + [rules.OFFSET_MAX] * 3)
_EYE3 = np.eye(3)
_EYE_BLOCKS: dict = {}  # ticks n -> the (3 n, 3) identity blocks of the mismatch design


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
        self.n = max(rules.MIN_TICKS, int(round(window_s / dt)))
        self.lag = self.n + rules.MIN_TICKS  # ticks the quiet reference lags the estimate
        self._p = param_vector(vessel)
        self._B = thrust_matrix(vessel)
        self._m = np.array([vessel.m11, vessel.m22, vessel.m33])
        self._d = np.array([vessel.d11, vessel.d22, vessel.d33])
        # the residual per axis in newtons of one thruster's worth (the moment over the arm)
        self._wt = 1.0 / np.array([1.0, 1.0, max(vessel.thruster_arm_a,
                                                 vessel.thruster_arm_b) / 2])
        self._Bw = self._B * self._wt[:, None]  # (3, 4) weighted columns
        # each column as diagnose uses it (a view of _Bw) and its squared norm (b @ b: the
        # same array each time, so the same number)
        self._cols = [self._Bw[:, i] for i in range(4)]
        self._bb = np.array([float(b @ b) for b in self._cols])
        self._pairs: dict = {}  # live thrusters -> (pairs, pi, pj)
        self._unit = np.linalg.pinv(self._B)  # (4, 3): thrust giving a unit body force
        self.reset()

    def reset(self) -> None:
        self._res = Window(self.n)  # tau (3,) weighted, cmd (4,), D nu (3,) per tick
        # the controller's disturbance estimates of the last LAG ticks
        self._dist: deque = deque(maxlen=self.lag)
        self._ref: np.ndarray | None = None  # frozen reference during a suspicion
        self._suspect_ticks = 0
        self._streak: tuple | None = None  # (hypothesis key, consecutive ticks)
        self._ms = 0.0  # mean square of the residual's norm on quiet ticks [N^2]
        self._quiet_n = 0  # quiet ticks seen (for the unbiased RMS)
        self.reference: np.ndarray | None = None  # after a diagnosis: reset the estimate to
        self.failed: dict[int, float] = {}  # stuck thruster -> delivered thrust [N]
        self.gains: dict[int, float] = {}  # reduced thruster -> delivered fraction
        self.detected_at: dict[int, float] = {}  # thruster -> time [s]
        self.refits = 0  # times a failed thruster's stuck value was fitted again
        self.diagnoses = 0  # diagnoses (new faults and re-fits): each sets reference
        self._last_h: tuple | None = None  # last_hypothesis, once diagnosed
        self._last_window: tuple | None = None  # a window whose diagnosis waits for it

    @property
    def faulty(self) -> list[int]:
        """Every thruster declared failed (stuck or reduced), sorted."""
        return sorted(set(self.failed) | set(self.gains))

    def delivered(self, cmd: np.ndarray) -> np.ndarray:
        """What the thrusters deliver for ``cmd`` (4,) as the detector knows them."""
        # np.clip's numbers (NaN kept), without its dispatch
        f = np.minimum(np.maximum(np.asarray(cmd, float), self.vessel.thrust_min),
                       self.vessel.thrust_max)
        for i, g in self.gains.items():
            f[i] *= g
        for i, v in self.failed.items():
            f[i] = v
        return f

    # ------------------------------------------------------------------ the diagnosis
    def diagnose(self, R: np.ndarray, F: np.ndarray, Dn: np.ndarray) -> tuple | None:
        """The best hypothesis for a window of weighted residuals ``R`` (n, 3), delivered
        commands ``F`` (n, 4) and weighted damping forces ``Dn`` (n, 3) as known now:
        ``(kind, thrusters, parameter, explained, missing)`` with ``kind`` one of ``none``,
        ``mismatch``, ``lost``, ``stuck``, ``reduced``, ``refit``, ``pair``, ``unresolved`` (a
        fault the bounded mismatch reproduces too: the window cannot tell); ``None`` for an
        empty residual. Pure: no state is changed."""
        R = np.ascontiguousarray(R, dtype=float)
        F = np.ascontiguousarray(F, dtype=float)
        Dn = np.ascontiguousarray(Dn, dtype=float)
        N = R.size
        n_t = R.shape[0]
        # the nuisance, bounded: alpha B f + beta D nu + c (c a constant body force: what
        # the reference disturbance is off by while the observer follows a mismatch)
        Bf = F @ self._Bw.T
        # The bounded fit's value only where it can matter: first the unbounded least
        # squares' residual, which no bounded fit can beat (a lower bound, less a 1e-9
        # relative margin for rounding); the bounded one below when the mismatch could
        # come first on it, or the winner's residual is not below it (the "unresolved"
        # test). Elsewhere the outcome is the same with either value.
        A = self._mismatch_design(Bf, Dn)
        ss_low, c2, alpha, mis_left = self._window_fits(R, A)
        # alpha B f + beta D nu alone (no constant): what a reduced thruster must beat
        a2 = min(max(float(c2[0]), -rules.ALPHA_MAX), rules.ALPHA_MAX)
        b2 = min(max(float(c2[1]), -rules.BETA_MAX), rules.BETA_MAX)
        # The products through BLAS here (numpy's: R @ b, proj @ proj, f @ f, proj @ f),
        # every other sum compiled in _window_sums with numpy's elementwise operations and
        # summation order: the numbers of the plain numpy formulation (tested).
        skip = np.zeros(4, dtype=np.bool_)
        P = np.zeros((4, n_t))
        pp = np.zeros(4)
        g1 = np.full(4, math.nan)
        for i in range(4):
            if i in self.gains:
                skip[i] = True
                continue
            proj = R @ self._cols[i] / self._bb[i]  # thrust delivered beyond the known one
            P[i] = proj
            pp[i] = float(proj @ proj)
            fi = F[:, i]
            ff = float(fi @ fi)
            if i not in self.failed and ff > 1e-9:
                g1[i] = float(proj @ fi) / ff
        pl, pi, pj = self._live_pairs()
        (total, ss_mis, v_, dev_, ss_s_, ss_l_, miss_v, miss_0, ss_r_, miss_r, ss_p,
         miss_p) = window_sums(R, F, Dn, Bf, self._Bw, a2, b2, P, pp, self._bb, g1, skip,
                                pi, pj)
        if total <= 1e-12:
            return None
        floor = rules.NOISE_FLOOR ** 2
        log_n = math.log(N)
        log = math.log

        hyps = [("none", (), 0.0, total, 0, 0.0)]  # (kind, thrusters, par, SS, k, missing)
        i_mis = len(hyps)
        hyps.append(("mismatch", (), math.nan, ss_low, 5, 0.0))
        for i in range(4):
            if skip[i]:
                continue
            # stuck: proj = v - f  ->  v = mean(proj + f)
            v = float(v_[i])
            if i in self.failed:  # a failed thruster: only its value is fitted again
                hyps.append(("refit", (i,), v, float(ss_s_[i]), 1, float(miss_v[i])))
                continue
            # lost unless the stuck value is clearly not zero: beyond the zero band and
            # STUCK_T standard errors (of the thrust it delivers, over the window's ticks)
            var = max(float(dev_[i]) / max(n_t - 1, 1), rules.NOISE_FLOOR ** 2)
            if abs(v) > rules.ZERO_BAND and n_t * v * v > rules.STUCK_T ** 2 * var:
                hyps.append(("stuck", (i,), v, float(ss_s_[i]), 1, float(miss_v[i])))
            else:
                hyps.append(("lost", (i,), 0.0, float(ss_l_[i]), 0, float(miss_0[i])))
            g = float(g1[i])
            # below LOST_GAIN the lost hypothesis stands for it; above REDUCED_MAX it
            # delivers (about) what it is told
            if g == g and rules.LOST_GAIN <= 1.0 + g <= rules.REDUCED_MAX:
                hyps.append(("reduced", (i,), 1.0 + g, float(ss_r_[i]), 1, float(miss_r[i])))
        for k, (i, j) in enumerate(pl):
            hyps.append(("pair", (i, j), 0.0, float(ss_p[k]), 0, float(miss_p[k])))
        # ranked by the criterion (each hypothesis' value once; sorted, stable, as the
        # hypotheses themselves were: the same first one, NaN or not)
        # the criterion N log(SS / N + s0^2) + k log N
        keys = [N * log(max(h[3], 0.0) / N + floor) + h[4] * log_n for h in hyps]
        best = hyps[sorted(range(len(hyps)), key=keys.__getitem__)[0]]
        ss_nuis = ss_low
        if best[0] == "mismatch" or (best[0] != "none" and best[3] >= ss_low):
            ss_nuis = float(np.sum(mis_left ** 2))
            hyps[i_mis] = ("mismatch", (), alpha, ss_nuis, 5, 0.0)
            keys[i_mis] = N * log(max(ss_nuis, 0.0) / N + floor) + 5 * log_n
            best = hyps[sorted(range(len(hyps)), key=keys.__getitem__)[0]]
        return self._verdict(best, total, ss_mis, ss_nuis, F, A, n_t)

    def _verdict(self, best: tuple, total: float, ss_mis: float, ss_nuis: float,
                 F: np.ndarray, A: np.ndarray, n_t: int) -> tuple:
        """The diagnosis ``(kind, thrusters, parameter, explained, missing)`` from the
        best-ranked hypothesis ``best`` of a window of residual energy ``total`` (``ss_mis``
        left by the mismatch fit, ``ss_nuis`` by the bounded nuisance; ``F`` the delivered
        commands, ``A`` the mismatch design, ``n_t`` the window's ticks)."""
        kind, thr, par, ss, _, miss = best
        explained = 1.0 - ss / total
        if kind == "stuck" and abs(par) < rules.ZERO_BAND:
            kind, par = "lost", 0.0
        if kind == "reduced" and par < rules.LOST_GAIN:
            kind, par = "lost", 0.0
        if kind == "reduced" and explained < 1.0 - ss_mis / total + rules.MARGIN:
            kind = "mismatch"  # a single thruster's share, or the whole plant's thrust
        if kind not in ("none", "mismatch") and ss >= ss_nuis:
            # the fault wins only by its fewer parameters, and its own signature over the
            # window is one the (bounded) mismatch reproduces too: the window cannot tell
            # this fault from a healthy plant that is not the model (commands too small or
            # too steady on the suspected thruster); wait for more excitation
            sig = self._signature(kind, thr, par, F)
            _, sig_left = self._mismatch_left(sig, A)
            if math.sqrt(float(np.sum(sig_left ** 2)) / n_t) <= rules.DISTINCT_N:
                kind = "unresolved"
        return kind, thr, par, explained, miss

    def _live_pairs(self) -> tuple:
        """The pairs of thrusters not known failed or reduced: ``(pairs, first, second)``."""
        live = tuple(i for i in range(4) if i not in self.failed and i not in self.gains)
        pairs = self._pairs.get(live)
        if pairs is None:
            pl = [(live[a], live[c]) for a in range(len(live))
                  for c in range(a + 1, len(live))]
            pairs = self._pairs[live] = (pl, np.array([p[0] for p in pl], dtype=np.int64),
                                         np.array([p[1] for p in pl], dtype=np.int64))
        return pairs

    @property
    def last_hypothesis(self) -> tuple | None:
        """``(kind, thrusters, parameter)`` of the last window diagnosed (``None``: none
        yet, or an empty residual). A window no fault could explain is diagnosed only
        when this is read (with the failed and reduced thrusters of its tick)."""
        if self._last_window is not None:
            R, F, Dn, failed, gains = self._last_window
            known = self.failed, self.gains
            self.failed, self.gains = failed, gains
            try:
                h = self.diagnose(R, F, Dn)
            finally:
                self.failed, self.gains = known
            self._last_h, self._last_window = (None if h is None else h[:3]), None
        return self._last_h

    @staticmethod
    def _mismatch_design(Bf: np.ndarray, Dn: np.ndarray) -> np.ndarray:
        """The mismatch hypothesis' design matrix ``(3 n, 5)`` for weighted thrust forces
        ``Bf`` and damping forces ``Dn`` ``(n, 3)``: columns alpha, beta and the constant
        body force per axis."""
        n = Bf.shape[0]
        A = np.empty((3 * n, 5))
        A[:, 0] = Bf.ravel()
        A[:, 1] = Dn.ravel()
        block = _EYE_BLOCKS.get(n)
        if block is None:  # the constant: the identity once per tick
            block = _EYE_BLOCKS[n] = _EYE3.reshape(1, 3, 3).repeat(n, axis=0).reshape(3 * n, 3)
        A[:, 2:] = block
        return A

    def _window_fits(self, X: np.ndarray, A: np.ndarray) -> tuple:
        """The window's least-squares fits for the design ``A`` (:meth:`_mismatch_design`)
        and residual ``X`` (n, 3), from one QR (mppidock.faults.boxlsq.mismatch_fits):
        ``(ss_low, c2, alpha, left)``: a lower bound of what the bounded mismatch leaves
        (the unbounded fit's residual less 1e-9 of it, its rounding), the unbounded fit of
        the first two columns (alpha, beta without the constant), and the bounded fit's
        alpha and what it leaves (n, 3). Where ``A``'s columns are dependent (a window of
        constant commands and no motion) the two unbounded fits are numpy's minimum-norm
        least squares."""
        b = X.ravel()
        full, ss, c2, coef = mismatch_fits(A, b, -_MISMATCH_LIM, _MISMATCH_LIM)
        if not full:
            coef_u, *_ = np.linalg.lstsq(A, b, rcond=None)
            r = b - A @ coef_u
            ss = float(r @ r)
            c2, *_ = np.linalg.lstsq(A[:, :2], b, rcond=None)
        left = X - (A @ coef).reshape(X.shape[0], 3)
        return float(ss) * (1.0 - 1e-9), c2, float(coef[0]), left

    def _mismatch_left(self, X: np.ndarray, A: np.ndarray) -> tuple[float, np.ndarray]:
        """The bounded mismatch hypothesis ``alpha B f + beta D nu + c`` (design ``A``,
        :meth:`_mismatch_design`) fitted to a window ``X`` (n, 3): ``(alpha, what is left
        (n, 3))``. Bounded least squares (``|alpha| <= ALPHA_MAX``, ``|beta| <= BETA_MAX``,
        ``|c| <= OFFSET_MAX`` per axis: a clipped unbounded fit could leave more than no
        fit at all), solved exactly (mppidock.faults.boxlsq; it replaced scipy's
        lsq_linear, iterative TRF, ~2-4 ms a call and up to 1e-9 of the residual short of
        the optimum: docs/faults.md, "Cost")."""
        coef = box_lsq(A, X.ravel(), -_MISMATCH_LIM, _MISMATCH_LIM)
        return float(coef[0]), X - (A @ coef).reshape(X.shape[0], 3)

    def _signature(self, kind: str, thr: tuple, par: float, F: np.ndarray) -> np.ndarray:
        """The weighted residual (n, 3) hypothesis ``kind`` of thrusters ``thr`` with
        parameter ``par`` predicts for delivered commands ``F`` (n, 4): per thruster the
        thrust it does not deliver (``par - f`` stuck or re-fitted, ``(par - 1) f``
        reduced, ``-f`` lost or a pair) along its column, summed (:func:`signature`)."""
        mode = 0 if kind in ("stuck", "refit") else 1 if kind == "reduced" else 2
        return signature(np.ascontiguousarray(F, dtype=float), self._Bw,
                          np.array(thr, dtype=np.int64), float(par), mode)

    def _body_force(self, x0, f, ref, pred, nu) -> np.ndarray:
        """The constant body force (3,) over the tick that explains ``nu - pred``: the
        step's linearised input gain ``G = d nu(dt) / d tau`` (three more steps, each with
        a unit force along one axis, put on the thrusters by ``pinv(B)``) inverted. Not
        ``M / dt``: damping and the Coriolis coupling take up part of a force within the
        tick (a yaw moment by ``d33 dt / (2 m33)`` = 4.5 %; the stuck values fitted with
        ``M / dt`` came out 3-7 % short)."""
        _, G = predict_and_gain(x0, f, self._p, ref, self.dt, self._unit)
        return np.linalg.solve(G, nu - pred[3:6])

    def noise_threshold(self) -> float:
        """The detection threshold now [N]: ``SUSPECT_K`` times the quiet residual's RMS
        (its exponential average corrected for its start at zero), within
        ``[THRESHOLD_FLOOR, threshold]``; ``threshold`` until ``NOISE_MIN_TICKS`` quiet
        ticks have been seen. With navigation from sensors the RMS is 0.2-1 N and this is
        ``threshold``."""
        if self._quiet_n < rules.NOISE_MIN_TICKS:
            return self.threshold
        ms = self._ms / (1.0 - (1.0 - 1.0 / rules.NOISE_TAU) ** self._quiet_n)
        return min(self.threshold, max(rules.THRESHOLD_FLOOR, rules.SUSPECT_K * math.sqrt(ms)))

    def _qualifies(self, h: tuple | None, threshold: float | None = None) -> bool:
        threshold = self.noise_threshold() if threshold is None else threshold
        if h is None or h[0] in ("none", "mismatch", "unresolved"):
            return False
        return h[3] >= rules.EXPLAINED and h[4] > threshold

    # ------------------------------------------------------------------ per tick
    def update(self, t: float, prev_state: np.ndarray, prev_cmd: np.ndarray,
               state: np.ndarray, disturbance: np.ndarray) -> int | None:
        """Add the tick at time ``t`` (state ``state`` reached from ``prev_state`` under
        ``prev_cmd``, with the controller's disturbance estimate ``disturbance``); returns
        the thruster newly declared failed, else ``None``."""
        f = self.delivered(prev_cmd)
        x0 = np.ascontiguousarray(prev_state, dtype=float)
        self._dist.append(np.array(disturbance, dtype=float))
        ref = self._ref if self._ref is not None else self._dist[0]
        # the prediction and _body_force's gain in one compiled call (the same numbers)
        pred, G = predict_and_gain(x0, f, self._p, ref, self.dt, self._unit)
        tau = solve3(G, np.asarray(state[3:6], float) - pred[3:6])
        wtau = tau * self._wt
        if len(self.gains) + len(self.failed) >= 4 and len(self.faulty) >= 4:
            return None
        thr = self.noise_threshold()
        if self._ref is None:
            # np.linalg.norm of a vector: the square root of its dot with itself
            norm = math.sqrt(float(wtau.dot(wtau)))
            if norm <= max(thr, rules.SUSPECT_K * math.sqrt(self._ms)):
                self._ms += (norm * norm - self._ms) / rules.NOISE_TAU
                self._quiet_n += 1
                return None  # quiet
            self._ref = ref.copy()  # a suspicion: freeze the reference from before it
            self._res.clear()
            self._suspect_ticks = 0
            self._streak = None
        self._res.append(wtau, f, self._d * x0[3:6] * self._wt)
        self._suspect_ticks += 1
        if len(self._res) < rules.MIN_TICKS:
            return None
        R, F, Dn = self._res.arrays()
        skip = np.array([i in self.gains for i in range(4)])
        _, pi, pj = self._live_pairs()
        if unexplainable(R, F, self._Bw, self._bb, skip, pi, pj, rules.EXPLAINED):
            # no fault hypothesis can explain EXPLAINED of it: whichever diagnosis wins,
            # it does not qualify (the diagnosis itself only if last_hypothesis is read)
            h = None
            self._last_window = (R.copy(), F.copy(), Dn.copy(), dict(self.failed),
                                 dict(self.gains))
        else:
            h = self.diagnose(R, F, Dn)
            self._last_h, self._last_window = (None if h is None else h[:3]), None
        if not self._qualifies(h, thr):
            self._streak = None
            quiet = max_norm(R) <= thr
            if quiet and len(self._res) >= self.n or self._suspect_ticks >= rules.RELEASE * self.n:
                self._ref = None  # nothing there, or nothing a fault explains: drop it
                self._res.clear()
            return None
        key = (h[0], h[1])
        count = self._streak[1] + 1 if self._streak and self._streak[0] == key else 1
        self._streak = (key, count)
        more = bool(self.faulty) or h[0] in ("refit", "pair")
        if more and h[4] <= max(self.threshold, rules.SECOND_MIN_N):
            if h[0] == "pair" and not self.faulty:
                # a first pair asked for little thrust: declared once it has been the best
                # for RELEASE whole windows in a row (the streak is kept)
                if count < rules.RELEASE * self.n:
                    return None
            else:
                self._streak = None  # too little thrust missing to end the docking on
                return None
        need = rules.CONFIRM_MORE if more else rules.CONFIRM
        if count < need or (more and len(self._res) < self.n):
            return None
        kind, thr, par = h[0], h[1], h[2]
        vmin, vmax = self.vessel.thrust_min, self.vessel.thrust_max
        new = None
        if kind == "refit":
            stuck_at = float(np.clip(par, vmin, vmax))
            self.failed[thr[0]] = 0.0 if abs(par) < rules.ZERO_BAND else stuck_at
            self.refits += 1
        else:
            for i in thr:
                if kind == "stuck":
                    self.failed[i] = float(np.clip(par, vmin, vmax))
                elif kind == "reduced":
                    self.gains[i] = float(np.clip(par, 0.0, 1.0))
                else:  # lost, pair
                    self.failed[i] = 0.0
                self.detected_at[i] = float(t)
            new = thr[0]
        # the reference the controller's estimate restarts from; the window starts anew
        self.reference = self._ref.copy()
        self.diagnoses += 1
        self._dist.clear()
        self._dist.append(self.reference.copy())
        self._ref = None
        self._res.clear()
        self._streak = None
        return new
