"""Extended Kalman filter for own-ship navigation on the 3-DOF model (docs/navigation.md).

State ``x = [x, y, psi, u, v, r, b_g, c_x, c_y]``: the vessel state of
:mod:`mppidock.vessel.model`, the gyro bias [rad/s] and a constant world-frame current
[m/s] (random walks). Prediction runs the one vessel model
(:func:`~mppidock.vessel.model.rk4_single`, the plant's integrator, with the estimated
current) over one control period with the commanded (saturated) thrust; its Jacobian is
taken by forward differences of that same function (compiled, :func:`_predict`).
Measurements are linear in the state:

=========  ==================  =========================================
sensor     ``z``               ``H x``
=========  ==================  =========================================
GNSS       world ``(x, y)``    ``(x, y)`` (gated by Mahalanobis distance)
compass    ``psi``             ``psi`` (innovation wrapped)
gyro       ``r``               ``r + b_g``
speed log  body ``(u, v)``     ``(u, v)``
dock fix   ``(x, y, psi)``     ``(x, y, psi)`` (the LiDAR pose fix near the berth)
=========  ==================  =========================================

The filter starts from the first GNSS fix and compass heading, at rest (an episode starts
at rest), with their sensor variances.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from mppidock.config import VesselParams
from mppidock.navigation.config import NavigationConfig
from mppidock.vessel.model import param_vector, rk4_single
from mppidock.world.frames import wrap_angle_jit

N_NAV = 9
_FD_STEP = 1e-6  # forward-difference step of the Jacobian (state units)


@numba.njit(cache=True, error_model="numpy")
def _predict(x: np.ndarray, P: np.ndarray, f: np.ndarray, p: np.ndarray, w: np.ndarray,
             dt: float, Q: np.ndarray) -> np.ndarray:
    """``x`` (7,) one period ahead (the model, RK4) and ``F P F^T + Q``; returns the new P
    (``x`` is updated in place). ``F`` by forward differences of the same model."""
    x6 = x[:6].copy()
    wc = w.copy()
    wc[0] += x[7]  # the estimated current (world vx, vy) [m/s]
    wc[1] += x[8]
    base = rk4_single(x6, f, p, wc, dt, 1)
    F = np.eye(N_NAV)
    for j in range(6):
        xp = x6.copy()
        xp[j] += _FD_STEP
        col = rk4_single(xp, f, p, wc, dt, 1)
        for i in range(6):
            F[i, j] = (col[i] - base[i]) / _FD_STEP
    for j in range(2):
        wp = wc.copy()
        wp[j] += _FD_STEP
        col = rk4_single(x6, f, p, wp, dt, 1)
        for i in range(6):
            F[i, 7 + j] = (col[i] - base[i]) / _FD_STEP
    for i in range(6):
        x[i] = base[i]
    x[2] = wrap_angle_jit(x[2])
    return F @ P @ F.T + Q


@numba.njit(cache=True, error_model="numpy")
def _update(x: np.ndarray, P: np.ndarray, H: np.ndarray, z: np.ndarray, R: np.ndarray,
            angle: int, gate: float) -> bool:
    """Fuse ``z = H x + v``, ``v ~ N(0, R)`` in place (Joseph form); ``angle``: the entry of
    ``z`` that is a heading (innovation wrapped; -1: none); ``gate`` > 0: not fused when
    the innovation's squared Mahalanobis distance exceeds it. Returns whether fused."""
    y = z - H @ x
    if angle >= 0:
        y[angle] = wrap_angle_jit(y[angle])
    PHt = P @ H.T
    S = H @ PHt + R
    S_inv = np.linalg.inv(S)
    if gate > 0.0 and y @ (S_inv @ y) > gate:
        return False
    K = PHt @ S_inv
    x += K @ y
    x[2] = wrap_angle_jit(x[2])
    I_KH = np.eye(x.shape[0]) - K @ H
    P[:, :] = I_KH @ P @ I_KH.T + K @ R @ K.T
    return True


@numba.njit(cache=True, error_model="numpy")
def _gnss_fix(x: np.ndarray, P: np.ndarray, H: np.ndarray, z: np.ndarray, R: np.ndarray,
              gate: float) -> bool:
    """Fuse a GNSS fix through :func:`_update` with the gate; on a rejection let the
    position covariance grow by a tenth of ``R`` (a fix far outside the covariance: a
    lasting offset, the filter being wrong rather than the fix, is accepted after a
    while). Returns whether the fix was fused."""
    ok = _update(x, P, H, z, R, -1, gate)
    if not ok:
        for i in range(2):
            for j in range(2):
                P[i, j] += R[i, j] * 0.1
    return ok


