"""Thruster fault detection from the model's prediction residual (docs/faults.md).

Each tick the model (:func:`~mppidock.vessel.model.rk4_single`) predicts the velocity from
the previous state and the command, with a *reference* disturbance; the residual body force
``tau = M (nu - nu_pred) / dt`` is what the model did not explain. The reference is the
controller's disturbance estimate of ``n + MIN_TICKS`` ticks before (older than a fault's
first effect) while the residual is quiet, and it is **frozen** from the first tick whose
residual exceeds the detection threshold (:meth:`ThrusterFaultDetector.noise_threshold`:
``SUSPECT_K`` times the quiet residual's RMS within ``[THRESHOLD_FLOOR,
detect_threshold_n]``) and ``SUSPECT_K`` times the RMS of the quiet ticks' residual (the
noise of the navigation estimate: docs/navigation.md), a *suspicion*: from
then on the disturbance observer's growing absorption of the fault (docs/mppi.md) cannot
bias the fit. The suspicion's ticks (at most ``detect_window_s``) are the diagnosis
window; over it the detector compares hypotheses, least-squares fits with forces and
moment weighed per newton of thrust (``b_i`` thruster ``i``'s column of ``B``, ``f_i`` its
command per tick):

* *none*: ``tau_k = 0`` (no parameter: the residual is noise);
* *lost* ``i``: ``tau_k = -b_i f_ik`` (no parameter);
* *stuck* ``i``: ``tau_k = b_i (v - f_ik)``, it delivers a constant ``v`` (one parameter);
* *reduced* ``i``: ``tau_k = b_i (g - 1) f_ik``, it delivers a share ``g`` (one parameter);
* *re-fit* of a thruster already declared stuck: its value fitted again (one parameter);
* *pair* ``i, j`` lost at once: ``tau_k = -(b_i f_ik + b_j f_jk)`` (no parameter);
* *mismatch* (no fault, the nuisance): ``tau_k = alpha (B f_k) + beta (D nu_k) + c``, a
  plant heavier or more damped, or with other thrust, than the model (two parameters
  shared by all axes, within ``|alpha| <= ALPHA_MAX``, ``|beta| <= BETA_MAX``), and a
  constant body force ``c`` (three parameters, ``|c| <= OFFSET_MAX`` per axis: what the
  reference is off by while the observer follows such a mismatch).

The hypotheses are ranked by the Bayesian information criterion
``N log(SS / N + s0^2) + k log N`` (``N`` residual numbers, ``SS`` the sum of squared
residuals left, ``k`` parameters, ``s0 = NOISE_FLOOR`` a floor so that an exact fit does not
win by rounding). A thruster's *stuck* hypothesis replaces its *lost* one only when the
fitted ``v`` is beyond ``ZERO_BAND`` and ``STUCK_T`` standard errors from zero (the spread
of the thrust it delivered over the window): a stuck value that explains the window only a
little better than zero is taken as zero. The best hypothesis must explain ``EXPLAINED``
of the window's residual energy, a *reduced* one also ``MARGIN`` more than the mismatch (a
single thruster's share and a whole-plant thrust mismatch look alike when one thruster
does all the work), and the thrust not delivered must average more than
the detection threshold. A fault that leaves no less of the window unexplained than the
bounded mismatch, and whose own signature (the residual it predicts from the commands) that
mismatch reproduces within ``DISTINCT_N``, is *unresolved*: the window holds too little
change of the suspected thruster's command to tell the fault from a plant that is not the
model (docs/faults.md, "Excitation"), and nothing is declared. It is declared after it has
been the best for ``CONFIRM`` consecutive ticks (``CONFIRM_MORE`` once a fault is known, for
a pair or a re-fit, and then only over a full window and with more than ``SECOND_MIN_N`` not
delivered: a second fault ends the docking, so it needs more evidence). A pair as the first
fault with less than ``SECOND_MIN_N`` not delivered is declared when it has been the best,
qualifying hypothesis for ``RELEASE`` whole windows in a row (both sway thrusters lost near
the berth, asked for 0.2-0.9 N: the pair explained 100 % of every window for 6 s and was
never declared). After a diagnosis
the window is cleared and :attr:`reference` is what the controller's disturbance estimate
should be reset to (the absorbed fault removed: docs/faults.md, "Reconfiguration"). A
suspicion that no fault explains within ``RELEASE`` windows is dropped (the reference
follows the controller's estimate again).
"""

from __future__ import annotations

import math
from collections import deque

