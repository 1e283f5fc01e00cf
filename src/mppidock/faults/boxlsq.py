"""Exact box-constrained linear least squares for a few variables (docs/faults.md,
"Cost").

``min |A x - b|^2`` subject to ``lo <= x <= hi``, solved by enumerating the faces of the
box: each variable free, at its lower or at its upper bound (``3^n`` faces, 243 for the
fault detector's five-parameter mismatch fit). On each face the free variables' unbounded
least squares is solved (Householder QR); a face whose free columns are (numerically)
dependent, or whose solution leaves the box, is passed over, and the feasible solution
that leaves the least is the minimiser. This is exact, not iterative: the problem is
convex, so an optimum lies in the relative interior of some face, where it is that face's
unbounded minimiser; a face with dependent free columns can be passed over because moving
along the null direction (the objective unchanged) until a bound is met takes an optimum
onto a smaller face. Every candidate is feasible, so none leaves less than the optimum.

About 20 microseconds compiled for five variables and 30 rows, where scipy's
``lsq_linear`` (TRF, iterative, a strictly feasible approximation) took 3-4 ms.
"""

from __future__ import annotations

import numba
import numpy as np

RANK_TOL = 1e-10  # -, a QR pivot below this share of the largest column norm: dependent
MAX_VARS = 8  # 3^8 = 6561 faces; beyond this enumeration is not what to use


@numba.njit(cache=True)
def _qr_solve(M: np.ndarray, rhs: np.ndarray, k: int, tol: float, y: np.ndarray) -> float:
    """Least squares ``min |M[:, :k] y - rhs|`` by Householder QR of the small ``(n, k)``
    matrix, overwriting ``M`` and ``rhs``; the solution into ``y[:k]``. Returns the sum of
    squares left, or -1.0 when a pivot is below ``tol`` (dependent columns)."""
    n = M.shape[0]
    for j in range(k):
        s = 0.0
        for i in range(j, n):
            s += M[i, j] * M[i, j]
        norm = np.sqrt(s)
        if norm <= tol:
            return -1.0
        alpha = -norm if M[j, j] >= 0.0 else norm
        v0 = M[j, j] - alpha
        # the reflector v = (v0, M[j+1:, j]), |v|^2 = s - M[j, j]^2 + v0^2
        vv = s - M[j, j] * M[j, j] + v0 * v0
        if vv > 0.0:
            for c in range(j + 1, k):
                d = v0 * M[j, c]
                for i in range(j + 1, n):
                    d += M[i, j] * M[i, c]
                f = 2.0 * d / vv
                M[j, c] -= f * v0
                for i in range(j + 1, n):
                    M[i, c] -= f * M[i, j]
            d = v0 * rhs[j]
            for i in range(j + 1, n):
                d += M[i, j] * rhs[i]
            f = 2.0 * d / vv
            rhs[j] -= f * v0
            for i in range(j + 1, n):
                rhs[i] -= f * M[i, j]
        M[j, j] = alpha
    for j in range(k - 1, -1, -1):
        s = rhs[j]
        for c in range(j + 1, k):
            s -= M[j, c] * y[c]
        y[j] = s / M[j, j]
    left = 0.0
    for i in range(k, n):
        left += rhs[i] * rhs[i]
    return left


