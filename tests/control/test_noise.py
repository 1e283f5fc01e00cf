"""MPPI sampling noise: noise.standard_normal_f32 equals Generator.standard_normal(float32)
value for value and leaves the generator in the same state, for every bit generator."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mppidock.control import noise
from mppidock.control.noise import standard_normal_f32

BIT_GENERATORS = [np.random.PCG64, np.random.PCG64DXSM, np.random.Philox, np.random.SFC64,
                  np.random.MT19937]  # all but PCG64 through NumPy's own call


def same_state(a, b) -> bool:
    """Bit generator states (dicts, some holding arrays) equal."""
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(same_state(a[k], b[k]) for k in a)
    return bool(np.array_equal(a, b))


def twins(bitgen, seed):
    return np.random.Generator(bitgen(seed)), np.random.Generator(bitgen(seed))


@pytest.mark.parametrize("bitgen", BIT_GENERATORS)
def test_same_values_and_state_as_numpy(bitgen):
    ours, numpys = twins(bitgen, 7)
    # Odd sizes leave a half word buffered, so the next call starts from it; 0 and 1 are the
    # edges; (4, 10, 1024) is the controller's default draw.
    for shape in [(3,), (4, 10, 1024), 1, (0,), (7, 5), 1, (4, 10, 1024), (2, 3, 1)]:
        want = numpys.standard_normal(shape, dtype=np.float32)
        got = standard_normal_f32(ours, shape)
        assert got.dtype == np.float32 and got.shape == want.shape
        np.testing.assert_array_equal(got, want)
        assert same_state(ours.bit_generator.state, numpys.bit_generator.state)
    # Whatever is drawn next, of any kind, is unchanged too.
    np.testing.assert_array_equal(ours.random(5), numpys.random(5))
    np.testing.assert_array_equal(ours.integers(0, 2**31, 5), numpys.integers(0, 2**31, 5))


def test_rare_branches_match():
    """A million values: about 15 000 words go through the wedge test (one word more,
    sometimes rejected) and about 260 through the tail beyond 3.65 (log1p, two words a try)."""
    ours, numpys = twins(np.random.PCG64, 2026)
    want = numpys.standard_normal(1_000_003, dtype=np.float32)
    got = standard_normal_f32(ours, 1_000_003)
    np.testing.assert_array_equal(got, want)
    assert np.abs(got).max() > 3.65  # the tail was reached
    assert same_state(ours.bit_generator.state, numpys.bit_generator.state)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), sizes=st.lists(st.integers(0, 3000), min_size=1,
                                                      max_size=4))
def test_any_sequence_of_draws(seed, sizes):
    ours, numpys = twins(np.random.PCG64, seed)
    for n in sizes:
        np.testing.assert_array_equal(standard_normal_f32(ours, n),
                                      numpys.standard_normal(n, dtype=np.float32))
    assert same_state(ours.bit_generator.state, numpys.bit_generator.state)


def test_batches_resume_mid_value():
    """Words handed over in small batches (a value's words split across two) give the same
    values as one batch: a partly read value is read again from its first word."""
    raw = np.random.Generator(np.random.PCG64(3)).bit_generator.random_raw(60_000)
    words = raw.view(np.uint32)
    tables = noise._TABLES
    whole = np.empty(100_000, dtype=np.float32)
    n_whole, _ = noise._ziggurat(words, 0, whole, 0, *tables)
    pieces = np.empty_like(whole)
    done, pos, end = 0, 0, 0
    while end < words.shape[0]:
        end = min(words.shape[0], end + 37)
        done, pos = noise._ziggurat(words[:end], pos, pieces, done, *tables)
    assert done == n_whole
    np.testing.assert_array_equal(pieces[:done], whole[:n_whole])


def test_lowpass_knots_keeps_unit_variance_and_correlates_neighbours():
    """MPPIConfig.noise_lowpass_s: first-order filtered knots, standard normal at each knot,
    correlation a^|i - j| between knots; a = 0 leaves the white noise as drawn."""
    a = noise.knot_gain(1.0, 50, 10, 0.1)  # knots 49 x 0.1 / 9 = 0.544 s apart, tau 1 s
    assert a == pytest.approx(np.exp(-4.9 / 9))
    eps = np.random.default_rng(3).standard_normal((4, 10, 20000), dtype=np.float32)
    white = eps.copy()
    noise.lowpass_knots(eps, a)
    np.testing.assert_array_equal(eps[:, 0], white[:, 0])  # e_0 = w_0
    assert np.allclose(eps.std(axis=(0, 2)), 1.0, atol=0.02)
    x = eps.transpose(1, 0, 2).reshape(10, -1).astype(float)
    corr = np.corrcoef(x)
    for lag in (1, 2, 4):
        assert np.diag(corr, lag).mean() == pytest.approx(a ** lag, abs=0.02)
    before = white.copy()
    noise.lowpass_knots(white, 0.0)
    np.testing.assert_array_equal(white, before)
    assert noise.knot_gain(0.0, 50, 10, 0.1) == 0.0 and noise.knot_gain(1.0, 50, 1, 0.1) == 0.0
    with pytest.raises(ValueError, match="low-pass"):
        noise.lowpass_knots(eps, 1.0)
