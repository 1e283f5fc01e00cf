"""The LiDAR.

Part of :mod:`mppidock.config` (import from there)."""

from __future__ import annotations

from dataclasses import dataclass

from mppidock import bounds
from mppidock.config.checks import _check_positive, _check_range


@dataclass(frozen=True)
class LidarConfig:
    """2D LiDAR at the vessel center (paper "Sensor Simulation")."""

    n_beams: int = 3600  # 0.1 deg resolution (paper)
    max_range: float = 50.0  # m (paper)
    noise_sigma: float = 0.1  # m, Gaussian range noise at zero range (paper)
    rate_hz: float = 5.0  # Hz (paper)
    mount_height: float = 0.3  # m above the water (PyBullet rays; the 2D world ignores it)
    # --- failure modes of a real sensor on the water (docs/perception.md, "The sensor");
    # all off by default, so the paper's sensor and every default result are unchanged ---
    # m/m, range noise grows with range: sigma(r) = noise_sigma + noise_per_m * r, in
    # [0, 0.1] (a 2D time-of-flight LiDAR's datasheet accuracy is typically quoted as a
    # constant plus a fraction of range)
    noise_per_m: float = 0.0
    dropout: float = 0.0  # -, fraction of beams with no return (inf), in [0, 1]
    # -, fraction of beams returning from spray at a random range uniform in
    # [0, spurious_range) (the nearer of that and the true return), in [0, 1]
    spurious: float = 0.0
    # m, > 0: spray returns lie closer than this (those beyond max_range read no return)
    spurious_range: float = 5.0

    def __post_init__(self) -> None:
        if (not isinstance(self.n_beams, int) or self.n_beams < 1
                or self.n_beams > bounds.MAX_BEAMS):
            raise ValueError(f"n_beams must be an integer in [1, {bounds.MAX_BEAMS}], got "
                             f"{self.n_beams!r}")
        _check_positive("max_range", self.max_range)
        _check_positive("noise_sigma", self.noise_sigma, allow_zero=True)
        _check_positive("rate_hz", self.rate_hz)
        _check_positive("mount_height", self.mount_height, allow_zero=True)
        _check_range("noise_per_m", self.noise_per_m, 0.0, 0.1)
        _check_range("dropout", self.dropout, 0.0, 1.0)
        _check_range("spurious", self.spurious, 0.0, 1.0)
        _check_positive("spurious_range", self.spurious_range)
