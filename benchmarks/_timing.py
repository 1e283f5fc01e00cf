"""Shared timing helpers for the benchmark scripts (they print; nothing asserts on time)."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np


def timeit(fn: Callable[[], object], repeats: int, warmup: int = 5) -> tuple[float, float]:
    """Median and p90 of ``fn()`` in milliseconds (after ``warmup`` untimed calls)."""
    for _ in range(warmup):
        fn()
    samples = np.empty(repeats)
    for i in range(repeats):
        t0 = time.perf_counter()
        fn()
        samples[i] = time.perf_counter() - t0
    return float(np.median(samples) * 1e3), float(np.percentile(samples, 90) * 1e3)


def report(label: str, median_ms: float, p90_ms: float, note: str = "") -> None:
    """One aligned line: label, median and p90 [ms], an optional note."""
    print(f"{label:<52s} median {median_ms:8.4f} ms   p90 {p90_ms:8.4f} ms{note}")
