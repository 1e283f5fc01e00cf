"""Savitzky-Golay center weights (control/savgol.py): SciPy's numbers without scipy.signal."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import savgol_coeffs

from mppidock.control.savgol import savgol_center_weights


@pytest.mark.parametrize("window", [1, 3, 5, 7, 15, 31, 101])
def test_weights_are_scipys(window):
    # the same computation as savgol_coeffs(use="dot") (equal bit for bit with SciPy 1.17;
    # the tolerance leaves room for another SciPy's cutoff)
    for order in range(min(window, 8)):
        np.testing.assert_allclose(savgol_center_weights(window, order),
                                   savgol_coeffs(window, order, use="dot"),
                                   rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("window,order", [(5, 2), (15, 2), (15, 4), (21, 3)])
def test_weights_reproduce_a_polynomial_of_their_order_at_the_center(window, order):
    w = savgol_center_weights(window, order)
    x = np.arange(window) - window // 2
    rng = np.random.default_rng(window * 10 + order)
    for _ in range(5):
        c = rng.normal(size=order + 1)
        assert w @ np.polyval(c, x) == pytest.approx(c[-1], abs=1e-9)  # p(0)
    np.testing.assert_allclose(w, w[::-1], atol=1e-14)  # a centered fit is symmetric
    assert w.sum() == pytest.approx(1.0, abs=1e-12)
    # and it smooths: white noise comes out with less variance than it went in
    assert w @ w < 1.0


def test_order_zero_is_the_mean():
    np.testing.assert_allclose(savgol_center_weights(7, 0), np.full(7, 1 / 7), atol=1e-15)


@pytest.mark.parametrize("window,order", [(4, 1), (0, 0), (-3, 0), (5, 5), (5, -1),
                                          (5.0, 2), (5, 2.0), (True, 0), (5, None)])
def test_bad_window_or_order_is_named(window, order):
    with pytest.raises(ValueError, match="window|order"):
        savgol_center_weights(window, order)
