"""The environments' action space: a :class:`gymnasium.spaces.Box` whose ``sample()`` draws
the same numbers as Gymnasium's, faster.

Gymnasium's ``Box.sample`` classifies every coordinate (unbounded, bounded below, above,
both) with boolean masks and draws each class on every call, about 30 microseconds on this
project's reference machine: a fifth of a ``DockingState-v0`` step with random actions
(``benchmarks/env_step.py``, docs/gym.md "Throughput"). Every coordinate of the action box
is bounded on both sides and the dtype is float, so the draw reduces to the one
``uniform(low, high)`` call Gymnasium makes for its bounded class (the empty draws of the
other classes take nothing from the generator), and that to ``low + (high - low) * u`` with
``u`` from ``Generator.random``: what NumPy's ``uniform`` computes in double precision, here
without its broadcasting of the bounds on every call (~2 instead of ~30 microseconds). The
same values from the same seed, tested against ``Box.sample`` in tests/test_envs.py. Masks
and probabilities, which Box does not support, and any other box take Gymnasium's path.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces


class ActionBox(spaces.Box):
    """A float :class:`~gymnasium.spaces.Box` with a fast path in :meth:`sample` when every
    coordinate is bounded on both sides (the environments' thrust box)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._uniform_only = bool(self.dtype.kind == "f" and self.is_bounded("both"))
        self._low64 = self.low.astype(np.float64)
        self._range64 = self.high.astype(np.float64) - self._low64

    def sample(self, mask=None, probability=None):
        """A random action: Gymnasium's ``Box.sample`` values for the same generator state
        (see the module docstring)."""
        if mask is None and probability is None and self._uniform_only:
            u = self.np_random.random(self.shape)
            return (self._low64 + self._range64 * u).astype(self.dtype)
        return super().sample(mask=mask, probability=probability)
