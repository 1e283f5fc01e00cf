"""Plain numpy re-implementation of the MPPI kernel's sampling, rollouts and weighting, used
as the tests' reference; the costs come from :mod:`mppidock.control.evaluate`, the numpy
specification of the cost terms in ``src``.

Written from the definitions, not by calling the kernel: noise knots are interpolated with
:func:`numpy.interp`, rollouts call the shared vessel model
:func:`mppidock.vessel.model.integrate` (``substeps=1``) and the cost terms are evaluated at
every state from the named configuration fields (:func:`~mppidock.control.evaluate.stage_costs`:
every hull point's clearance at every step, where the kernel only looks near a wall).

Everything is vectorised over samples.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mppidock.config import CostConfig, DockConfig, VesselParams
from mppidock.control.evaluate import stage_costs, terminal_costs
from mppidock.control.field import CostField
from mppidock.vessel.model import integrate


@dataclass(frozen=True)
class Setup:
    """What a controller call fixes: cost settings, berth, hull, field, entrance switch."""

    cost: CostConfig
    dock_cfg: DockConfig
    vessel: VesselParams
    field: CostField
    entrance_active: bool
    obstacles: object = None  # ObstacleField or None


# --- sampling and rollouts ----------------------------------------------------------------

def perturb(U, eps, sigma, umin, umax, null_sample, zero_sample):
    """``(applied (4, T, K), ctrl (K,))``: knots interpolated, added, clipped, specials set.

    Knot ``j`` of ``knots`` sits at step ``j (T - 1) / (knots - 1)``; one knot is constant.
    ``ctrl[k] = sum_t U_t . (applied_t,k - U_t)``.
    """
    U = np.asarray(U, dtype=float)
    eps = np.asarray(eps, dtype=np.float64)
    T = U.shape[0]
    nk, K = eps.shape[1], eps.shape[2]
    steps = np.arange(T, dtype=float)
    if nk == 1:
        noise = np.repeat(eps[:, :1, :], T, axis=1)
    else:
        knot_t = np.arange(nk) * (T - 1) / (nk - 1) if T > 1 else np.zeros(nk)
        noise = np.empty((4, T, K))
        for i in range(4):
            for k in range(K):
                noise[i, :, k] = np.interp(steps, knot_t, eps[i, :, k])
    applied = np.clip(U.T[:, :, None] + sigma * noise, umin, umax)
    if null_sample:
        applied[:, :, 0] = np.clip(U.T, umin, umax)
    if zero_sample and K > 1:
        applied[:, :, 1] = np.clip(0.0, umin, umax)
    ctrl = np.einsum("ti,itk->k", U, applied - U.T[:, :, None])
    return applied, ctrl


def rate_limit(U, applied, ctrl, f_prev, max_step):
    """``(applied, ctrl)`` of :func:`perturb`'s output with each step's thrust clamped to
    within ``max_step`` [N] of the step before (of ``f_prev`` (4,) before the first), the
    control-cost sum recomputed from the clamped thrust. Step by step, as a rate-limited
    thruster applies it."""
    U = np.asarray(U, dtype=float)
    out = np.array(applied, dtype=float)
    prev = np.repeat(np.asarray(f_prev, dtype=float)[:, None], out.shape[2], axis=1)
    for t in range(out.shape[1]):
        out[:, t] = np.clip(out[:, t], prev - max_step, prev + max_step)
        prev = out[:, t]
    return out, np.einsum("ti,itk->k", U, out - U.T[:, :, None])


def rollouts(x0, applied, p, w, dt, integrator):
    """``(T + 1, K, 6)`` states from ``x0`` under ``applied`` ``(4, T, K)`` (shared model)."""
    T, K = applied.shape[1], applied.shape[2]
    X = np.repeat(np.asarray(x0, dtype=float)[None, :], K, axis=0)
    out = [X]
    for t in range(T):
        X = integrate(X, applied[:, t, :].T, p, w, dt, integrator, 1)
        out.append(X)
    return np.array(out)


def rollout_costs(S: Setup, x0, applied, p, w, dt, integrator, dock_pose,
                  prev_thrust=(0.0, 0.0, 0.0, 0.0)):
    """``(costs (K,), terms (N_TERMS, K), states (T + 1, K, 6))`` of the rollouts.

    Stage costs at the states after each step (``t = 1 .. T``) with the thrust of that step
    and of the one before (``prev_thrust`` (4,) before the first), terminal at ``t = T``.
    """
    states = rollouts(x0, applied, p, w, dt, integrator)
    args = (dock_pose, S.cost, S.dock_cfg, S.vessel, S.field)
    first = np.tile(np.asarray(prev_thrust, dtype=float), (applied.shape[2], 1))
    terms = 0.0
    for t, X in enumerate(states[1:]):
        prev = first if t == 0 else applied[:, t - 1].T
        terms = terms + stage_costs(X, *args, thrust=applied[:, t].T, prev_thrust=prev,
                                    entrance_active=S.entrance_active, obstacles=S.obstacles)
    terms = (terms + terminal_costs(states[-1], *args)).T
    return terms.sum(axis=0), terms, states


def control_cost(ctrl, temperature, gamma, sigma):
    """Importance-sampling control cost ``lambda gamma / sigma^2 sum_t U_t . eps_t``."""
    return temperature * gamma / sigma**2 * np.asarray(ctrl)


def path_weights(costs, lam):
    """``(weights, ess)``: softmax of ``-costs / lam`` and ``1 / sum w^2``."""
    z = np.exp(-(costs - costs.min()) / lam)
    wts = z / z.sum()
    return wts, 1.0 / np.sum(wts**2)
