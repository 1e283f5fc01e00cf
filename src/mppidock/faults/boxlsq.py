"""Exact box-constrained linear least squares for a few variables (docs/faults.md,
"Cost").

``min |A x - b|^2`` subject to ``lo <= x <= hi``, solved by enumerating the faces of the
box: each variable free, at its lower or at its upper bound (``3^n`` faces, 243 for the
fault detector's five-parameter mismatch fit). On each face the free variables' unbounded
least squares is solved (Householder QR of the triangular factor); a face whose free
columns are (numerically) dependent, or whose solution leaves the box, is passed over, and
the feasible solution that leaves the least is the minimiser. This is exact, not
iterative: the problem is convex, so an optimum lies in the relative interior of some
face, where it is that face's unbounded minimiser; a face with dependent free columns can
be passed over because moving along the null direction (the objective unchanged) until a
bound is met takes an optimum onto a smaller face. Every candidate is feasible, so none
leaves less than the optimum.

First, a short active-set walk from the unbounded minimiser's face (fix the variable
furthest out of the box, free the one whose bound holds the objective back most) stops at
the first face whose minimiser is feasible and meets the optimality (KKT) conditions:
sufficient for a convex problem, so that face's minimiser is the optimum; only when the
walk does not get there within ``4 n`` faces are all faces enumerated. A few microseconds
compiled for five variables and 30 rows (the enumeration ~30), where scipy's
``lsq_linear`` (TRF, iterative, a strictly feasible approximation) took 2-4 ms.
"""

from __future__ import annotations

import numba
import numpy as np

RANK_TOL = 1e-10  # -, a QR pivot below this share of the largest column norm: dependent
MAX_VARS = 8  # 3^8 = 6561 faces; beyond this enumeration is not what to use


@numba.njit(cache=True)
def _col_sq(W: np.ndarray, j: int, rows: int) -> float:
    """The sum of squares of ``W[j:rows, j]``."""
    s = 0.0
    for i in range(j, rows):
        s += W[i, j] * W[i, j]
    return s


@numba.njit(cache=True)
def _reflect(W: np.ndarray, j: int, rows: int, cols: int, s: float, norm: float) -> None:
    """The Householder reflection that zeroes ``W[j+1:rows, j]`` (``s`` its column's sum of
    squares from row ``j``, ``norm`` its root), applied to columns ``j+1 .. cols-1``;
    ``W[j, j]`` becomes ``-+norm`` and the rows below it keep the reflector's entries."""
    alpha = -norm if W[j, j] >= 0.0 else norm
    v0 = W[j, j] - alpha
    # the reflector v = (v0, W[j+1:, j]), |v|^2 = s - W[j, j]^2 + v0^2
    vv = s - W[j, j] * W[j, j] + v0 * v0
    if vv > 0.0:
        for col in range(j + 1, cols):
            d = v0 * W[j, col]
            for i in range(j + 1, rows):
                d += W[i, j] * W[i, col]
            f = 2.0 * d / vv
            W[j, col] -= f * v0
            for i in range(j + 1, rows):
                W[i, col] -= f * W[i, j]
    W[j, j] = alpha


@numba.njit(cache=True)
def _qr_solve(M: np.ndarray, k: int, tol: float, y: np.ndarray) -> float:
    """Least squares ``min |M[:, :k] y - M[:, k]|`` by Householder QR of the small
    ``(n, k + 1)`` matrix (the right-hand side its last column), overwriting ``M``; the
    solution into ``y[:k]``. Returns the sum of squares left, or -1.0 when a pivot is below
    ``tol`` (dependent columns)."""
    n = M.shape[0]
    for j in range(k):
        s = _col_sq(M, j, n)
        norm = np.sqrt(s)
        if norm <= tol:
            return -1.0
        _reflect(M, j, n, k + 1, s, norm)
    for j in range(k - 1, -1, -1):
        s = M[j, k]
        for c in range(j + 1, k):
            s -= M[j, c] * y[c]
        y[j] = s / M[j, j]
    left = 0.0
    for i in range(k, n):
        left += M[i, k] * M[i, k]
    return left