import numba
import numpy as np

from mppidock.config import VesselParams
from mppidock.faults.boxlsq import box_lsq, mismatch_fits
from mppidock.vessel.model import param_vector, rk4_single, thrust_matrix

EXPLAINED = 0.8  # -, share of the window's residual energy a fault hypothesis must explain
MARGIN = 0.15  # -, and a reduced thruster this much more than the mismatch hypothesis
ZERO_BAND = 0.5  # N, a fitted stuck value this close to zero is taken as zero
REDUCED_MAX = 0.9  # -, a share above this is no reduced thruster
LOST_GAIN = 0.25  # -, a reduced thruster delivering less than this share is taken as lost
STUCK_T = 3.0  # -, standard errors a fitted stuck value must be from zero (else: lost)
NOISE_FLOOR = 0.05  # N (per thruster), the residual's floor in the information criterion
MIN_TICKS = 4  # ticks of a suspicion before it is diagnosed
CONFIRM = 3  # consecutive ticks the same first fault must be the best hypothesis
CONFIRM_MORE = 6  # the same, for a fault while another is known (or a re-fit)
SUSPECT_K = 3.0  # -, a suspicion needs this many times the quiet residual's RMS too
NOISE_TAU = 100  # ticks, the time constant of that RMS (updated on quiet ticks)
# N: the least detection threshold. Where the quiet residual is small (the true state, or a
# plant that is the model) the threshold is SUSPECT_K x that residual's RMS, between this
# floor and ``detect_threshold_n``: sway thrusters lost while asked for 0.04-0.13 N, the
# residual exactly the loss, were not diagnosed within 2 s under the fixed 0.15 N (10 of
# the 13 thruster-loss episodes of the 50-per-family campaign that missed it:
# docs/faults.md, "Detection threshold"). The floor is the information criterion's noise
# floor: below it a residual counts as noise.
THRESHOLD_FLOOR = NOISE_FLOOR
NOISE_MIN_TICKS = 10  # quiet ticks before that RMS is trusted (until then the fixed one)
# N: the thrust a second fault, a pair or a re-fit must leave undelivered on average (a
# stale reference or a plant mismatch near the berth, where the commands are tenths of a
# newton, looked like both surge thrusters lost)
SECOND_MIN_N = 1.0
RELEASE = 3  # windows a suspicion no fault explains is kept before it is dropped
ALPHA_MAX = 0.5  # -, the mismatch hypothesis' thrust factor bound (a plant +-50 %)
BETA_MAX = 1.0  # -, its damping factor bound
# N (weighted, per axis): its constant's bound (a stuck thruster's push must not pass for a
# stale reference; the reference was off by 0.2-0.45 N under a 30 % plant mismatch)
OFFSET_MAX = 0.5
# N (weighted, RMS per tick): a fault's own signature over the window must differ this much
# from the best bounded mismatch fitted to it, else the window cannot tell the fault from a
# healthy plant that is not the model (under a 30 % heavier plant a thruster near the berth,
# commanded a steady 1.4-1.6 N, looked stuck at 1.67 N: its signature differed by 0.055 N;
# a thruster halved while commanded 3 N sines differs by 0.11-0.3 N within 0.4-1 s)
DISTINCT_N = 0.1
# the mismatch fit's bounds: alpha, beta, the constant per axis
_MISMATCH_LIM = np.array([ALPHA_MAX, BETA_MAX] + [OFFSET_MAX] * 3)
_EYE3 = np.eye(3)
_EYE_BLOCKS: dict = {}  # ticks n -> the (3 n, 3) identity blocks of the mismatch design


