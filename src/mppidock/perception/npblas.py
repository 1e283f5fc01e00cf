"""numpy's own BLAS called from compiled code (docs/perception.md, "Speed round 2").

The line fits' products (``q @ n`` of a ``(K, 2)`` array and a direction, the columns'
dot products of a scatter) go through the BLAS numpy is linked against, whose kernels
round differently from a plain compiled loop (they split the sums and use fused
multiply-adds). To compile the fits without changing a number, the compiled code calls
the very functions numpy calls, with the arguments numpy passes: ``cblas_ddot`` for a
1-D ``a @ b`` (``0.0 + ddot``: numpy's ``DOUBLE_dot`` starts its sum at zero) and
``cblas_dgemv`` (row-major, no transpose) for ``(K, 2) @ (2,)`` with ``K > 1`` (a single
row numpy multiplies as a dot product).

The functions are found in the OpenBLAS that numpy's wheels ship (``numpy.libs``); their
addresses travel into the compiled functions as integers (so those still cache on disk).
At import the compiled products are checked against numpy's on a few hundred seeded
arrays; where the library is missing or a result differs, :data:`AVAILABLE` is ``False``
and the callers keep their numpy code.
"""

from __future__ import annotations

import ctypes
import glob
import math
import os

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic


def _find() -> np.ndarray:
    """``(ddot, dgemv, dgemm)`` addresses in numpy's OpenBLAS (zeros when not found)."""
    libdir = os.path.join(os.path.dirname(np.__file__), os.pardir, "numpy.libs")
    for path in sorted(glob.glob(os.path.join(libdir, "libscipy_openblas64_*.so"))):
        try:
            lib = ctypes.CDLL(path)  # already loaded by numpy: the same handle and code
            ddot = ctypes.cast(lib.scipy_cblas_ddot64_, ctypes.c_void_p).value
            dgemv = ctypes.cast(lib.scipy_cblas_dgemv64_, ctypes.c_void_p).value
            dgemm = ctypes.cast(lib.scipy_cblas_dgemm64_, ctypes.c_void_p).value
        except (OSError, AttributeError):
            continue
        if ddot and dgemv and dgemm:
            return np.array([ddot, dgemv, dgemm], dtype=np.int64)
    return np.zeros(3, dtype=np.int64)


_I32, _I64, _F64 = ir.IntType(32), ir.IntType(64), ir.DoubleType()
_PTR = _F64.as_pointer()


def _foreign(builder, fn_, ret, argtys):
    """The function at address ``fn_`` (an int64 value) with LLVM type ``ret (argtys)``."""
    return builder.inttoptr(fn_, ir.FunctionType(ret, argtys).as_pointer())


@intrinsic
def _call_ddot(typingctx, fn, n, x, incx, y, incy):
    """``cblas_ddot(n, x, incx, y, incy)`` (64-bit integers) at address ``fn``."""
    sig = types.float64(*([types.int64] * 6))

    def codegen(context, builder, signature, args):
        fn_, n_, x_, incx_, y_, incy_ = args
        f = _foreign(builder, fn_, _F64, [_I64, _PTR, _I64, _PTR, _I64])
        return builder.call(f, [n_, builder.inttoptr(x_, _PTR), incx_,
                                builder.inttoptr(y_, _PTR), incy_])

    return sig, codegen


@intrinsic
def _call_dgemv_rm(typingctx, fn, m, n, a, x, y):
    """``cblas_dgemv(RowMajor, NoTrans, m, n, 1.0, a, lda=n, x, 1, 0.0, y, 1)`` at ``fn``."""
    sig = types.void(*([types.int64] * 6))

    def codegen(context, builder, signature, args):
        fn_, m_, n_, a_, x_, y_ = args
        f = _foreign(builder, fn_, ir.VoidType(), [_I32, _I32, _I64, _I64, _F64, _PTR, _I64,
                                                   _PTR, _I64, _F64, _PTR, _I64])
        one = _I64(1)
        builder.call(f, [_I32(101), _I32(111), m_, n_, _F64(1.0), builder.inttoptr(a_, _PTR),
                         n_, builder.inttoptr(x_, _PTR), one, _F64(0.0),
                         builder.inttoptr(y_, _PTR), one])
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def _call_dgemm_nt(typingctx, fn, m, n, k, a, b, c):
    """``cblas_dgemm(RowMajor, NoTrans, Trans, m, n, k, 1.0, a, k, b, k, 0.0, c, n)`` at
    ``fn``: ``c = a @ b.T`` of row-major ``a (m, k)``, ``b (n, k)``."""
    sig = types.void(*([types.int64] * 7))

    def codegen(context, builder, signature, args):
        fn_, m_, n_, k_, a_, b_, c_ = args
        f = _foreign(builder, fn_, ir.VoidType(), [_I32, _I32, _I32, _I64, _I64, _I64, _F64,
                                                   _PTR, _I64, _PTR, _I64, _F64, _PTR, _I64])
        builder.call(f, [_I32(101), _I32(111), _I32(112), m_, n_, k_, _F64(1.0),
                         builder.inttoptr(a_, _PTR), k_, builder.inttoptr(b_, _PTR), k_,
                         _F64(0.0), builder.inttoptr(c_, _PTR), n_])
        return context.get_dummy_value()

    return sig, codegen


@numba.njit(cache=True)
def dot(fns, n, x, offx, incx, y, offy, incy):  # pragma: no cover - compiled
    """numpy's ``a @ b`` of two 1-D float64 views of length ``n``: ``a`` is ``x``'s
    elements ``offx, offx + incx, ...`` (``x`` C-contiguous, any shape), ``b`` likewise.
    The arrays are arguments, so they stay alive across the call."""
    s = 0.0
    s += _call_ddot(fns[0], n, x.ctypes.data + 8 * offx, incx, y.ctypes.data + 8 * offy,
                    incy)
    return s