@numba.njit(cache=True)
def _triangular(A: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray, float, bool]:
    """Householder QR of ``[A | b]`` (m, n + 1): ``(R (n, n), c (n,), tol, full)`` with
    ``|A x - b|^2 = |R x - c|^2 + const``, ``tol`` the pivot below which a column counts
    as dependent and ``full`` whether every pivot of ``R`` is beyond it."""
    m, n = A.shape
    rows = max(m, n)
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
    full = True
    for j in range(n):
        s = _col_sq(W, j, rows)
        norm = np.sqrt(s)
        if norm <= tol:
            full = False
        if norm == 0.0:
            continue
        _reflect(W, j, rows, n + 1, s, norm)
        for i in range(j + 1, rows):
            W[i, j] = 0.0
    R = np.zeros((n, n))
    c = np.zeros(n)
    for i in range(n):
        for j in range(n):
            R[i, j] = W[i, j]
        c[i] = W[i, n]
    return R, c, tol, full


@numba.njit(cache=True)
def _face(R: np.ndarray, c: np.ndarray, state: np.ndarray, lo: np.ndarray, hi: np.ndarray,
          tol: float, x: np.ndarray) -> float:
    """The face ``state`` (per variable 0 free, 1 at ``lo``, 2 at ``hi``): its free
    variables' unbounded least squares into ``x`` (the fixed ones at their bounds).
    Returns the sum of squares left beyond the constant, or -1.0 for dependent free
    columns (``x`` then not set)."""
    n = R.shape[0]
    free = np.empty(n, dtype=np.int64)
    k = 0
    for j in range(n):
        if state[j] == 0:
            free[k] = j
            k += 1
        elif state[j] == 1:
            x[j] = lo[j]
        else:
            x[j] = hi[j]
    if k == 0:
        left = 0.0
        for i in range(n):
            r = -c[i]
            for j in range(i, n):
                r += R[i, j] * x[j]
            left += r * r
        return left
    M = np.empty((n, k + 1))  # the free columns, the right-hand side last
    for i in range(n):
        r = c[i]
        for j in range(n):
            if state[j] != 0:
                r -= R[i, j] * x[j]
        M[i, k] = r
        for f in range(k):
            M[i, f] = R[i, free[f]]
    y = np.empty(k)
    left = _qr_solve(M, k, tol, y)
    if left >= 0.0:
        for f in range(k):
            x[free[f]] = y[f]
    return left


@numba.njit(cache=True)
def _enumerate(R: np.ndarray, c: np.ndarray, lo: np.ndarray, hi: np.ndarray,
               tol: float) -> np.ndarray:
    """Every face (module docstring): the feasible face minimiser that leaves the least."""
    n = R.shape[0]
    best = np.inf
    x_best = np.minimum(np.maximum(np.zeros(n), lo), hi)
    x = np.empty(n)
    state = np.empty(n, dtype=np.int64)
    for code in range(3 ** n):
        q = code
        for j in range(n):
            state[j] = q % 3
            q //= 3
        left = _face(R, c, state, lo, hi, tol, x)
        if left < 0.0:
            continue  # dependent free columns: an optimum lies on a smaller face
        feasible = True
        for j in range(n):
            if state[j] == 0 and (x[j] < lo[j] or x[j] > hi[j]):
                feasible = False
                break
        if feasible and left < best:
            best = left
            for j in range(n):
                x_best[j] = x[j]
    return x_best


@numba.njit(cache=True)
def _active_set(R: np.ndarray, c: np.ndarray, lo: np.ndarray, hi: np.ndarray, tol: float,
                state: np.ndarray, x: np.ndarray) -> bool:
    """From the face ``state``: fix the free variable furthest out of the box at its bound,
    or free the fixed one whose bound holds the objective back most, until a face's
    minimiser is feasible and meets the optimality (KKT) conditions, then ``x`` is the
    minimiser (convex: those conditions are sufficient). False when that does not happen
    within a few steps (the caller enumerates)."""
    n = R.shape[0]
    g = np.empty(n)
    r = np.empty(n)
    cn = 0.0
    for i in range(n):
        cn += c[i] * c[i]
    for _ in range(4 * n):
        if _face(R, c, state, lo, hi, tol, x) < 0.0:
            return False
        worst, jw = 0.0, -1
        for j in range(n):
            if state[j] == 0:
                out = max(lo[j] - x[j], x[j] - hi[j])
                if out > worst:
                    worst, jw = out, j
        if jw >= 0:
            state[jw] = 1 if x[jw] < lo[jw] else 2
            continue
        # the gradient R^T (R x - c) at the fixed variables
        xn = 0.0
        for i in range(n):
            s = -c[i]
            for j in range(i, n):
                s += R[i, j] * x[j]
            r[i] = s
            xn = max(xn, abs(x[i]))
        worst, jw = 0.0, -1
        for j in range(n):
            s = 0.0
            col = 0.0
            for i in range(j + 1):
                s += R[i, j] * r[i]
                col += R[i, j] * R[i, j]
            g[j] = s
            # rounding of the gradient: 1e-12 of its scale
            eps = 1e-12 * np.sqrt(col) * (np.sqrt(cn) + np.sqrt(col) * xn) + 1e-300
            if state[j] == 1 and -g[j] > eps and -g[j] > worst:
                worst, jw = -g[j], j
            elif state[j] == 2 and g[j] > eps and g[j] > worst:
                worst, jw = g[j], j
        if jw < 0:
            return True
        state[jw] = 0
    return False


