"""Savitzky-Golay smoothing weights for ``MPPIConfig.sg_window`` (docs/mppi.md, step 10).

Savitzky and Golay (Analytical Chemistry 36(8), 1627-1639, 1964): the value at a window's
center of the least-squares polynomial of order ``order`` through ``window`` equally spaced
samples is a fixed weighted sum of them. :func:`savgol_center_weights` makes those weights
as SciPy's ``scipy.signal.savgol_coeffs(window, order, use="dot")`` does (SciPy 1.17: the
Vandermonde system solved by ``scipy.linalg.lstsq`` with the cutoff ``eps * window``): the
same numbers (tested against it), without importing ``scipy.signal``, which pulls in
``scipy.stats`` and took 0.9-1.2 s of every run's start-up (docs/costs.md, "Speed round 14").
"""

from __future__ import annotations

import numpy as np


def savgol_center_weights(window: int, order: int) -> np.ndarray:
    """``(window,)`` weights ``w`` with ``w @ y`` the value at the center sample of the
    least-squares polynomial of order ``order`` through the samples ``y`` (oldest first).

    Raises
    ------
    ValueError
        ``window`` not an odd integer >= 1, or ``order`` not an integer in
        ``[0, window)``.
    """
    if isinstance(window, bool) or not isinstance(window, (int, np.integer)) or \
            window < 1 or window % 2 == 0:
        raise ValueError(f"window must be an odd integer >= 1, got {window!r}")
    if isinstance(order, bool) or not isinstance(order, (int, np.integer)) or \
            not 0 <= order < window:
        raise ValueError(f"order must be an integer in [0, window = {window}), got {order!r}")
    from scipy.linalg import lstsq  # already imported by the run path (light)

    half = window // 2
    # the sample offsets from the center, and the Vandermonde matrix (powers as rows)
    x = np.arange(-half, window - half, dtype=np.float64)
    a = x ** np.arange(order + 1, dtype=np.float64).reshape(-1, 1)
    y = np.zeros(order + 1)
    y[0] = 1.0  # the polynomial's value (its 0th derivative) at offset 0
    weights, _, _, _ = lstsq(a, y, cond=np.finfo(np.float64).eps * max(a.shape))
    return weights