@numba.njit(cache=True)
def matvec2(fns, q, v):  # pragma: no cover - compiled
    """numpy's ``q @ v`` for a C-contiguous ``(K, 2)`` float64 ``q`` and ``(2,)`` ``v``
    (``K >= 1``)."""
    k = q.shape[0]
    out = np.empty(k)
    if k == 1:
        out[0] = dot(fns, 2, q, 0, 1, v, 0, 1)
    elif k > 1:
        _call_dgemv_rm(fns[1], k, 2, q.ctypes.data, v.ctypes.data, out.ctypes.data)
    return out


@numba.njit(cache=True)
def matmul_t2(fns, p, v):  # pragma: no cover - compiled
    """numpy's ``p @ v.T`` for C-contiguous ``p (M, 2)``, ``M >= 2``, and ``v (L, 2)``,
    ``L >= 1``: one matrix-vector product where ``L == 1`` (numpy's choice there), else
    the matrix product."""
    m, n = p.shape[0], v.shape[0]
    out = np.empty((m, n))
    if n == 1:
        out[:, 0] = matvec2(fns, p, np.ascontiguousarray(v[0]))
    else:
        _call_dgemm_nt(fns[2], m, n, 2, p.ctypes.data, v.ctypes.data, out.ctypes.data)
    return out


@numba.njit(cache=True)
def place_segments(fns, segs, cx, cy, theta):  # pragma: no cover - compiled
    """numpy's ``transform_segments(segs, (cx, cy), theta)``
    (mppidock.world.frames: ``segs.reshape(-1, 2, 2) @ rotation(theta).T + center``) of
    C-contiguous ``(S, 4)`` segments: one 2 x 2 product per segment, as numpy's matmul
    loop makes them."""
    c, s = math.cos(theta), math.sin(theta)
    rot = np.empty((2, 2))
    rot[0, 0], rot[0, 1], rot[1, 0], rot[1, 1] = c, -s, s, c
    n = segs.shape[0]
    out = np.empty((n, 4))
    for i in range(n):
        _call_dgemm_nt(fns[2], 2, 2, 2, segs.ctypes.data + 32 * i, rot.ctypes.data,
                        out.ctypes.data + 32 * i)
    for i in range(n):
        out[i, 0] += cx
        out[i, 1] += cy
        out[i, 2] += cx
        out[i, 3] += cy
    return out


@numba.njit(cache=True)
def _probe(fns, qs, vs, sizes):  # pragma: no cover - compiled
    """The compiled products of the import check: per case the column dots, ``q @ v``
    and ``v @ q[0]`` (concatenated)."""
    total = 0
    for c in range(sizes.shape[0]):
        total += 3 + sizes[c]
    out = np.empty(total)
    at = 0
    row = 0
    for c in range(sizes.shape[0]):
        k = sizes[c]
        q = np.ascontiguousarray(qs[row:row + k])
        v = np.ascontiguousarray(vs[c])
        out[at] = dot(fns, k, q, 0, 2, q, 0, 2)
        out[at + 1] = dot(fns, k, q, 0, 2, q, 1, 2)
        out[at + 2] = dot(fns, 2, v, 0, 1, q, 0, 1)
        r = matvec2(fns, q, v)
        for i in range(k):
            out[at + 3 + i] = r[i]
        at += 3 + k
        row += k
    return out


def _check(fns: np.ndarray) -> bool:
    """Whether the compiled products give numpy's numbers on 300 seeded cases."""
    if not fns.all():
        return False
    rng = np.random.default_rng(20261224)
    sizes = rng.integers(1, 300, 300)
    qs = rng.normal(0.0, 20.0, (int(sizes.sum()), 2))
    ang = rng.uniform(-np.pi, np.pi, sizes.shape[0])
    vs = np.column_stack([-np.sin(ang), np.cos(ang)])
    want, row = [], 0
    for c, k in enumerate(sizes.tolist()):
        q, v = qs[row:row + k], vs[c]
        want += [q[:, 0] @ q[:, 0], q[:, 0] @ q[:, 1], v @ q[0]]
        want += (q @ v).tolist()
        row += k
    mats = [(rng.normal(0.0, 20.0, (int(rng.integers(2, 300)), 2)),
             rng.normal(0.0, 1.0, (int(rng.integers(1, 9)), 2))) for _ in range(100)]
    segs = rng.normal(0.0, 5.0, (12, 4))
    poses = rng.uniform(-60.0, 60.0, (50, 3))
    try:
        got = _probe(fns, qs, vs, sizes)
        placed = [place_segments(fns, segs, x, y, a) for x, y, a in poses.tolist()]
        products = [matmul_t2(fns, p, v) for p, v in mats]
    except Exception:  # noqa: BLE001 - any failure leaves the numpy code in place
        return False
    from mppidock.world.frames import transform_segments

    return bool(np.array_equal(got, np.array(want))) and all(
        np.array_equal(r, p @ v.T) for r, (p, v) in zip(products, mats, strict=True)) and all(
        np.array_equal(p, transform_segments(segs, (x, y), a))
        for p, (x, y, a) in zip(placed, poses.tolist(), strict=True))


FNS = _find()
AVAILABLE = _check(FNS)
"""Whether the compiled products are numpy's here (else the callers use numpy)."""

__all__ = ["AVAILABLE", "FNS", "dot", "matvec2", "matmul_t2", "place_segments"]