@numba.njit(cache=True, error_model="numpy")
def _tick(x: np.ndarray, P: np.ndarray, thrust: np.ndarray, lo: float, hi: float,
          p: np.ndarray, w: np.ndarray, dt: float, Q: np.ndarray, H_gnss: np.ndarray,
          gnss: np.ndarray, r_gnss: np.ndarray, gate: float, H_compass: np.ndarray,
          compass: float, r_compass: np.ndarray, H_gyro: np.ndarray, gyro: float,
          r_gyro: np.ndarray, H_speed: np.ndarray, speed: np.ndarray, r_speed: np.ndarray,
          use: np.ndarray) -> tuple:
    """One tick of :meth:`NavEKF.step` in one compiled call: the thrust clipped to
    ``[lo, hi]`` (``np.clip``'s numbers, NaN kept), :func:`_predict`, then the GNSS fix
    (``use[0]``, :func:`_gnss_fix`), compass (``use[1]``), gyro (``use[2]``) and speed log
    (``use[3]``) through :func:`_update`: the calls the Python
    methods make, in their order, with the same numbers. Returns ``(P, gnss_ok, jump)``,
    ``jump`` (2,) what the GNSS update moved ``x[:2]`` by (zeros without one)."""
    f = np.empty(thrust.shape[0])
    for i in range(thrust.shape[0]):
        v = thrust[i]
        if v < lo:
            v = lo
        if v > hi:
            v = hi
        f[i] = v
    P = _predict(x, P, f, p, w, dt, Q)
    ok = False
    jump = np.zeros(2)
    if use[0]:
        b0, b1 = x[0], x[1]
        ok = _gnss_fix(x, P, H_gnss, gnss, r_gnss, gate)
        jump[0], jump[1] = x[0] - b0, x[1] - b1
    z = np.empty(1)
    if use[1]:
        z[0] = compass
        _update(x, P, H_compass, z, r_compass, 0, 0.0)
    if use[2]:
        z[0] = gyro
        _update(x, P, H_gyro, z, r_gyro, -1, 0.0)
    if use[3]:
        _update(x, P, H_speed, speed, r_speed, -1, 0.0)
    return P, ok, jump


def _h(rows: list[tuple[int, int]], n: int) -> np.ndarray:
    H = np.zeros((n, N_NAV))
    for i, j in rows:
        H[i, j] = 1.0
    return H


_H_GNSS = _h([(0, 0), (1, 1)], 2)
_H_COMPASS = _h([(0, 2)], 1)
_H_GYRO = _h([(0, 5), (0, 6)], 1)
_H_SPEED = _h([(0, 3), (1, 4)], 2)
_H_POSE = _h([(0, 0), (1, 1), (2, 2)], 3)