@numba.njit(cache=True)
def _unbounded(R: np.ndarray, c: np.ndarray, lo: np.ndarray, hi: np.ndarray,
               tol: float) -> np.ndarray:
    """The unbounded minimiser (every variable free) of a full-rank ``R``."""
    x = np.empty(R.shape[0])
    _face(R, c, np.zeros(R.shape[0], dtype=np.int64), lo, hi, tol, x)
    return x


@numba.njit(cache=True)
def _solve(R: np.ndarray, c: np.ndarray, lo: np.ndarray, hi: np.ndarray, tol: float,
           full: bool, xu: np.ndarray) -> np.ndarray:
    """The box-constrained minimiser from the triangular factor; ``xu`` the unbounded
    minimiser where ``full`` (read only)."""
    n = R.shape[0]
    if full:
        # the unbounded minimiser's box violations as the first face
        x = xu.copy()
        state = np.zeros(n, dtype=np.int64)
        for j in range(n):
            if x[j] < lo[j]:
                state[j] = 1
            elif x[j] > hi[j]:
                state[j] = 2
        if _active_set(R, c, lo, hi, tol, state, x):
            return x
    return _enumerate(R, c, lo, hi, tol)


@numba.njit(cache=True)
def box_lsq(A: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The exact minimiser ``x`` (n,) of ``|A x - b|^2`` over ``lo <= x <= hi`` for ``A``
    (m, n), ``n <= MAX_VARS``, ``lo <= hi`` finite (module docstring): an active-set walk
    over the faces that stops only at a point meeting the optimality conditions, else
    every face. Where the minimiser is not unique (dependent columns) one of them."""
    if A.shape[1] > MAX_VARS:
        raise ValueError("box_lsq enumerates 3^n faces: at most MAX_VARS (8) variables")
    R, c, tol, full = _triangular(A, b)
    xu = _unbounded(R, c, lo, hi, tol) if full else np.zeros(0)
    return _solve(R, c, lo, hi, tol, full, xu)


@numba.njit(cache=True)
def mismatch_fits(A: np.ndarray, b: np.ndarray, lo: np.ndarray,
                  hi: np.ndarray) -> tuple[bool, float, np.ndarray, np.ndarray]:
    """The fault detector's three fits of one window from one QR (docs/faults.md,
    "Cost"): ``(full, ss, c2, x)`` with ``ss`` the sum of squares the unbounded least
    squares on all of ``A``'s columns leaves, ``c2`` (2,) the unbounded least squares on
    its first two columns alone and ``x`` the box-constrained minimiser (:func:`box_lsq`);
    ``full`` False where ``A``'s columns are (numerically) dependent, and then only ``x``
    is set."""
    m, n = A.shape
    R, c, tol, full = _triangular(A, b)
    c2 = np.zeros(2)
    ss = 0.0
    xu = np.zeros(0)
    if full:
        xu = _unbounded(R, c, lo, hi, tol)
        for i in range(m):
            r = b[i]
            for j in range(n):
                r -= A[i, j] * xu[j]
            ss += r * r
        # the first two Householder steps are the QR of the first two columns
        c2[1] = c[1] / R[1, 1]
        c2[0] = (c[0] - R[0, 1] * c2[1]) / R[0, 0]
    return full, ss, c2, _solve(R, c, lo, hi, tol, full, xu)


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
