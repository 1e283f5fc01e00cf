"""mppidock.npsum gives numpy's float64 sums to the last bit (the compiled perception fits and
the fault detector's diagnosis rely on it to keep numpy's numbers)."""

from __future__ import annotations

import math

import numpy as np

from mppidock.npsum import np_sum, pairwise_sum


def test_pairwise_sum_is_numpys_add_reduce_on_any_run():
    rng = np.random.default_rng(0)
    for n in list(range(0, 300)) + [1023, 1024, 1025, 3600, 20001]:
        a = rng.normal(size=n) * 10.0 ** rng.uniform(-3, 3, size=n)
        assert pairwise_sum(a, 0, n) == np.add.reduce(a), n
        if n > 3:
            assert pairwise_sum(a, 3, n - 3) == np.add.reduce(a[3:]), n


def test_np_sum_is_numpys_sum():
    rng = np.random.default_rng(4)
    for n in list(range(1, 140)) + [255, 256, 257, 1000, 5000]:
        a = rng.standard_normal(n) * 10.0 ** rng.integers(-8, 8, n)
        assert np_sum(a) == float(a.sum()), n
    assert math.copysign(1.0, np_sum(np.full(9, -0.0))) == 1.0  # numpy starts from +0.0


def test_a_plain_loop_would_not_do():
    # the reason the module exists: a running sum rounds differently on most long runs
    rng = np.random.default_rng(1)
    differs = 0
    for _ in range(50):
        a = rng.normal(size=500) * 10.0 ** rng.uniform(-3, 3, size=500)
        running = 0.0
        for x in a:
            running += x
        differs += running != np_sum(a)
    assert differs > 25
