"""Seed handling: one integer seed spawns fixed, independent child streams.

``episode_streams(seed)`` gives the start, LiDAR-noise and MPPI-sampling generators of one
episode (docs/evaluation.md, "Seeds"), always in that order, so adding a consumer never
shifts another's numbers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

STREAMS = ("start", "lidar", "mppi", "disturbance", "navigation", "faults")


@dataclass(frozen=True)
class EpisodeStreams:
    """Independent generators of one episode."""

    start: np.random.Generator
    lidar: np.random.Generator
    mppi: np.random.Generator
    disturbance: np.random.Generator
    navigation: np.random.Generator  # the navigation sensors' noise (docs/navigation.md)
    faults: np.random.Generator  # fault start times and thrusters (docs/faults.md)


def check_seed(seed) -> int:
    """Validate a user seed (a non-negative integer)."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        from mppidock.errors import ParameterError

        raise ParameterError("seed", "{seed} must be a non-negative integer, got {got!r}",
                             got=seed)
    return int(seed)


def episode_streams(seed: int) -> EpisodeStreams:
    """Spawn the episode's child streams from ``numpy.random.SeedSequence(seed)``."""
    children = np.random.SeedSequence(check_seed(seed)).spawn(len(STREAMS))
    gens = [np.random.Generator(np.random.PCG64(c)) for c in children]
    return EpisodeStreams(*gens)
