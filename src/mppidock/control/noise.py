"""MPPI sampling noise: ``Generator.standard_normal(shape, dtype=float32)``, bit for bit,
in 40% of the time.

NumPy draws float32 normals one at a time through the bit generator's ``next_uint32``
function pointer and its float32 ziggurat (Marsaglia and Tsang). :func:`standard_normal_f32`
draws the same 32-bit words in bulk (those of ``bit_generator.random_raw``: each 64-bit
output is the low, then the high half) and runs the same ziggurat, with NumPy's own
tables, in a numba loop. The numbers are identical, and the generator is left exactly where
NumPy would leave it (no word drawn beyond those NumPy would draw; a pending half word is
handed back through the ``has_uint32`` / ``uinteger`` state NumPy keeps for it), so any
later draw from the same generator is unchanged too.

This is done for PCG64, the default bit generator (the controller's): its ``next_uint32``
splits ``next_uint64`` that way and keeps the half word in its state. Any other bit generator,
a big-endian machine and a missing table module fall back to NumPy's own call, which gives
the same numbers at NumPy's speed. The tests check the equality and the generator state for
several bit generators.

PCG64's words are made here too (:func:`_pcg64_fill`: its 128-bit LCG step and XSL-RR
output, O'Neill's PCG64 as NumPy's ``pcg64.h`` writes it, in four interleaved chains), not
by ``random_raw``, which calls the bit generator through a function pointer per word: the
same words and end state (tested against ``random_raw``), ~2 instead of ~3 ns a word
(docs/costs.md, "Speed round 6b").

Measured on this project's 2-core machine, 4 x 10 x 1024 float32 values: 0.37 ms through NumPy,
0.15 ms here (``benchmarks/mppi_step.py``). The value's sign is taken without a branch (a
random one, mispredicted half the time): the ziggurat loop alone went from 265 to 119 us of
CPU time for those 40960 values (measured back to back under load, docs/costs.md "The kernel").
"""

from __future__ import annotations

import math
import sys

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

try:  # NumPy's float32 ziggurat tables (ziggurat_constants.h), as numba ships them.
    from numba.np.random import _constants as _zig
except ImportError:  # pragma: no cover - depends on the numba build
    _TABLES = None
else:
    _TABLES = (np.ascontiguousarray(_zig.ki_float, dtype=np.uint32),
               np.ascontiguousarray(_zig.wi_float, dtype=np.float32),
               np.ascontiguousarray(_zig.fi_float, dtype=np.float32),
               np.float32(_zig.ziggurat_nor_r_f), np.float32(_zig.ziggurat_nor_inv_r_f))


_F24 = np.float32(1.0 / 16777216.0)

# PCG64's 128-bit LCG multiplier (NumPy's pcg64.h, PCG_DEFAULT_MULTIPLIER_HIGH / _LOW; the
# PCG paper's default for 128-bit state, O'Neill 2014, pcg-random.org).
_PCG64_MULT = (2549297995355413924 << 64) + 4865540595714422341
_M64 = (1 << 64) - 1
_M128 = (1 << 128) - 1


@numba.njit(cache=True, inline="always")
def _next_float(words: np.ndarray, p: int) -> np.float32:
    """NumPy's ``next_float``: the top 24 bits of word ``p``, in [0, 1)."""
    return np.float32(words[p] >> np.uint32(8)) * _F24


@numba.njit(cache=True)
def _slow_value(words: np.ndarray, p: int, r: np.uint32, x: np.float32, fi: np.ndarray,
                r_f: np.float32, inv_r_f: np.float32):
    """The ziggurat's rare branches for word ``r`` (strip ``r & 0xff``, value ``x`` outside
    the strip's rectangle), words from ``p`` on: ``(value, next word, accepted)``;
    ``next word == -1`` when ``words`` runs out first."""
    n_words = words.shape[0]
    idx = r & np.uint32(0xFF)
    rabs = (r >> np.uint32(9)) & np.uint32(0x007FFFFF)
    if idx == 0:  # the tail beyond r_f
        while p + 1 < n_words:
            xx = -inv_r_f * np.log1p(-_next_float(words, p))
            yy = -np.log1p(-_next_float(words, p + 1))
            p += 2
            if yy + yy > xx * xx:
                x = -(r_f + xx) if (rabs >> np.uint32(8)) & np.uint32(1) else r_f + xx
                return x, p, True
        return x, -1, False
    if p >= n_words:
        return x, -1, False
    u = _next_float(words, p)
    ok = np.float64((fi[idx - 1] - fi[idx]) * u + fi[idx]) < math.exp(
        -0.5 * np.float64(x) * np.float64(x))
    return x, p + 1, ok


