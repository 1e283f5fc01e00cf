"""The fault detector's compiled window sums against the plain numpy formulation they
replaced (docs/faults.md, "Cost"): the same diagnosis, number for number, on random
windows with thrusters known failed or reduced; numpy's summation order reproduced."""

from __future__ import annotations

import math

import numpy as np

from mppidock.config import VesselParams
from mppidock.faults.detect import ThrusterFaultDetector
from mppidock.faults.detect_kernels import max_norm, unexplainable
from mppidock.faults.detect_rules import (
    ALPHA_MAX,
    BETA_MAX,
    LOST_GAIN,
    NOISE_FLOOR,
    REDUCED_MAX,
    STUCK_T,
    ZERO_BAND,
)

DT = 0.1
V = VesselParams()


class _PlainNumpy(ThrusterFaultDetector):
    """The detector's diagnosis as numpy expressions (as it was before the compiled sums)."""

    def diagnose(self, R, F, Dn):
        R = np.asarray(R, float)
        F = np.asarray(F, float)
        total = float((R * R).sum())
        if total <= 1e-12:
            return None
        N = R.size
        floor = NOISE_FLOOR ** 2

        def bic(ss: float, k: int) -> float:
            return N * math.log(max(ss, 0.0) / N + floor) + k * math.log(N)

        hyps = [("none", (), 0.0, total, 0, 0.0)]  # (kind, thrusters, par, SS, k, missing)
        # the nuisance, bounded: alpha B f + beta D nu + c (c a constant body force: what
        # the reference disturbance is off by while the observer follows a mismatch)
        Bf = F @ self._Bw.T
        Dn = np.asarray(Dn, float)
        n_t = R.shape[0]
        # The bounded fit's value only where it can matter: first the unbounded least
        # squares' residual, which no bounded fit can beat (a lower bound, less a 1e-9
        # relative margin for rounding); the bounded one below when the mismatch could
        # come first on it, or the winner's residual is not below it (the "unresolved"
        # test). Elsewhere the outcome is the same with either value.
        A = self._mismatch_design(Bf, Dn)
        ss_low, c2, alpha, mis_left = self._window_fits(R, A)
        i_mis = len(hyps)
        hyps.append(("mismatch", (), math.nan, ss_low, 5, 0.0))
        # alpha B f + beta D nu alone (no constant): what a reduced thruster must beat
        a2 = min(max(float(c2[0]), -ALPHA_MAX), ALPHA_MAX)
        b2 = min(max(float(c2[1]), -BETA_MAX), BETA_MAX)
        ss_mis = float(((R - a2 * Bf - b2 * Dn) ** 2).sum())
        # (the means as sum / n and each sum once: the same numbers as numpy's mean)
        for i in range(4):
            if i in self.gains:
                continue
            b = self._Bw[:, i]
            bb = float(b @ b)
            fi = F[:, i]
            proj = R @ b / bb  # (n,) thrust delivered beyond the known one, per tick
            perp = total - bb * float(proj @ proj)  # what no hypothesis of i explains
            # stuck: proj = v - f  ->  v = mean(proj + f)
            pf = proj + fi
            v = float(pf.sum()) / n_t
            dev = float(((pf - v) ** 2).sum())
            ss_s = perp + bb * dev
            if i in self.failed:  # a failed thruster: only its value is fitted again
                hyps.append(("refit", (i,), v, ss_s, 1, float(np.abs(v - fi).sum()) / n_t))
                continue
            ss_l = perp + bb * float((pf ** 2).sum())
            # lost unless the stuck value is clearly not zero: beyond the zero band and
            # STUCK_T standard errors (of the thrust it delivers, over the window's ticks)
            var = max(dev / max(n_t - 1, 1), NOISE_FLOOR ** 2)
            if abs(v) > ZERO_BAND and n_t * v * v > STUCK_T ** 2 * var:
                hyps.append(("stuck", (i,), v, ss_s, 1, float(np.abs(v - fi).sum()) / n_t))
            else:
                hyps.append(("lost", (i,), 0.0, ss_l, 0, float(np.abs(fi).sum()) / n_t))
            ff = float(fi @ fi)
            if ff > 1e-9:
                g1 = float(proj @ fi) / ff
                ss_r = perp + bb * float(((proj - g1 * fi) ** 2).sum())
                # below LOST_GAIN the lost hypothesis stands for it; above REDUCED_MAX it
                # delivers (about) what it is told
                if LOST_GAIN <= 1.0 + g1 <= REDUCED_MAX:
                    hyps.append(("reduced", (i,), 1.0 + g1, ss_r, 1,
                                 float(np.abs(g1 * fi).sum()) / n_t))
        live = [i for i in range(4) if i not in self.failed and i not in self.gains]
        pairs = [(live[a], live[c]) for a in range(len(live)) for c in range(a + 1, len(live))]
        if pairs:
            # every pair at once, element by element as one pair's -(f_i b_i + f_j b_j) and
            # each sum over one contiguous row (the same numbers as pair by pair)
            pi, pj = [p[0] for p in pairs], [p[1] for p in pairs]
            fb = F[:, :, None] * self._Bw.T[None, :, :]  # (n, 4, 3): f_ik b_i
            sq = (R[:, None, :] - -(fb[:, pi, :] + fb[:, pj, :])) ** 2  # (n, pairs, 3)
            ss_p = np.ascontiguousarray(sq.transpose(1, 0, 2)).reshape(len(pairs), -1)
            ss_p = ss_p.sum(axis=1)
            aF = np.abs(F)
            miss_p = np.ascontiguousarray((aF[:, pi] + aF[:, pj]).T).sum(axis=1) / n_t
            for k, (i, j) in enumerate(pairs):
                hyps.append(("pair", (i, j), 0.0, float(ss_p[k]), 0, float(miss_p[k])))
        scored = sorted(hyps, key=lambda h: bic(h[3], h[4]))
        ss_nuis = ss_low
        if scored[0][0] == "mismatch" or (scored[0][0] != "none" and scored[0][3] >= ss_low):
            ss_nuis = float(np.sum(mis_left ** 2))
            hyps[i_mis] = ("mismatch", (), alpha, ss_nuis, 5, 0.0)
            scored = sorted(hyps, key=lambda h: bic(h[3], h[4]))
        return self._verdict(scored[0], total, ss_mis, ss_nuis, F, A, n_t)

    def _signature(self, kind: str, thr: tuple, par: float, F: np.ndarray) -> np.ndarray:
        """The weighted residual (n, 3) hypothesis ``kind`` of thrusters ``thr`` with
        parameter ``par`` predicts for delivered commands ``F`` (n, 4)."""
        sig = np.zeros((F.shape[0], 3))
        for i in thr:
            fi = F[:, i]
            if kind in ("stuck", "refit"):
                along = par - fi
            elif kind == "reduced":
                along = (par - 1.0) * fi
            else:  # lost, pair
                along = -fi
            sig += np.outer(along, self._Bw[:, i])
        return sig