class NavEKF:
    """The navigation filter of one episode.

    Parameters
    ----------
    vessel : VesselParams
        The model (the controller's; the plant may differ).
    config : NavigationConfig
    dt : float
        Control period [s]: one :meth:`predict` per tick.
    """

    def __init__(self, vessel: VesselParams, config: NavigationConfig, dt: float) -> None:
        self.vessel = vessel
        self.config = config
        self.dt = float(dt)
        self._p = param_vector(vessel)
        self._w = np.zeros(5)
        c = config
        self._q = np.diag([c.q_pos ** 2, c.q_pos ** 2, c.q_psi ** 2, c.q_vel ** 2,
                           c.q_vel ** 2, c.q_r ** 2, c.gyro_bias_walk ** 2,
                           c.q_current ** 2, c.q_current ** 2]) * self.dt
        # the GNSS bias is not a filter state: its variance is counted as noise
        self._r_gnss = np.eye(2) * (c.gnss_sigma ** 2 + c.gnss_bias_sigma ** 2)
        self._r_compass = np.array([[math.radians(c.compass_sigma_deg) ** 2 + 1e-8]])
        self._r_gyro = np.array([[c.gyro_sigma ** 2 + 1e-10]])
        self._r_speed = np.eye(2) * (c.speed_sigma ** 2 + 1e-10)
        self._r_pose = np.diag([c.dock_fix_sigma ** 2, c.dock_fix_sigma ** 2,
                                math.radians(c.dock_fix_sigma_deg) ** 2])
        self._lo, self._hi = float(vessel.thrust_min), float(vessel.thrust_max)
        self._use = np.zeros(4, dtype=np.bool_)  # step's readings given (scratch)
        self._zero2 = np.zeros(2)  # a reading not given (not read)
        self.x = np.zeros(N_NAV)
        self.P = np.eye(N_NAV)
        self.initialized = False
        self.t_gnss: float | None = None  # time of the last fused GNSS fix [s]
        self.gnss_rejected = 0

    # ------------------------------------------------------------------ set-up
    def initialize(self, gnss: np.ndarray, psi: float, t: float = 0.0) -> None:
        """Start at the fix ``gnss`` (2,) with heading ``psi``, at rest."""
        c = self.config
        self.x = np.array([gnss[0], gnss[1], psi, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
        self.P = np.diag([self._r_gnss[0, 0], self._r_gnss[1, 1],
                          math.radians(max(c.compass_sigma_deg, 0.1)) ** 2,
                          1e-4, 1e-4, 1e-6, max(c.gyro_bias_sigma, 1e-5) ** 2,
                          c.current_sigma ** 2, c.current_sigma ** 2])
        self.initialized = True
        self.t_gnss = t

    # ------------------------------------------------------------------ predict
    def predict(self, thrust: np.ndarray) -> None:
        """Advance one control period under commanded ``thrust`` (4,) [N]."""
        f = np.clip(np.asarray(thrust, dtype=float), self._lo, self._hi)
        self.P = _predict(self.x, self.P, f, self._p, self._w, self.dt, self._q)

    def step(self, thrust: np.ndarray, gnss: np.ndarray | None, t: float,
             compass: float | None, gyro: float | None,
             speed: np.ndarray | None) -> np.ndarray | None:
        """:meth:`predict` under ``thrust``, then whichever readings are given (``None``:
        none) fused in the order :meth:`update_gnss` (at time ``t``),
        :meth:`update_compass`, :meth:`update_gyro`, :meth:`update_speed`: their numbers,
        in one compiled call (:func:`_tick`). Returns what the GNSS fix moved the
        position estimate by, ``(2,)`` [m] (``None`` without a fix fused or rejected)."""
        use = self._use
        use[0], use[1] = gnss is not None, compass is not None
        use[2], use[3] = gyro is not None, speed is not None
        self.P, ok, jump = _tick(self.x, self.P, np.asarray(thrust, dtype=float), self._lo,
                           self._hi, self._p, self._w, self.dt, self._q, _H_GNSS,
                           self._zero2 if gnss is None else np.asarray(gnss, dtype=float),
                           self._r_gnss, float(self.config.gnss_gate), _H_COMPASS,
                           0.0 if compass is None else float(compass), self._r_compass,
                           _H_GYRO, 0.0 if gyro is None else float(gyro), self._r_gyro,
                           _H_SPEED,
                           self._zero2 if speed is None else np.asarray(speed, dtype=float),
                           self._r_speed, use)
        if gnss is None:
            return None
        if ok:
            self.t_gnss = t
        else:
            self.gnss_rejected += 1
        return jump

    # ------------------------------------------------------------------ updates
    def update_gnss(self, z: np.ndarray, t: float) -> bool:
        """Fuse a GNSS fix (world x, y) [m]; False when the gate rejected it."""
        ok = _gnss_fix(self.x, self.P, _H_GNSS, np.asarray(z, dtype=float), self._r_gnss,
                       float(self.config.gnss_gate))
        if ok:
            self.t_gnss = t
        else:
            self.gnss_rejected += 1
        return ok

    def update_compass(self, psi: float) -> None:
        """Fuse a compass heading [rad]."""
        _update(self.x, self.P, _H_COMPASS, np.array([psi]), self._r_compass, 0, 0.0)

    def update_gyro(self, rate: float) -> None:
        """Fuse a gyro yaw rate [rad/s] (measures ``r + b_g``)."""
        _update(self.x, self.P, _H_GYRO, np.array([rate]), self._r_gyro, -1, 0.0)

    def update_speed(self, uv: np.ndarray) -> None:
        """Fuse a speed-log reading, body ``(u, v)`` [m/s]."""
        _update(self.x, self.P, _H_SPEED, np.asarray(uv, dtype=float), self._r_speed, -1, 0.0)

    def update_pose(self, pose: np.ndarray, R: np.ndarray | None = None) -> None:
        """Fuse a pose fix ``(x, y, psi)`` (the dock-relative LiDAR fix) with covariance
        ``R`` (3, 3) (default ``dock_fix_sigma``, ``dock_fix_sigma_deg``)."""
        R = self._r_pose if R is None else np.ascontiguousarray(R, dtype=float)
        _update(self.x, self.P, _H_POSE, np.asarray(pose, dtype=float), R, 2, 0.0)

    # ------------------------------------------------------------------ output
    @property
    def state(self) -> np.ndarray:
        """``(6,)`` estimated ``[x, y, psi, u, v, r]``."""
        return self.x[:6].copy()