@numba.njit(cache=True, inline="always")
def _sign(r: np.uint32) -> np.float32:
    """+-1 from bit 8 of word ``r``, without a branch (a random one, mispredicted half the
    time, took half the loop's time): times +-1 is exactly the negation."""
    return np.float32(1.0) - np.float32(2.0) * np.float32((r >> np.uint32(8)) & np.uint32(1))


@numba.njit(cache=True)
def _ziggurat(words: np.ndarray, pos: int, out: np.ndarray, start: int, ki: np.ndarray,
              wi: np.ndarray, fi: np.ndarray, r_f: np.float32, inv_r_f: np.float32):
    """Fill ``out[start:]`` from the 32-bit ``words`` ``pos`` onward (NumPy's
    ``random_standard_normal_f``, with the same float32 / float64 arithmetic); stop early
    when a value would need a word past the end. Returns ``(next out index, next word)``:
    the words of an unfinished value are not consumed."""
    n_words = words.shape[0]
    n_out = out.shape[0]
    i = start
    p = pos
    while i < n_out:
        if p >= n_words:
            return i, p
        # The run of words up to the next one off the fast path (98.5 % of words take it),
        # in a loop of its own: one test per word and none of the rare branches' bookkeeping
        # (a draw 5-6 % faster than with one loop for both, docs/costs.md "Speed round 11").
        m = min(n_out - i, n_words - p)
        q = 0
        while q < m:
            r = words[p + q]
            idx = r & np.uint32(0xFF)
            rabs = (r >> np.uint32(9)) & np.uint32(0x007FFFFF)
            if rabs >= ki[idx]:  # the wedges and the tail: below
                break
            out[i + q] = np.float32(rabs) * wi[idx] * _sign(r)
            q += 1
        i += q
        p += q
        if q == m:
            continue
        first = p
        r = words[p]
        p += 1
        idx = r & np.uint32(0xFF)
        rabs = (r >> np.uint32(9)) & np.uint32(0x007FFFFF)
        x, p, ok = _slow_value(words, p, r, np.float32(rabs) * wi[idx] * _sign(r), fi, r_f,
                               inv_r_f)
        if p < 0:
            return i, first
        if ok:  # else rejected: this value starts again at the next word
            out[i] = x
            i += 1
    return i, p


def _lcg_output(mult: int):
    """An intrinsic ``(hi, lo, inc_hi, inc_lo) -> (hi, lo, output)``: the 128-bit state
    ``(hi, lo)`` stepped by ``state * mult + inc`` (mod 2^128) and the XSL-RR output of the
    new state, ``rotr64(hi ^ lo, hi >> 58)``, as NumPy's ``pcg64_next64`` makes them
    (``mult``: PCG64's multiplier for one step, or its power for a jump). LLVM's 128-bit
    integers (numba has none): the multiply is the CPU's 64 x 64 -> 128 one."""

    @intrinsic
    def lcg(typingctx, hi, lo, inc_hi, inc_lo):
        u64 = types.uint64
        sig = types.UniTuple(u64, 3)(u64, u64, u64, u64)

        def codegen(context, builder, signature, args):
            i64, i128 = ir.IntType(64), ir.IntType(128)
            sixty4 = ir.Constant(i128, 64)

            def wide(h, low):
                return builder.or_(builder.shl(builder.zext(h, i128), sixty4),
                                   builder.zext(low, i128))

            state = builder.add(builder.mul(wide(args[0], args[1]), ir.Constant(i128, mult)),
                                wide(args[2], args[3]))
            new_hi = builder.trunc(builder.lshr(state, sixty4), i64)
            new_lo = builder.trunc(state, i64)
            xored = builder.xor(new_hi, new_lo)
            rot = builder.lshr(new_hi, ir.Constant(i64, 58))
            # rotate right by rot: (x >> rot) | (x << (-rot & 63)), one ror instruction
            left = builder.and_(builder.neg(rot), ir.Constant(i64, 63))
            out = builder.or_(builder.lshr(xored, rot), builder.shl(xored, left))
            return context.make_tuple(builder, signature.return_type, [new_hi, new_lo, out])

        return sig, codegen

    return lcg