@numba.njit(cache=True)
def _pairwise_block(a: np.ndarray, lo: int, n: int) -> float:
    """numpy's pairwise summation of ``a[lo:lo + n]`` for ``n <= 128``: below 8 numbers one
    by one, else eight interleaved partial sums joined as a tree, the rest one by one."""
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[lo + i]
        return res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = 8
    m = n - n % 8
    while i < m:
        r0 += a[lo + i]
        r1 += a[lo + i + 1]
        r2 += a[lo + i + 2]
        r3 += a[lo + i + 3]
        r4 += a[lo + i + 4]
        r5 += a[lo + i + 5]
        r6 += a[lo + i + 6]
        r7 += a[lo + i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@numba.njit(cache=True)
def _pairwise(a: np.ndarray, lo: int, n: int) -> float:
    """numpy's pairwise summation of ``a[lo:lo + n]`` (``add.reduce`` of a contiguous
    float64 run): blocks of up to 128 (:func:`_pairwise_block`), a longer run halved at a
    multiple of 8 and the halves' sums added (no recursion: numba's cache does not keep
    recursive functions safely)."""
    if n <= 128:
        return _pairwise_block(a, lo, n)
    # the halving tree, walked with an explicit stack: (lo, n, state, left sum)
    stack_lo = np.empty(64, dtype=np.int64)
    stack_n = np.empty(64, dtype=np.int64)
    stack_left = np.empty(64)
    stack_state = np.empty(64, dtype=np.int64)
    top = 0
    stack_lo[0], stack_n[0], stack_state[0] = lo, n, 0
    result = 0.0
    while top >= 0:
        cl, cn, st = stack_lo[top], stack_n[top], stack_state[top]
        half = cn // 2
        half -= half % 8
        if cn <= 128:
            value = _pairwise_block(a, cl, cn)
            top -= 1
            # hand the value to the parent
            while True:
                if top < 0:
                    result = value
                    break
                if stack_state[top] == 1:  # its left half done: now the right
                    stack_left[top] = value
                    stack_state[top] = 2
                    pl, pn = stack_lo[top], stack_n[top]
                    ph = pn // 2
                    ph -= ph % 8
                    top += 1
                    stack_lo[top], stack_n[top], stack_state[top] = pl + ph, pn - ph, 0
                    break
                value = stack_left[top] + value  # both halves: left + right
                top -= 1
            continue
        if st == 0:
            stack_state[top] = 1
            top += 1
            stack_lo[top], stack_n[top], stack_state[top] = cl, half, 0
    return result


@numba.njit(cache=True)
def np_sum(a: np.ndarray) -> float:
    """``float(a.sum())`` of a contiguous float64 array ``a`` (1-D), the same number:
    numpy's reduction starts from its identity 0.0 and adds the pairwise sum."""
    return 0.0 + _pairwise(a, 0, a.shape[0])


@numba.njit(cache=True)
def _window_sums(R, F, Dn, Bf, Bw, a2, b2, P, pp, bb, g1, skip, pi, pj):
    """The sums of :meth:`ThrusterFaultDetector.diagnose` that need no BLAS, compiled:
    each the numpy expression's numbers (the same elementwise operations, summed as
    :func:`np_sum`). ``P`` (4, n) the projections ``R @ b_i / bb_i``, ``pp`` their squared
    norms, ``bb`` the columns' squared norms, ``g1`` the reduced fit's gain (NaN: none),
    ``skip`` thrusters not fitted (reduced), ``pi``, ``pj`` the pairs. Returns ``(total,
    ss_mis, v, dev, ss_s, ss_l, miss_v, miss_0, ss_r, miss_r, ss_p, miss_p)``."""
    n = R.shape[0]
    buf = np.empty(3 * n)
    total = _total(R, buf)
    for k in range(n):
        for c in range(3):
            e = (R[k, c] - a2 * Bf[k, c]) - b2 * Dn[k, c]
            buf[3 * k + c] = e * e
    ss_mis = 0.0 + _pairwise(buf, 0, 3 * n)
    v = np.zeros(4)
    dev = np.zeros(4)
    ss_s = np.zeros(4)
    ss_l = np.zeros(4)
    miss_v = np.zeros(4)
    miss_0 = np.zeros(4)
    ss_r = np.zeros(4)
    miss_r = np.zeros(4)
    pf = np.empty(n)
    tmp = np.empty(n)
    for i in range(4):
        if skip[i]:
            continue
        perp = total - bb[i] * pp[i]
        for k in range(n):
            pf[k] = P[i, k] + F[k, i]
        vi = (0.0 + _pairwise(pf, 0, n)) / n
        v[i] = vi
        for k in range(n):
            d = pf[k] - vi
            tmp[k] = d * d
        dev[i] = 0.0 + _pairwise(tmp, 0, n)
        ss_s[i] = perp + bb[i] * dev[i]
        for k in range(n):
            tmp[k] = pf[k] * pf[k]
        ss_l[i] = perp + bb[i] * (0.0 + _pairwise(tmp, 0, n))
        for k in range(n):
            tmp[k] = abs(vi - F[k, i])
        miss_v[i] = (0.0 + _pairwise(tmp, 0, n)) / n
        for k in range(n):
            tmp[k] = abs(F[k, i])
        miss_0[i] = (0.0 + _pairwise(tmp, 0, n)) / n
        g = g1[i]
        if g == g:  # not NaN: the reduced hypothesis is fitted
            for k in range(n):
                e = P[i, k] - g * F[k, i]
                tmp[k] = e * e
            ss_r[i] = perp + bb[i] * (0.0 + _pairwise(tmp, 0, n))
            for k in range(n):
                tmp[k] = abs(g * F[k, i])
            miss_r[i] = (0.0 + _pairwise(tmp, 0, n)) / n
    ss_p, miss_p = _pair_sums(R, F, Bw, pi, pj, buf, tmp)
    return total, ss_mis, v, dev, ss_s, ss_l, miss_v, miss_0, ss_r, miss_r, ss_p, miss_p


@numba.njit(cache=True)
def _total(R, buf):
    """``float((R * R).sum())`` of ``R`` (n, 3) (``buf`` (3 n,) scratch)."""
    n = R.shape[0]
    for k in range(n):
        for c in range(3):
            buf[3 * k + c] = R[k, c] * R[k, c]
    return 0.0 + _pairwise(buf, 0, 3 * n)


@numba.njit(cache=True)
def _max_norm(R) -> float:
    """``float(np.max(np.linalg.norm(R, axis=1)))`` of ``R`` (n, 3), n >= 1: each row's
    three squares summed in order (from numpy's 0.0, which adds nothing to a square) and
    rooted, the largest."""
    best = -np.inf
    for k in range(R.shape[0]):
        r = math.sqrt((R[k, 0] * R[k, 0] + R[k, 1] * R[k, 1]) + R[k, 2] * R[k, 2])
        if r > best or r != r:
            best = r
            if r != r:
                break
    return best


@numba.njit(cache=True)
def _pair_sums(R, F, Bw, pi, pj, buf, tmp):
    """The pair hypotheses' ``(ss_p, miss_p)``: what ``-(f_i b_i + f_j b_j)`` leaves of
    ``R`` and the thrust it says is missing per tick (numpy's numbers)."""
    n = R.shape[0]
    m = pi.shape[0]
    ss_p = np.zeros(m)
    miss_p = np.zeros(m)
    for q in range(m):
        i, j = pi[q], pj[q]
        for k in range(n):
            for c in range(3):
                e = R[k, c] - -(F[k, i] * Bw[c, i] + F[k, j] * Bw[c, j])
                buf[3 * k + c] = e * e
        ss_p[q] = 0.0 + _pairwise(buf, 0, 3 * n)
        for k in range(n):
            tmp[k] = abs(F[k, i]) + abs(F[k, j])
        miss_p[q] = (0.0 + _pairwise(tmp, 0, n)) / n
    return ss_p, miss_p


@numba.njit(cache=True)
def _unexplainable(R, F, Bw, bb, skip, pi, pj, explained):
    """True when no fault hypothesis of :meth:`ThrusterFaultDetector.diagnose` can explain
    ``explained`` of the window's residual energy (so none qualifies, whatever the
    ranking): a thruster's hypotheses leave at least the residual off its column, ``total
    - bb_i |proj_i|^2`` (each adds a non-negative sum to it), here ``|proj_i|^2`` summed
    in any order and held ``1e-6`` below the share (rounding is ~1e-15 of it); a pair's
    share exactly as diagnose computes it. False for a zero or non-finite residual."""
    n = R.shape[0]
    buf = np.empty(3 * n)
    tmp = np.empty(n)
    total = _total(R, buf)
    if not (total > 1e-12) or not np.isfinite(total):
        return False
    for i in range(4):
        if skip[i]:
            continue
        s = 0.0
        for k in range(n):
            d = (R[k, 0] * Bw[0, i] + R[k, 1] * Bw[1, i] + R[k, 2] * Bw[2, i]) / bb[i]
            s += d * d
        if not (bb[i] * s / total < explained - 1e-6):
            return False
    ss_p, _ = _pair_sums(R, F, Bw, pi, pj, buf, tmp)
    for q in range(ss_p.shape[0]):
        if not (1.0 - ss_p[q] / total < explained):
            return False
    return True


@numba.njit(cache=True, error_model="numpy")
def _predict_and_gain(x0, f, p, ref, dt, unit):
    """The tick's prediction ``rk4_single(x0, f, p, ref, dt, 4)`` (6,) and the input gain
    ``G`` (3, 3) of :meth:`ThrusterFaultDetector._body_force`: column ``j`` the velocity
    change of the same step with ``f + unit[:, j]``; the same calls as one by one."""
    pred = rk4_single(x0, f, p, ref, dt, 4)
    G = np.empty((3, 3))
    fj = np.empty(f.shape[0])
    for j in range(3):
        for i in range(f.shape[0]):
            fj[i] = f[i] + unit[i, j]
        x1 = rk4_single(x0, fj, p, ref, dt, 4)
        for c in range(3):
            G[c, j] = x1[3 + c] - pred[3 + c]
    return pred, G


@numba.njit(cache=True)
def _signature(F, Bw, thr, par, mode):
    """``sum_i outer(along_i, Bw[:, i])`` over the thrusters ``thr`` (starting from zeros,
    one thruster after the other, as ``np.zeros`` and ``+= np.outer`` add them), ``along_i``
    ``par - f_i`` (``mode`` 0), ``(par - 1) f_i`` (1) or ``-f_i`` (2)."""
    n = F.shape[0]
    sig = np.zeros((n, 3))
    for q in range(thr.shape[0]):
        i = thr[q]
        for k in range(n):
            if mode == 0:
                along = par - F[k, i]
            elif mode == 1:
                along = (par - 1.0) * F[k, i]
            else:
                along = -F[k, i]
            for c in range(3):
                sig[k, c] += along * Bw[c, i]
    return sig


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
        self.n = max(MIN_TICKS, int(round(window_s / dt)))
        self.lag = self.n + MIN_TICKS  # ticks the quiet reference lags the estimate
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
        self._res: deque = deque(maxlen=self.n)  # (tau (3,) weighted, cmd (4,), D nu (3,))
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
        a2 = min(max(float(c2[0]), -ALPHA_MAX), ALPHA_MAX)
        b2 = min(max(float(c2[1]), -BETA_MAX), BETA_MAX)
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
         miss_p) = _window_sums(R, F, Dn, Bf, self._Bw, a2, b2, P, pp, self._bb, g1, skip,
                                pi, pj)
        if total <= 1e-12:
            return None
        floor = NOISE_FLOOR ** 2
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
            var = max(float(dev_[i]) / max(n_t - 1, 1), NOISE_FLOOR ** 2)
            if abs(v) > ZERO_BAND and n_t * v * v > STUCK_T ** 2 * var:
                hyps.append(("stuck", (i,), v, float(ss_s_[i]), 1, float(miss_v[i])))
            else:
                hyps.append(("lost", (i,), 0.0, float(ss_l_[i]), 0, float(miss_0[i])))
            g = float(g1[i])
            # below LOST_GAIN the lost hypothesis stands for it; above REDUCED_MAX it
            # delivers (about) what it is told
            if g == g and LOST_GAIN <= 1.0 + g <= REDUCED_MAX:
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
        kind, thr, par, ss, _, miss = best
        explained = 1.0 - ss / total
        if kind == "stuck" and abs(par) < ZERO_BAND:
            kind, par = "lost", 0.0
        if kind == "reduced" and par < LOST_GAIN:
            kind, par = "lost", 0.0
        if kind == "reduced" and explained < 1.0 - ss_mis / total + MARGIN:
            kind = "mismatch"  # a single thruster's share, or the whole plant's thrust
        if kind not in ("none", "mismatch") and ss >= ss_nuis:
            # the fault wins only by its fewer parameters, and its own signature over the
            # window is one the (bounded) mismatch reproduces too: the window cannot tell
            # this fault from a healthy plant that is not the model (commands too small or
            # too steady on the suspected thruster); wait for more excitation
            sig = self._signature(kind, thr, par, F)
            _, sig_left = self._mismatch_left(sig, A)
            if math.sqrt(float(np.sum(sig_left ** 2)) / n_t) <= DISTINCT_N:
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
        reduced, ``-f`` lost or a pair) along its column, summed (:func:`_signature`)."""
        mode = 0 if kind in ("stuck", "refit") else 1 if kind == "reduced" else 2
        return _signature(np.ascontiguousarray(F, dtype=float), self._Bw,
                          np.array(thr, dtype=np.int64), float(par), mode)

    def _body_force(self, x0, f, ref, pred, nu) -> np.ndarray:
        """The constant body force (3,) over the tick that explains ``nu - pred``: the
        step's linearised input gain ``G = d nu(dt) / d tau`` (three more steps, each with
        a unit force along one axis, put on the thrusters by ``pinv(B)``) inverted. Not
        ``M / dt``: damping and the Coriolis coupling take up part of a force within the
        tick (a yaw moment by ``d33 dt / (2 m33)`` = 4.5 %; the stuck values fitted with
        ``M / dt`` came out 3-7 % short)."""
        _, G = _predict_and_gain(x0, f, self._p, ref, self.dt, self._unit)
        return np.linalg.solve(G, nu - pred[3:6])

    def noise_threshold(self) -> float:
        """The detection threshold now [N]: ``SUSPECT_K`` times the quiet residual's RMS
        (its exponential average corrected for its start at zero), within
        ``[THRESHOLD_FLOOR, threshold]``; ``threshold`` until ``NOISE_MIN_TICKS`` quiet
        ticks have been seen. With navigation from sensors the RMS is 0.2-1 N and this is
        ``threshold``."""
        if self._quiet_n < NOISE_MIN_TICKS:
            return self.threshold
        ms = self._ms / (1.0 - (1.0 - 1.0 / NOISE_TAU) ** self._quiet_n)
        return min(self.threshold, max(THRESHOLD_FLOOR, SUSPECT_K * math.sqrt(ms)))

    def _qualifies(self, h: tuple | None, threshold: float | None = None) -> bool:
        threshold = self.noise_threshold() if threshold is None else threshold
        if h is None or h[0] in ("none", "mismatch", "unresolved"):
            return False
        return h[3] >= EXPLAINED and h[4] > threshold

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
        pred, G = _predict_and_gain(x0, f, self._p, ref, self.dt, self._unit)
        tau = np.linalg.solve(G, np.asarray(state[3:6], float) - pred[3:6])
        wtau = tau * self._wt
        entry = (wtau, f, self._d * x0[3:6] * self._wt)
        if len(self.gains) + len(self.failed) >= 4 and len(self.faulty) >= 4:
            return None
        thr = self.noise_threshold()
        if self._ref is None:
            # np.linalg.norm of a vector: the square root of its dot with itself
            norm = math.sqrt(float(wtau.dot(wtau)))
            if norm <= max(thr, SUSPECT_K * math.sqrt(self._ms)):
                self._ms += (norm * norm - self._ms) / NOISE_TAU
                self._quiet_n += 1
                return None  # quiet
            self._ref = ref.copy()  # a suspicion: freeze the reference from before it
            self._res.clear()
            self._suspect_ticks = 0
            self._streak = None
        self._res.append(entry)
        self._suspect_ticks += 1
        if len(self._res) < MIN_TICKS:
            return None
        R = np.array([r for r, _, _ in self._res])
        F = np.array([c for _, c, _ in self._res])
        Dn = np.array([d for _, _, d in self._res])
        skip = np.array([i in self.gains for i in range(4)])
        _, pi, pj = self._live_pairs()
        if _unexplainable(R, F, self._Bw, self._bb, skip, pi, pj, EXPLAINED):
            # no fault hypothesis can explain EXPLAINED of it: whichever diagnosis wins,
            # it does not qualify (the diagnosis itself only if last_hypothesis is read)
            h = None
            self._last_window = (R, F, Dn, dict(self.failed), dict(self.gains))
        else:
            h = self.diagnose(R, F, Dn)
            self._last_h, self._last_window = (None if h is None else h[:3]), None
        if not self._qualifies(h, thr):
            self._streak = None
            quiet = _max_norm(R) <= thr
            if quiet and len(self._res) >= self.n or self._suspect_ticks >= RELEASE * self.n:
                self._ref = None  # nothing there, or nothing a fault explains: drop it
                self._res.clear()
            return None
        key = (h[0], h[1])
        count = self._streak[1] + 1 if self._streak and self._streak[0] == key else 1
        self._streak = (key, count)
        more = bool(self.faulty) or h[0] in ("refit", "pair")
        if more and h[4] <= max(self.threshold, SECOND_MIN_N):
            if h[0] == "pair" and not self.faulty:
                # a first pair asked for little thrust: declared once it has been the best
                # for RELEASE whole windows in a row (the streak is kept)
                if count < RELEASE * self.n:
                    return None
            else:
                self._streak = None  # too little thrust missing to end the docking on
                return None
        if count < (CONFIRM_MORE if more else CONFIRM) or (more and len(self._res) < self.n):
            return None
        kind, thr, par = h[0], h[1], h[2]
        vmin, vmax = self.vessel.thrust_min, self.vessel.thrust_max
        new = None
        if kind == "refit":
            self.failed[thr[0]] = 0.0 if abs(par) < ZERO_BAND else float(np.clip(par, vmin, vmax))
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
