"""The exact box-constrained least squares of the fault detector's mismatch fit
(mppidock.faults.boxlsq, docs/faults.md "Cost") against scipy on random bounded problems."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import lsq_linear

from mppidock.faults.boxlsq import box_lsq, kkt_violation
from mppidock.faults.detect import _MISMATCH_LIM

LIM = _MISMATCH_LIM


def _problem(rng):
    """A mismatch design (alpha, beta, a constant per axis) over 4-10 ticks, with a target
    that puts some of the optimum's coordinates on their bounds."""
    n = int(rng.integers(4, 11))
    Bf = rng.normal(0.0, rng.choice([0.3, 2.0, 5.0]), (n, 3))
    Dn = rng.normal(0.0, rng.choice([0.1, 1.0, 3.0]), (n, 3))
    A = np.column_stack([Bf.ravel(), Dn.ravel(), np.tile(np.eye(3), (n, 1))])
    b = A @ rng.normal(0.0, 1.0, 5) + rng.normal(0.0, rng.choice([0.1, 1.0, 3.0]), 3 * n)
    return A, b


def _ss(A, b, x):
    r = A @ x - b
    return float(r @ r)


def test_the_exact_minimiser_matches_scipy_on_random_bounded_problems():
    rng = np.random.default_rng(7)
    active = 0
    for _ in range(400):
        A, b = _problem(rng)
        x = box_lsq(A, b, -LIM, LIM)
        assert np.all(x >= -LIM) and np.all(x <= LIM)
        assert kkt_violation(A, b, -LIM, LIM, x) < 1e-12
        # scipy's active-set method, converged tightly: the same minimiser
        bv = lsq_linear(A, b, bounds=(-LIM, LIM), method="bvls", tol=1e-14).x
        assert np.max(np.abs(x - bv)) < 1e-9
        # the detector's former TRF: never less left than the exact one
        trf = lsq_linear(A, b, bounds=(-LIM, LIM)).x
        assert _ss(A, b, x) <= _ss(A, b, trf) * (1.0 + 1e-12)
        active += int(np.any(np.abs(x) == LIM))
    assert active > 300  # most of them bounded, not the unbounded fit


def test_degenerate_columns_and_a_vertex():
    # a zero damping column (the residual does not depend on beta) and a steady thrust
    # column: one of the minimisers, none leaving more than scipy's
    rng = np.random.default_rng(3)
    n = 6
    Bf = np.tile([1.0, 0.5, -0.2], (n, 1))
    A = np.column_stack([Bf.ravel(), np.zeros(3 * n), np.tile(np.eye(3), (n, 1))])
    b = rng.normal(0.0, 2.0, 3 * n)
    x = box_lsq(A, b, -LIM, LIM)
    ref = lsq_linear(A, b, bounds=(-LIM, LIM), method="bvls").x
    assert _ss(A, b, x) == pytest.approx(_ss(A, b, ref), rel=1e-12)
    # far outside the box along every column: the optimum is a vertex
    A2, _ = _problem(rng)
    b2 = A2 @ (10.0 * np.sign(rng.normal(size=5)) * LIM)
    x2 = box_lsq(A2, b2, -LIM, LIM)
    assert kkt_violation(A2, b2, -LIM, LIM, x2) < 1e-12
    ref2 = lsq_linear(A2, b2, bounds=(-LIM, LIM), method="bvls", tol=1e-14).x
    assert np.max(np.abs(x2 - ref2)) < 1e-9
    # within the box: the unbounded least squares
    b3 = A2 @ (0.3 * LIM)
    assert np.allclose(box_lsq(A2, b3, -LIM, LIM), 0.3 * LIM, atol=1e-12)


def test_the_active_set_walk_ends_where_every_face_does():
    from mppidock.faults.boxlsq import _enumerate, _triangular

    rng = np.random.default_rng(9)
    for _ in range(300):
        A, b = _problem(rng)
        R, c, tol, _ = _triangular(A, b)
        assert np.max(np.abs(box_lsq(A, b, -LIM, LIM) - _enumerate(R, c, -LIM, LIM, tol))) \
            < 1e-12


def test_the_window_fits_from_one_qr_are_numpys_least_squares():
    from mppidock.faults.boxlsq import mismatch_fits

    rng = np.random.default_rng(13)
    for _ in range(200):
        A, b = _problem(rng)
        full, ss, c2, x = mismatch_fits(A, b, -LIM, LIM)
        coef, *_ = np.linalg.lstsq(A, b, rcond=None)
        c2_np, *_ = np.linalg.lstsq(A[:, :2], b, rcond=None)
        assert full
        assert ss == pytest.approx(_ss(A, b, coef), rel=1e-10, abs=1e-12)
        assert np.allclose(c2, c2_np, rtol=1e-10, atol=1e-12)
        assert np.array_equal(x, box_lsq(A, b, -LIM, LIM))
    # dependent columns (no damping force): flagged, the bounded fit still given
    A, b = _problem(rng)
    A[:, 1] = 0.0
    full, _, _, x = mismatch_fits(A, b, -LIM, LIM)
    assert not full and np.all(np.abs(x) <= LIM)