_LANES = 4  # independent LCG chains _pcg64_fill interleaves
_pcg64_next = _lcg_output(_PCG64_MULT)
# Four steps at once: state_(n+4) = MULT^4 state_n + inc (MULT^3 + MULT^2 + MULT + 1).
_pcg64_jump = _lcg_output(pow(_PCG64_MULT, _LANES, 1 << 128))


@numba.njit(cache=True)
def _pcg64_fill(st: np.ndarray, out: np.ndarray) -> None:
    """``out`` ``(n,)`` uint64 filled with the next PCG64 outputs of the state
    ``st = [state hi, state lo, inc hi, inc lo, jump inc hi, jump inc lo]`` (the last two
    ``inc (MULT^3 + MULT^2 + MULT + 1)`` mod 2^128), whose state is advanced past them in
    place: ``bit_generator.random_raw(n)``'s words and end state, without a call through the
    bit generator's function pointer per word. The words are made by four chains, word
    ``q`` by chain ``q % 4`` four steps on from word ``q - 4`` (the same integer
    arithmetic as stepping four times, so the same words), which the CPU runs side by side
    instead of waiting out each multiply of one chain."""
    n = out.shape[0]
    ihi = st[2]
    ilo = st[3]
    h3 = st[0]
    l3 = st[1]
    q = 0
    if n >= 2 * _LANES:
        h0, l0, out[0] = _pcg64_next(h3, l3, ihi, ilo)
        h1, l1, out[1] = _pcg64_next(h0, l0, ihi, ilo)
        h2, l2, out[2] = _pcg64_next(h1, l1, ihi, ilo)
        h3, l3, out[3] = _pcg64_next(h2, l2, ihi, ilo)
        jhi = st[4]
        jlo = st[5]
        q = _LANES
        while q + _LANES <= n:
            h0, l0, out[q] = _pcg64_jump(h0, l0, jhi, jlo)
            h1, l1, out[q + 1] = _pcg64_jump(h1, l1, jhi, jlo)
            h2, l2, out[q + 2] = _pcg64_jump(h2, l2, jhi, jlo)
            h3, l3, out[q + 3] = _pcg64_jump(h3, l3, jhi, jlo)
            q += _LANES
    while q < n:  # chain 3 holds the state of word q - 1
        h3, l3, out[q] = _pcg64_next(h3, l3, ihi, ilo)
        q += 1
    st[0] = h3
    st[1] = l3