def _windows(rng, det, cases):
    for case in range(cases):
        n = int(rng.integers(4, 12))
        F = rng.uniform(-6.0, 6.0, (n, 4)) * rng.choice([0.05, 1.0], 4)
        R = rng.normal(0.0, rng.choice([0.05, 0.3, 1.0]), (n, 3))
        kind = case % 5
        if kind == 1:  # a lost thruster
            R += np.outer(-F[:, case % 4], det._Bw[:, case % 4])
        elif kind == 2:  # stuck at a value
            R += np.outer(2.5 - F[:, case % 4], det._Bw[:, case % 4])
        elif kind == 3:  # a plant 30 % off
            R += -0.3 * (F @ det._Bw.T)
        elif kind == 4:  # a pair
            R += -np.outer(F[:, 0], det._Bw[:, 0]) - np.outer(F[:, 2], det._Bw[:, 2])
        yield R, F, rng.normal(0.0, 1.0, (n, 3))


def test_the_compiled_diagnosis_is_numpys_number_for_number():
    rng = np.random.default_rng(3)
    known = [({}, {}), ({1: 0.0}, {}), ({2: 1.7}, {}), ({}, {3: 0.5}), ({0: 0.0}, {2: 0.6})]
    kinds = set()
    for failed, gains in known:
        fast, ref = ThrusterFaultDetector(V, DT, 0.15, 1.0), _PlainNumpy(V, DT, 0.15, 1.0)
        for det in (fast, ref):
            det.failed, det.gains = dict(failed), dict(gains)
        for R, F, Dn in _windows(rng, fast, 120):
            got, want = fast.diagnose(R, F, Dn), ref.diagnose(R, F, Dn)
            assert repr(got) == repr(want), (failed, gains)
            kinds.add(got[0])
    assert {"none", "mismatch", "lost", "stuck", "pair", "refit"} <= kinds


