"""The thruster fault detector's per-tick helpers (:mod:`mppidock.faults.detect`): the
suspicion's window of ticks as row buffers and the tick's 3x3 solve, each giving the
numbers of the numpy code they replaced (docs/navigation.md, "Later: the loop around
perception and the controller")."""

from __future__ import annotations

import math

import numpy as np

# the gufunc of np.linalg.solve(a (n, n), b (n,)): numpy's private module, present in numpy
# 1.26-2.x; where a numpy lacks it, np.linalg.solve itself is used (the same numbers)
_SOLVE1 = getattr(getattr(np.linalg, "_umath_linalg", None), "solve1", None)


def solve3(G: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.linalg.solve(G, b)`` for a (3, 3) ``G`` and (3,) ``b``: the gufunc it calls
    (LAPACK ``gesv``, the same numbers) without its per-call checks and error-state
    context (~8 us); a result that is not finite (a singular ``G``, or NaN in) is solved
    again by ``np.linalg.solve``, which raises as before (after the gufunc's own
    invalid-value warning: numpy's default error state)."""
    if _SOLVE1 is None:
        return np.linalg.solve(G, b)
    x = _SOLVE1(G, b, signature="dd->d")
    if not (math.isfinite(x[0]) and math.isfinite(x[1]) and math.isfinite(x[2])):
        return np.linalg.solve(G, b)
    return x


class Window:
    """The suspicion's ticks, oldest first, at most ``n``: what ``deque(maxlen=n)`` of
    ``(tau (3,), cmd (4,), D nu (3,))`` held, kept as three row buffers so that the
    window's ``(m, 3)``, ``(m, 4)``, ``(m, 3)`` arrays are views (C-contiguous rows, the
    values ``np.array`` of the rows would give) instead of three arrays built each tick."""

    def __init__(self, n: int) -> None:
        self.n = int(n)
        cap = 2 * self.n
        self._R, self._F, self._D = np.empty((cap, 3)), np.empty((cap, 4)), np.empty((cap, 3))
        self._a = self._b = 0  # rows [a, b) are the window

    def __len__(self) -> int:
        return self._b - self._a

    def clear(self) -> None:
        self._a = self._b = 0

    def append(self, tau: np.ndarray, cmd: np.ndarray, dn: np.ndarray) -> None:
        if self._b == self._R.shape[0]:  # full buffer: move the window to its start
            m = self._b - self._a
            for buf in (self._R, self._F, self._D):
                buf[:m] = buf[self._a:self._b].copy()
            self._a, self._b = 0, m
        b = self._b
        self._R[b], self._F[b], self._D[b] = tau, cmd, dn
        self._b = b + 1
        if self._b - self._a > self.n:
            self._a += 1

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(R, F, Dn)``: views, valid until the next :meth:`append`."""
        a, b = self._a, self._b
        return self._R[a:b], self._F[a:b], self._D[a:b]