@numba.njit(cache=True)
def _pcg64_normals(st: np.ndarray, flat: np.ndarray, buffered: np.uint64, has_buffered: bool,
                   ki: np.ndarray, wi: np.ndarray, fi: np.ndarray, r_f: np.float32,
                   inv_r_f: np.float32):
    """:func:`standard_normal_f32`'s rounds for PCG64, compiled (one call instead of a
    few Python rounds of three calls each): ``flat`` filled from the state ``st`` (as
    :func:`_pcg64_fill` takes it, advanced in place), NumPy's buffered high half word
    ``buffered`` first when ``has_buffered``. Returns ``(pending, last high word, outputs
    drawn + buffered)``: whether a drawn word is left unused (NumPy's ``has_uint32``) and
    the high half of the last 64-bit output (its ``uinteger``)."""
    n = flat.shape[0]
    done = 0
    pos = 0
    raw = np.empty(1 if has_buffered else 0, dtype=np.uint64)
    if has_buffered:
        raw[0] = buffered << np.uint64(32)
        pos = 1
        done, pos = _ziggurat(raw.view(np.uint32), pos, flat, 0, ki, wi, fi, r_f, inv_r_f)
    while done < n:
        # Words not yet used (the buffered half) come along into the next batch; then whole
        # 64-bit outputs, as few as can be needed (every value takes at least one word).
        first = pos >> 1
        nkeep = raw.shape[0] - first
        pos &= 1
        need = (n - done) - (2 * nkeep - pos)
        m = max(1, (need + 1) // 2)
        batch = np.empty(nkeep + m, dtype=np.uint64)
        batch[:nkeep] = raw[first:]
        _pcg64_fill(st, batch[nkeep:])
        raw = batch
        done, pos = _ziggurat(raw.view(np.uint32), pos, flat, done, ki, wi, fi, r_f, inv_r_f)
    nraw = raw.shape[0]
    last = raw[nraw - 1] >> np.uint64(32) if nraw else np.uint64(0)
    return pos < 2 * nraw, last, nraw


def _pcg64_vector(pcg: dict) -> np.ndarray:
    """The PCG64 state dict ``pcg`` (``bit_generator.state["state"]``: ``{"state": int,
    "inc": int}``) as :func:`_pcg64_fill` takes it."""
    s, inc = pcg["state"], pcg["inc"]
    m = _PCG64_MULT
    jump = (inc * (1 + m + m * m + m * m * m)) & _M128
    return np.array([s >> 64, s & _M64, inc >> 64, inc & _M64, jump >> 64, jump & _M64],
                    dtype=np.uint64)


def _pcg64_store(pcg: dict, st: np.ndarray) -> None:
    """The state ``st`` advanced by :func:`_pcg64_fill` written back into ``pcg``."""
    pcg["state"] = (int(st[0]) << 64) | int(st[1])


def standard_normal_f32(rng: np.random.Generator, shape) -> np.ndarray:
    """``rng.standard_normal(shape, dtype=np.float32)``: the same values and the same
    generator state afterwards, drawn faster where the bit generator allows (module doc)."""
    bitgen = rng.bit_generator
    state = bitgen.state
    if _TABLES is None or state.get("bit_generator") != "PCG64" or sys.byteorder != "little":
        return rng.standard_normal(shape, dtype=np.float32)
    out = np.empty(shape, dtype=np.float32)
    ki, wi, fi, r_f, inv_r_f = _TABLES
    # its words made and its rounds run compiled, its state advanced in ``state``
    st = _pcg64_vector(state["state"])
    pending, last, nraw = _pcg64_normals(
        st, out.reshape(-1), np.uint64(state["uinteger"] if state["has_uint32"] else 0),
        bool(state["has_uint32"]), ki, wi, fi, r_f, inv_r_f)
    _pcg64_store(state["state"], st)
    # NumPy buffers the high half of every output drawn for its next_uint32 (uinteger keeps
    # the last one even once used) and flags it pending while it is unused.
    state["has_uint32"] = int(pending)
    if nraw:
        state["uinteger"] = int(last)
    bitgen.state = state
    return out


def knot_gain(lowpass_s: float, horizon: int, knots: int, dt: float) -> float:
    """The first-order filter's coefficient ``a = exp(-spacing / lowpass_s)`` between two
    successive noise knots (``spacing = (horizon - 1) dt / (knots - 1)`` s apart, as
    :func:`mppidock.control.kernel.perturb` spreads them); 0 (white) when ``lowpass_s`` is
    0 or there is a single knot."""
    if lowpass_s <= 0 or knots < 2 or horizon < 2:
        return 0.0
    spacing = (horizon - 1) * dt / (knots - 1)
    return math.exp(-spacing / lowpass_s)


def lowpass_knots(eps: np.ndarray, a: float) -> None:
    """Low-pass (first-order autoregressive) exploration noise, in place.

    ``eps`` ``(4, knots, K)`` holds independent standard normals; afterwards knot ``j`` is
    ``e_j = a e_(j-1) + sqrt(1 - a^2) w_j`` with ``e_0 = w_0``: still standard normal at
    every knot (the variance ``a^2 + 1 - a^2 = 1`` is kept, so ``Sigma`` means the same),
    with correlation ``a^|i - j|`` between knots ``i`` and ``j`` (``a`` from
    :func:`knot_gain`). A stationary Gauss-Markov sequence: the discrete form of the
    Ornstein-Uhlenbeck process (docs/mppi.md, "Smoothing"). No draws of its own: the
    randomness is the caller's ``eps``, from its seeded generator."""
    if not 0.0 <= a < 1.0:
        raise ValueError(f"the low-pass coefficient must be in [0, 1), got {a!r}")
    if a == 0.0:
        return
    b = eps.dtype.type(math.sqrt(1.0 - a * a))
    a = eps.dtype.type(a)
    for j in range(1, eps.shape[1]):
        eps[:, j] = a * eps[:, j - 1] + b * eps[:, j]