@numba.njit(cache=True)
def box_lsq(A: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The exact minimiser ``x`` (n,) of ``|A x - b|^2`` over ``lo <= x <= hi`` for ``A``
    (m, n), ``n <= MAX_VARS``, ``lo <= hi`` finite (module docstring). Where the minimiser
    is not unique (dependent columns) one of them."""
    m, n = A.shape
    rows = max(m, n)
    # QR of [A | b] once: |A x - b|^2 = |R x - c|^2 + const, R (n, n) upper triangular
    W = np.zeros((rows, n + 1))
    for i in range(m):
        for j in range(n):
            W[i, j] = A[i, j]
        W[i, n] = b[i]
    scale = 0.0
    for j in range(n):
        s = 0.0
        for i in range(m):
            s += A[i, j] * A[i, j]
        scale = max(scale, np.sqrt(s))
    tol = RANK_TOL * max(scale, 1e-300)
    y = np.zeros(n)
    R = np.zeros((n, n))
    c = np.zeros(n)
    # Householder on the whole [A | b] (as in _qr_solve), R and c its top rows
    for j in range(n):
        s = 0.0
        for i in range(j, rows):
            s += W[i, j] * W[i, j]
        norm = np.sqrt(s)
        if norm == 0.0:
            continue
        alpha = -norm if W[j, j] >= 0.0 else norm
        v0 = W[j, j] - alpha
        vv = s - W[j, j] * W[j, j] + v0 * v0
        if vv > 0.0:
            for col in range(j + 1, n + 1):
                d = v0 * W[j, col]
                for i in range(j + 1, rows):
                    d += W[i, j] * W[i, col]
                f = 2.0 * d / vv
                W[j, col] -= f * v0
                for i in range(j + 1, rows):
                    W[i, col] -= f * W[i, j]
        W[j, j] = alpha
        for i in range(j + 1, rows):
            W[i, j] = 0.0
    for i in range(n):
        for j in range(n):
            R[i, j] = W[i, j]
        c[i] = W[i, n]
    best = np.inf
    x_best = np.minimum(np.maximum(np.zeros(n), lo), hi)
    x = np.empty(n)
    free = np.empty(n, dtype=np.int64)
    M = np.empty((n, n))
    rhs = np.empty(n)
    faces = 3 ** n
    for code in range(faces):
        k = 0
        q = code
        for j in range(n):
            s = q % 3
            q //= 3
            if s == 0:
                free[k] = j
                k += 1
            elif s == 1:
                x[j] = lo[j]
            else:
                x[j] = hi[j]
        if k == 0:
            # a vertex: what it leaves, directly
            left = 0.0
            for i in range(n):
                r = -c[i]
                for j in range(i, n):
                    r += R[i, j] * x[j]
                left += r * r
        else:
            for i in range(n):
                r = c[i]
                q = 0
                for j in range(n):
                    if q < k and free[q] == j:
                        q += 1
                    else:
                        r -= R[i, j] * x[j]
                rhs[i] = r
                for f in range(k):
                    M[i, f] = R[i, free[f]]
            left = _qr_solve(M, rhs, k, tol, y)
            if left < 0.0:
                continue  # dependent free columns: an optimum lies on a smaller face
            feasible = True
            for f in range(k):
                j = free[f]
                if y[f] < lo[j] or y[f] > hi[j]:
                    feasible = False
                    break
            if not feasible:
                continue
            for f in range(k):
                x[free[f]] = y[f]
        if left < best:
            best = left
            for j in range(n):
                x_best[j] = x[j]
    return x_best


def kkt_violation(A: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                  x: np.ndarray) -> float:
    """The largest violation of the optimality (KKT) conditions of ``x`` for ``min |A x -
    b|^2``, ``lo <= x <= hi``, relative to the gradient's scale: a free variable's gradient
    not zero, one at its lower bound with the objective falling upwards, one at its upper
    bound falling downwards, or ``x`` out of the box."""
    g = A.T @ (A @ x - b)
    scale = max(float(np.linalg.norm(A.T @ b)), float(np.abs(A.T @ A).max()) * max(
        float(np.abs(x).max()), 1.0), 1e-300)
    worst = float(max(np.max(lo - x), np.max(x - hi), 0.0))
    for j in range(len(x)):
        if x[j] <= lo[j] and x[j] < hi[j]:
            worst = max(worst, -g[j] / scale)  # at the lower bound: g >= 0
        elif x[j] >= hi[j] and x[j] > lo[j]:
            worst = max(worst, g[j] / scale)  # at the upper bound: g <= 0
        elif lo[j] < x[j] < hi[j]:
            worst = max(worst, abs(g[j]) / scale)
    return worst
