"""Navigation-sensor and filter settings (docs/navigation.md): one frozen dataclass.

Off by default (``enabled = False``): the controller and perception then read the plant's
true state, as in the ``paper`` and ``default`` presets. The ``realistic`` preset
(:func:`mppidock.config.realistic_config`) turns it on. Typical values and their sources are
tabulated in docs/navigation.md; each constant below names its source in a comment.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


def _number(name: str, value, lo: float = 0.0, hi: float = math.inf, *,
            open_lo: bool = False) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    if value < lo or value > hi or (open_lo and value == lo):
        lo_s = f"> {lo:g}" if open_lo else f">= {lo:g}"
        raise ValueError(f"{name} must be {lo_s}" + (f" and <= {hi:g}" if hi < math.inf
                                                     else "") + f", got {value!r}")


@dataclass(frozen=True)
class NavigationConfig:
    """Own-ship navigation sensors (GNSS, compass, gyro, speed log) and the EKF fusing them.

    Sensor errors (docs/navigation.md, "Sensors"): each reading is truth + bias + white
    noise. The GNSS bias is a first-order Gauss-Markov process per axis (stationary standard
    deviation ``gnss_bias_sigma``, time constant ``gnss_bias_tau_s``) plus an optional
    constant offset; the gyro bias starts at ``N(0, gyro_bias_sigma)`` and random-walks.
    """

    enabled: bool = False  # False: controller and perception read the true state
    # --- GNSS position (world x, y) ---
    # Hz; u-blox NEO-M8 data sheet: navigation update rate up to 10 Hz (docs/navigation.md)
    gnss_rate_hz: float = 1.0
    gnss_sigma: float = 1.0  # m, white noise per axis (NEO-M8: 2.5 m CEP ~ 2.1 m sigma)
    # m, stationary std of the Gauss-Markov bias per axis (Farrell 2008, ch. 8: GPS
    # pseudorange errors of a few metres correlated over minutes)
    gnss_bias_sigma: float = 1.0
    gnss_bias_tau_s: float = 300.0  # s, bias correlation time (Farrell 2008: ~minutes)
    gnss_bias_x: float = 0.0  # m, constant world-frame offset added to every fix
    gnss_bias_y: float = 0.0  # m
    # --- compass / AHRS heading ---
    compass_rate_hz: float = 10.0  # Hz
    compass_sigma_deg: float = 1.0  # deg, white noise (MEMS AHRS heading: ~1 deg RMS)
    compass_bias_deg: float = 0.0  # deg, constant bias (uncalibrated deviation)
    # --- gyro yaw rate ---
    gyro_rate_hz: float = 10.0  # Hz
    # rad/s, white noise per sample (BMI088: 0.014 deg/s/sqrt(Hz) x sqrt(5 Hz) = 5.5e-4)
    gyro_sigma: float = 5.5e-4
    gyro_bias_sigma: float = 0.002  # rad/s, turn-on bias std (~0.1 deg/s, MEMS)
    gyro_bias_walk: float = 1.0e-5  # rad/s/sqrt(s), bias random walk
    # --- speed log (body u, v; a DVL or the GNSS Doppler velocity rotated) ---
    speed_log: bool = True
    speed_rate_hz: float = 5.0  # Hz
    speed_sigma: float = 0.05  # m/s (NEO-M8 velocity accuracy 0.05 m/s)
    # --- the EKF (docs/navigation.md, "Filter"): process noise per sqrt(s) ---
    q_pos: float = 0.02  # m/sqrt(s)
    q_psi: float = 0.001  # rad/sqrt(s): small, the gyro integrates the heading
    q_vel: float = 0.01  # m/s/sqrt(s): unmodelled wind and thrust errors
    q_r: float = 0.01  # rad/s/sqrt(s)
    q_current: float = 0.005  # m/s/sqrt(s), the estimated current's random walk
    current_sigma: float = 0.3  # m/s, its initial std (a harbour current: tenths of m/s)
    # GNSS fixes whose innovation exceeds this Mahalanobis distance (chi2, 2 dof, 0.9999:
    # 18.4) are not fused: a multipath jump is rejected until the filter's covariance grows
    gnss_gate: float = 18.4
    # --- dock-relative final approach (docs/navigation.md, "Dock-relative approach") ---
    dock_relative: bool = True
    dock_relative_radius: float = 15.0  # m from the estimated dock center
    dock_fix_sigma: float = 0.05  # m, std of the LiDAR pose fix per axis
    dock_fix_sigma_deg: float = 1.0  # deg
    # --- the local frame (docs/navigation.md, "Local frame") ---
    # s: the controller and the perception work in a frame that takes up each GNSS
    # correction's position jump and lets it in over this time constant (the filter's motion
    # passes at once), so that scans and the dock track are not shaken by the 1 Hz fixes'
    # noise; 0: the filter's estimate itself
    local_tau_s: float = 60.0

    def __post_init__(self) -> None:
        if not isinstance(self.enabled, bool):
            raise ValueError(f"enabled must be true or false, got {self.enabled!r}")
        for name in ("speed_log", "dock_relative"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name} must be true or false, got {getattr(self, name)!r}")
        for name in ("gnss_rate_hz", "compass_rate_hz", "gyro_rate_hz", "speed_rate_hz"):
            _number(name, getattr(self, name), 0.0, 100.0, open_lo=True)
        for name in ("gnss_sigma", "gnss_bias_sigma", "compass_sigma_deg", "gyro_sigma",
                     "gyro_bias_sigma", "gyro_bias_walk", "speed_sigma", "q_pos", "q_psi",
                     "q_vel", "q_r", "q_current", "current_sigma"):
            _number(name, getattr(self, name))
        _number("gnss_bias_tau_s", self.gnss_bias_tau_s, 0.0, open_lo=True)
        for name in ("gnss_bias_x", "gnss_bias_y"):
            _number(name, getattr(self, name), -100.0, 100.0)
        _number("compass_bias_deg", self.compass_bias_deg, -180.0, 180.0)
        _number("gnss_gate", self.gnss_gate, 0.0, open_lo=True)
        _number("dock_relative_radius", self.dock_relative_radius, 0.0, open_lo=True)
        _number("dock_fix_sigma", self.dock_fix_sigma, 0.0, open_lo=True)
        _number("dock_fix_sigma_deg", self.dock_fix_sigma_deg, 0.0, open_lo=True)
        _number("local_tau_s", self.local_tau_s, 0.0, 1e5)
