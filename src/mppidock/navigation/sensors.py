"""Own-ship navigation sensors: GNSS, compass, gyro and speed log (docs/navigation.md).

Each sensor samples the plant's true state at its own rate (a whole number of samples per
simulated second, taken on the control ticks) and reports truth + bias + white noise:

* GNSS: world ``(x, y)`` [m]; bias = first-order Gauss-Markov process per axis
  ``b_k+1 = a b_k + sqrt(1 - a^2) sigma_b w_k``, ``a = exp(-dt / tau)`` (stationary std
  ``sigma_b``), started from its stationary distribution, plus a constant offset;
* compass: heading ``psi`` [rad] (wrapped) with a constant bias;
* gyro: yaw rate ``r`` [rad/s] with a bias that starts at ``N(0, sigma)`` and random-walks;
* speed log: body velocity ``(u, v)`` [m/s].

All randomness comes from one ``numpy.random.Generator`` (the episode's ``navigation``
stream, :mod:`mppidock.sim.seeding`). Faults (:mod:`mppidock.faults`) act through the
optional ``faults`` object: ``gnss_available(t)``, ``gnss_offset(t)`` (2,) and
``compass_offset(t)`` [rad].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mppidock.navigation.config import NavigationConfig
from mppidock.world.frames import wrap_angle_scalar


@dataclass(frozen=True)
class NavReading:
    """The readings taken at one tick (``None``: that sensor did not sample)."""

    t: float
    gnss: np.ndarray | None = None  # (2,) world x, y [m]
    compass: float | None = None  # heading [rad]
    gyro: float | None = None  # yaw rate [rad/s]
    speed: np.ndarray | None = None  # (2,) body u, v [m/s]


def _due(k: int, dt: float, rate: float) -> bool:
    """A sensor at ``rate`` samples at tick ``k`` (time ``k dt``) when a new sample period
    has begun since tick ``k - 1``."""
    if k == 0:
        return True
    now = math.floor(k * dt * rate + 1e-9)
    return now > math.floor((k - 1) * dt * rate + 1e-9)


class NavSensors:
    """The sensors of one episode.

    Parameters
    ----------
    config : NavigationConfig
    dt : float
        Control period [s] (the sensors sample on its ticks).
    rng : numpy.random.Generator
        The episode's navigation stream.
    faults : object, optional
        Fault hooks (see the module docstring).
    """

    def __init__(self, config: NavigationConfig, dt: float, rng: np.random.Generator,
                 faults=None) -> None:
        self.config = config
        self.dt = float(dt)
        self.rng = rng
        self.faults = faults
        self.reset()

    def reset(self) -> None:
        c = self.config
        self.gnss_bias = c.gnss_bias_sigma * self.rng.standard_normal(2)
        self.gyro_bias = c.gyro_bias_sigma * float(self.rng.standard_normal())
        self._k = 0
        self._t_gnss: float | None = None  # time of the last GNSS sample (bias propagation)

    def sample(self, k: int, state: np.ndarray) -> NavReading:
        """The readings at tick ``k`` of the true state ``state`` ``(6,)``."""
        c, dt, rng = self.config, self.dt, self.rng
        t = k * dt
        steps = max(0, k - self._k)
        if steps and c.gyro_bias_walk > 0:
            self.gyro_bias += c.gyro_bias_walk * math.sqrt(steps * dt) * float(
                rng.standard_normal())
        self._k = k
        gnss = compass = gyro = speed = None
        f = self.faults
        if _due(k, dt, c.gnss_rate_hz):
            if self._t_gnss is not None:
                a = math.exp(-(t - self._t_gnss) / c.gnss_bias_tau_s)
                self.gnss_bias = (a * self.gnss_bias + math.sqrt(max(0.0, 1 - a * a))
                                  * c.gnss_bias_sigma * rng.standard_normal(2))
            self._t_gnss = t
            noise = c.gnss_sigma * rng.standard_normal(2)
            if f is None or f.gnss_available(t):
                gnss = (state[:2] + self.gnss_bias + noise
                        + np.array([c.gnss_bias_x, c.gnss_bias_y]))
                if f is not None:
                    gnss = gnss + f.gnss_offset(t)
        if _due(k, dt, c.compass_rate_hz):
            bias = math.radians(c.compass_bias_deg)
            if f is not None:
                bias += f.compass_offset(t)
            # the scalar wrap: wrap_angle's numbers (frames.py), on a Python float
            compass = wrap_angle_scalar(float(state[2]) + bias + math.radians(
                c.compass_sigma_deg) * float(rng.standard_normal()))
        if _due(k, dt, c.gyro_rate_hz):
            gyro = float(state[5] + self.gyro_bias + c.gyro_sigma * float(rng.standard_normal()))
        if c.speed_log and _due(k, dt, c.speed_rate_hz):
            speed = state[3:5] + c.speed_sigma * rng.standard_normal(2)
        return NavReading(t, gnss, compass, gyro, speed)