def test_a_window_no_fault_can_explain_is_never_one_that_qualifies():
    # unexplainable decides whether update() may pass over the diagnosis: wherever it
    # says no fault hypothesis can explain EXPLAINED of the window, the diagnosis indeed
    # does not qualify; noise windows are passed over, fault windows are diagnosed
    from mppidock.faults.detect_rules import EXPLAINED

    rng = np.random.default_rng(5)
    passed = {k: 0 for k in range(5)}
    for failed, gains in [({}, {}), ({1: 0.0}, {}), ({}, {3: 0.5})]:
        det = ThrusterFaultDetector(V, DT, 0.15, 1.0)
        det.failed, det.gains = dict(failed), dict(gains)
        skip = np.array([i in det.gains for i in range(4)])
        _, pi, pj = det._live_pairs()
        for case, (R, F, Dn) in enumerate(_windows(rng, det, 150)):
            h = det.diagnose(R, F, Dn)
            if unexplainable(R, F, det._Bw, det._bb, skip, pi, pj, EXPLAINED):
                passed[case % 5] += 1
                assert not det._qualifies(h, 0.0)
                assert h is None or h[3] < EXPLAINED or h[0] in ("none", "mismatch")
    assert passed[0] > 60  # noise alone: mostly passed over
    assert passed[1] + passed[4] < passed[0]  # a lost thruster or pair: more diagnosed


def test_last_hypothesis_is_the_diagnosis_of_the_last_window():
    # read after a tick whose window was passed over, it is that window's diagnosis
    det = ThrusterFaultDetector(V, DT, 0.15, 1.0)
    rng = np.random.default_rng(6)
    x = np.zeros(6)
    for k in range(40):
        det.update(0.1 * k, x, np.full(4, 2.0), x + rng.normal(0, 0.01, 6), np.zeros(5))
    assert det._last_window is not None
    R, F, Dn = det._last_window[:3]
    want = det.diagnose(R, F, Dn)
    assert det.last_hypothesis == want[:3]


def test_the_quiet_test_is_numpys_largest_row_norm():

    rng = np.random.default_rng(8)
    for _ in range(3000):
        n = int(rng.integers(1, 16))
        R = rng.standard_normal((n, 3)) * 10.0 ** rng.integers(-6, 6, (n, 3))
        if rng.random() < 0.1:
            R[rng.integers(n), rng.integers(3)] = rng.choice([np.nan, np.inf])
        want = float(np.max(np.linalg.norm(R, axis=1)))
        got = max_norm(R)
        assert got == want or (math.isnan(got) and math.isnan(want))


def test_window_buffers_and_solve_are_the_deque_and_numpy_numbers():
    from collections import deque

    from mppidock.faults.window import Window, solve3

    rng = np.random.default_rng(2)
    w, d = Window(10), deque(maxlen=10)
    for k in range(57):
        if k in (23, 40):
            w.clear()
            d.clear()
        row = (rng.normal(size=3), rng.normal(size=4), rng.normal(size=3))
        w.append(*row)
        d.append(row)
        R, F, Dn = w.arrays()
        assert R.flags.c_contiguous and F.flags.c_contiguous and Dn.flags.c_contiguous
        for got, i in ((R, 0), (F, 1), (Dn, 2)):
            assert np.array_equal(got, np.array([r[i] for r in d]))
    for _ in range(200):
        G, b = rng.normal(size=(3, 3)), rng.normal(size=3)
        assert np.array_equal(solve3(G, b), np.linalg.solve(G, b))
    # a singular G: numpy's error, as before (the gufunc's own NaN result, and its
    # invalid-value warning, come first)
    with np.errstate(invalid="ignore"), np.testing.assert_raises(np.linalg.LinAlgError):
        solve3(np.zeros((3, 3)), np.ones(3))
