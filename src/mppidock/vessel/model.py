"""Fossen 3-DOF vessel model with four thrusters, shared by the plant and the controller.

State ``x = [x, y, psi, u, v, r]``: world position [m] and heading [rad] (``eta``), body-fixed
surge, sway [m/s] and yaw rate [rad/s] (``nu``, velocity over ground). Thrust
``f = [f_surge_stbd, f_surge_port, f_sway_bow, f_sway_stern]`` [N] (:data:`THRUSTER_NAMES`),
mapped by ``tau = B f`` with ``B = [[1, 1, 0, 0], [0, 0, 1, 1], [a/2, -a/2, b/2, -b/2]]``.
With body y to port and the yaw moment ``N = x F_y - y F_x`` (positive turns the bow to
port), ``f0`` sits at ``y = -a/2`` (starboard) and ``f1`` at ``y = +a/2`` (port), both pushing
forward when positive; ``f2`` sits at ``x = +b/2`` (bow) and ``f3`` at ``x = -b/2`` (stern),
both pushing to port when positive (:func:`thruster_layout`; the drawing is in
``docs/model.md``).

Dynamics (Fossen 2021, eqs. 6.x and 10.x, written with velocity relative to the water
``nu_r = nu - nu_c`` for a constant irrotational current)::

    M nu_r_dot + C(nu_r) nu_r + D(nu_r) nu_r = B f + tau_wind
    eta_dot = J(psi) nu

with ``M = diag(m11, m22, m33)``, ``C(nu) = [[0, 0, -m22 v], [0, 0, m11 u], [m22 v, -m11 u, 0]]``,
``D(nu) = diag(d11 + d11q |u|, d22 + d22q |v|, d33 + d33q |r|)``.

Frames: Fossen's book uses NED (z down, y starboard); mppidock uses a right-handed world frame
with z up and heading counter-clockwise from +x, and a body frame with x forward and y to port.
Both are right-handed, so the body-frame equations above are unchanged; only ``J(psi)`` is
written for the z-up convention. ``docs/model.md`` gives the parameters with their sources.

The single implementation is :func:`fossen_rhs`: plain arithmetic that runs on numpy arrays
(the simulator's batched plant, test references) and compiles under numba as
:data:`fossen_rhs_jit` (the MPPI rollout kernel).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from mppidock.config import Disturbance, VesselParams
from mppidock.world.frames import wrap_angle, wrap_angle_jit  # noqa: F401  (re-exported)

# State indices (``x`` is ``(K, 6)``).
IX, IY, IPSI, IU, IV, IR = range(6)
N_STATE = 6
N_THRUST = 4

# Thrusters in the order of the thrust vector ``f`` (f0 .. f3; trajectory.csv's f0 .. f3).
THRUSTER_NAMES = ("surge_stbd", "surge_port", "sway_bow", "sway_stern")

# Parameter vector indices (see :func:`param_vector`).
P_M11, P_M22, P_M33, P_D11, P_D22, P_D33, P_D11Q, P_D22Q, P_D33Q, P_A, P_B = range(11)
N_PARAM = 11

# Disturbance vector indices (world frame): current velocity, wind force, extra yaw moment.
W_VCX, W_VCY, W_FX, W_FY, W_N = range(5)
N_DIST = 5


def param_vector(params: VesselParams) -> np.ndarray:
    """``(11,)`` float64 vector of the model parameters, indexed by the ``P_*`` constants."""
    return np.array([
        params.m11, params.m22, params.m33,
        params.d11, params.d22, params.d33,
        params.d11q, params.d22q, params.d33q,
        params.thruster_arm_a, params.thruster_arm_b,
    ], dtype=np.float64)


def disturbance_vector(disturbance: Disturbance | None) -> np.ndarray:
    """``(5,)`` world-frame disturbance vector (zeros when ``None``)."""
    if disturbance is None:
        return np.zeros(N_DIST)
    return disturbance.vector()


def thruster_layout(params: VesselParams) -> tuple[np.ndarray, np.ndarray]:
    """Where each thruster sits and which way its positive thrust pushes (body frame).

    Returns
    -------
    positions : ndarray, shape (4, 2)
        ``(x, y)`` [m] of the thrusters in :data:`THRUSTER_NAMES` order. ``B`` fixes only the
        surge thrusters' ``y`` (``-a/2``, ``+a/2``) and the sway thrusters' ``x`` (``+b/2``,
        ``-b/2``): a force along x has no moment arm in x, one along y none in y, so the
        other coordinate does not enter the model; it is given as 0 (amidships, on the
        centerline).
    directions : ndarray, shape (4, 2)
        Unit vector of positive thrust: ``+x`` (forward) for the surge thrusters, ``+y``
        (to port) for the sway thrusters.

    Notes
    -----
    Column ``i`` of :func:`thrust_matrix` is ``(d_x, d_y, x d_y - y d_x)`` of thruster ``i``.
    """
    a, b = params.thruster_arm_a, params.thruster_arm_b
    positions = np.array([[0.0, -a / 2], [0.0, a / 2], [b / 2, 0.0], [-b / 2, 0.0]])
    directions = np.array([[1.0, 0.0], [1.0, 0.0], [0.0, 1.0], [0.0, 1.0]])
    return positions, directions


def thrust_matrix(params: VesselParams) -> np.ndarray:
    """``(3, 4)`` thrust allocation matrix ``B`` (ref code; columns in
    :data:`THRUSTER_NAMES` order)."""
    a, b = params.thruster_arm_a, params.thruster_arm_b
    return np.array([[1.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 1.0], [a / 2, -a / 2, b / 2, -b / 2]])


def mass_matrix(params: VesselParams) -> np.ndarray:
    """``(3, 3)`` inertia matrix ``M`` (rigid body plus added mass)."""
    return np.diag([params.m11, params.m22, params.m33])


def coriolis_matrix(params: VesselParams, nu: np.ndarray) -> np.ndarray:
    """``(3, 3)`` Coriolis-centripetal matrix ``C(nu)`` for ``nu = (u, v, r)``."""
    u, v, _ = nu
    m11, m22 = params.m11, params.m22
    return np.array([[0.0, 0.0, -m22 * v], [0.0, 0.0, m11 * u], [m22 * v, -m11 * u, 0.0]])


def damping_matrix(params: VesselParams, nu: np.ndarray) -> np.ndarray:
    """``(3, 3)`` damping matrix ``D(nu)`` (linear plus optional quadratic)."""
    u, v, r = nu
    return np.diag([
        params.d11 + params.d11q * abs(u),
        params.d22 + params.d22q * abs(v),
        params.d33 + params.d33q * abs(r),
    ])


def fossen_rhs(c, s, u, v, r, f0, f1, f2, f3, p, w):
    """Time derivative of the state; works elementwise on scalars or equal-shape arrays.

    The heading enters as ``c = cos(psi)``, ``s = sin(psi)`` so that compiled rollouts can
    carry them by exact incremental rotation instead of calling trigonometric functions at
    every step.

    Parameters
    ----------
    c, s : float or ndarray
        Cosine and sine of the heading ``psi``.
    u, v, r : float or ndarray
        Body velocity over ground [m/s, m/s, rad/s].
    f0, f1, f2, f3 : float or ndarray
        Applied (already saturated) thrusts [N].
    p : ndarray, shape (11,)
        :func:`param_vector`.
    w : ndarray, shape (5,)
        :func:`disturbance_vector` (world frame).

    Returns
    -------
    tuple of six floats or ndarrays
        ``(x_dot, y_dot, psi_dot, u_dot, v_dot, r_dot)``.
    """
    # Current expressed in the body frame, and the velocity relative to the water.
    ucb = c * w[W_VCX] + s * w[W_VCY]
    vcb = -s * w[W_VCX] + c * w[W_VCY]
    ur = u - ucb
    vr = v - vcb
    # tau = B f, plus the wind force rotated into the body frame.
    tau_x = f0 + f1 + c * w[W_FX] + s * w[W_FY]
    tau_y = f2 + f3 - s * w[W_FX] + c * w[W_FY]
    tau_n = 0.5 * p[P_A] * (f0 - f1) + 0.5 * p[P_B] * (f2 - f3) + w[W_N]
    m11 = p[P_M11]
    m22 = p[P_M22]
    # M nu_r_dot = tau - C(nu_r) nu_r - D(nu_r) nu_r
    ur_dot = (tau_x + m22 * vr * r - (p[P_D11] + p[P_D11Q] * np.abs(ur)) * ur) / m11
    vr_dot = (tau_y - m11 * ur * r - (p[P_D22] + p[P_D22Q] * np.abs(vr)) * vr) / m22
    r_dot = (tau_n - (m22 - m11) * ur * vr - (p[P_D33] + p[P_D33Q] * np.abs(r)) * r) / p[P_M33]
    # nu = nu_r + nu_c with d/dt nu_c = (r vcb, -r ucb) for a current fixed in the world.
    u_dot = ur_dot + r * vcb
    v_dot = vr_dot - r * ucb
    x_dot = c * u - s * v
    y_dot = s * u + c * v
    return x_dot, y_dot, r, u_dot, v_dot, r_dot


fossen_rhs_jit = numba.njit(cache=True, error_model="numpy", inline="always")(fossen_rhs)


def _as_batch(name: str, arr, width: int) -> np.ndarray:
    a = np.asarray(arr, dtype=np.float64)
    given = a.shape
    if a.ndim == 1:
        a = a[None, :]
    if a.ndim != 2 or a.shape[1] != width:
        raise ValueError(f"{name} must have shape (K, {width}) or ({width},), got {given}")
    if not np.all(np.isfinite(a)):
        bad = a[~np.isfinite(a)][0]
        raise ValueError(f"{name} must be finite, got {bad!r}")
    return a


def saturate(f: np.ndarray, params: VesselParams) -> np.ndarray:
    """Clip thrusts to ``[thrust_min, thrust_max]`` (returns a new array)."""
    # np.minimum / np.maximum: np.clip's numbers (NaN propagates in both), without its
    # Python-level dispatch (a few microseconds on every simulator step).
    return np.minimum(np.maximum(f, params.thrust_min), params.thrust_max)


def state_derivative(
    x: np.ndarray,
    f: np.ndarray,
    params: VesselParams,
    disturbance: Disturbance | None = None,
) -> np.ndarray:
    """Batched ``x_dot``: ``x`` ``(K, 6)``, applied thrust ``f`` ``(K, 4)`` -> ``(K, 6)``.

    The thrust is used as given (saturate it first with :func:`saturate`).
    """
    x = _as_batch("state", x, N_STATE)
    f = _as_batch("thrust", f, N_THRUST)
    if f.shape[0] != x.shape[0]:
        raise ValueError(f"thrust has {f.shape[0]} rows but state has {x.shape[0]}")
    return _rhs_array(x, f, param_vector(params), disturbance_vector(disturbance))


def _rhs_array(x: np.ndarray, f: np.ndarray, p: np.ndarray, w: np.ndarray) -> np.ndarray:
    psi = x[:, IPSI]
    d = fossen_rhs(np.cos(psi), np.sin(psi), x[:, IU], x[:, IV], x[:, IR],
                   f[:, 0], f[:, 1], f[:, 2], f[:, 3], p, w)
    return np.stack(d, axis=1)


def integrate(
    x: np.ndarray,
    f: np.ndarray,
    p: np.ndarray,
    w: np.ndarray,
    dt: float,
    integrator: str = "rk4",
    substeps: int = 1,
) -> np.ndarray:
    """Advance ``(K, 6)`` states by ``dt`` under constant applied thrust ``(K, 4)``.

    Unchecked core used by :func:`step` and by the test references of the MPPI kernel;
    headings are wrapped to ``[-pi, pi)`` once at the end.
    """
    h = dt / substeps
    for _ in range(substeps):
        if integrator == "euler":
            x = x + h * _rhs_array(x, f, p, w)
        else:
            k1 = _rhs_array(x, f, p, w)
            k2 = _rhs_array(x + 0.5 * h * k1, f, p, w)
            k3 = _rhs_array(x + 0.5 * h * k2, f, p, w)
            k4 = _rhs_array(x + h * k3, f, p, w)
            x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    x = x.copy()
    x[:, IPSI] = wrap_angle(x[:, IPSI])
    return x


def step(
    x: np.ndarray,
    f: np.ndarray,
    dt: float,
    params: VesselParams,
    *,
    integrator: str = "rk4",
    substeps: int = 1,
    disturbance: Disturbance | None = None,
) -> np.ndarray:
    """One batched step: saturate ``f`` ``(K, 4)``, integrate ``x`` ``(K, 6)`` over ``dt``.

    Returns a new ``(K, 6)`` array (``(6,)`` in, ``(1, 6)`` out).

    Raises
    ------
    ValueError
        On wrong shapes, non-finite values, ``dt <= 0``, an unknown integrator or
        ``substeps < 1``.
    """
    x = _as_batch("state", x, N_STATE)
    f = _as_batch("thrust", f, N_THRUST)
    if f.shape[0] != x.shape[0]:
        raise ValueError(f"thrust has {f.shape[0]} rows but state has {x.shape[0]}")
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be a finite number > 0, got {dt!r}")
    if integrator not in ("rk4", "euler"):
        raise ValueError(f"integrator must be 'rk4' or 'euler', got {integrator!r}")
    if not isinstance(substeps, int) or substeps < 1:
        raise ValueError(f"substeps must be an integer >= 1, got {substeps!r}")
    return integrate(x, saturate(f, params), param_vector(params),
                     disturbance_vector(disturbance), dt, integrator, substeps)


def kinetic_energy(x: np.ndarray, params: VesselParams) -> np.ndarray:
    """``(K,)`` kinetic energy ``1/2 nu^T M nu`` [J]."""
    x = np.atleast_2d(x)
    return 0.5 * (params.m11 * x[:, IU] ** 2 + params.m22 * x[:, IV] ** 2
                  + params.m33 * x[:, IR] ** 2)


@numba.njit(cache=True, error_model="numpy")
def rk4_single(x: np.ndarray, f: np.ndarray, p: np.ndarray, w: np.ndarray, dt: float,
               substeps: int) -> np.ndarray:
    """One state ``(6,)`` advanced by ``dt`` with RK4 sub-steps (compiled; same model,
    heading not wrapped)."""
    out = x.copy()
    h = dt / substeps
    k = np.empty((4, 6))
    tmp = np.empty(6)
    for _ in range(substeps):
        for stage in range(4):
            if stage == 0:
                tmp[:] = out
            else:
                a = 0.5 * h if stage < 3 else h
                for i in range(6):
                    tmp[i] = out[i] + a * k[stage - 1, i]
            d = fossen_rhs_jit(math.cos(tmp[2]), math.sin(tmp[2]), tmp[3], tmp[4], tmp[5],
                               f[0], f[1], f[2], f[3], p, w)
            for i in range(6):
                k[stage, i] = d[i]
        for i in range(6):
            out[i] += (h / 6.0) * (k[0, i] + 2.0 * k[1, i] + 2.0 * k[2, i] + k[3, i])
    return out


@numba.njit(cache=True, error_model="numpy")
def euler_single(x: np.ndarray, f: np.ndarray, p: np.ndarray, w: np.ndarray, dt: float,
                 substeps: int) -> np.ndarray:
    """One state ``(6,)`` advanced by ``dt`` with forward-Euler sub-steps (compiled)."""
    out = x.copy()
    h = dt / substeps
    for _ in range(substeps):
        d = fossen_rhs_jit(math.cos(out[2]), math.sin(out[2]), out[3], out[4], out[5],
                           f[0], f[1], f[2], f[3], p, w)
        for i in range(6):
            out[i] += h * d[i]
    return out
