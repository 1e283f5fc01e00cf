"""The kernel's stage costs of given states, compiled: a fast scorer of a trajectory.

:func:`mppidock.control.evaluate.stage_costs` is the readable numpy specification of the
cost terms; on one state it spends ~0.3 ms in numpy call overhead. :class:`StateCoster`
evaluates the same terms with the compiled kernel's own per-state functions
(:func:`~mppidock.control.kernel.stage_geodesic` or
:func:`~mppidock.control.kernel.stage_paper`, the exact hull clearance, the thrust-rate term)
in a few microseconds; the tests hold it to the numpy evaluator to 1e-9. The Gymnasium
environments use it for their shaped reward (docs/gym.md).

What it scores is what :func:`~mppidock.control.evaluate.stage_costs` scores by default:
each state's entrance term active when its own distance to the entry point exceeds
``CostConfig.entrance_radius`` (the controller's rule, applied per state), no obstacle map
(``obstacle_clear`` is 0), terminal terms 0.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from mppidock.config import CostConfig, DockConfig, VesselParams
from mppidock.control import kernel as K
from mppidock.control.field import CostField
from mppidock.control.terms import N_TERMS, hull_points, settings_vector, weight_vector


@numba.njit(**K.JIT_SERIAL)
def _state_costs(states: np.ndarray, thrust: np.ndarray, prev_thrust: np.ndarray,
                 dock: np.ndarray, data: np.ndarray, meta: np.ndarray, W: np.ndarray,
                 q_on: np.ndarray, q_off: np.ndarray, entry_offset: float,
                 entrance_radius: float, hull: np.ndarray, walls: np.ndarray,
                 terms: np.ndarray) -> None:
    """Stage terms of ``N`` states into ``terms`` ``(N_TERMS, N)`` (zeroed here)."""
    n = states.shape[0]
    terms[:, :] = 0.0
    B = K._wall_tuple(walls)
    paper = q_on[K.Q_PAPER] > 0.5
    w_rate = W[K.T_THRUST_RATE]
    for k in range(n):
        x = states[k, 0]
        y = states[k, 1]
        psi = states[k, 2]
        cp = math.cos(psi)
        sp = math.sin(psi)
        # The entrance rule of the controller, from this state: its dock-frame distance to
        # the entry point (entry_offset in front of the center) beyond entrance_radius.
        px, py, _, _ = K._dock_frame(x, y, cp, sp, dock)
        Q = q_on if math.hypot(px + entry_offset, py) > entrance_radius else q_off
        if paper:
            K.stage_paper(k, x, y, cp, sp, states[k, 3], states[k, 4], states[k, 5], dock,
                          data, meta, W, Q, terms, B)
        else:
            K.stage_geodesic(k, x, y, cp, sp, states[k, 3], states[k, 4], states[k, 5],
                             dock, data, meta, W, Q, terms, B)
        K._state_clearance_cost(k, x, y, cp, sp, dock, hull, B, W, Q, terms)
        if w_rate != 0.0:
            acc = 0.0
            for i in range(4):
                d = thrust[k, i] - prev_thrust[k, i]
                acc += d * d
            terms[K.T_THRUST_RATE, k] += w_rate * acc


class StateCoster:
    """Per-term stage costs of world states, compiled; the numbers of
    :func:`mppidock.control.evaluate.stage_costs` (to 1e-9) for the same ``cost``, ``dock``,
    ``vessel`` and ``field``.

    Parameters
    ----------
    cost, dock, vessel : the cost settings (weights, ``disabled_terms``), the nominal berth
        (its dimensions), the vessel (its hull points).
    field : the cost field of ``dock`` and ``cost``
        (:func:`~mppidock.control.field.build_field`).
    """

    def __init__(self, cost: CostConfig, dock: DockConfig, vessel: VesselParams,
                 field: CostField) -> None:
        self._W = weight_vector(cost)
        self._q_on = settings_vector(cost, dock, vessel, True)
        self._q_off = settings_vector(cost, dock, vessel, False)
        self._entry_offset = float(dock.entry_offset)
        self._entrance_radius = float(cost.entrance_radius)
        self._hull = hull_points(vessel)
        self._field = field
        self._meta = field.meta()
        self._zero = np.zeros((1, 4))

    def __call__(self, states, dock_pose, thrust=None, prev_thrust=None) -> np.ndarray:
        """``(N, N_TERMS)`` weighted stage terms of world ``states`` ``(N, 6)`` with the
        (true or estimated) dock center's world pose ``dock_pose`` ``(x, y, yaw)``;
        ``thrust`` / ``prev_thrust`` ``(N, 4)`` [N] as in
        :func:`~mppidock.control.evaluate.stage_costs` (needed when the thrust-rate weight
        is not 0)."""
        X = np.ascontiguousarray(states, dtype=np.float64)
        if X.ndim != 2 or X.shape[1] != 6:
            raise ValueError(f"states must have shape (N, 6), got {X.shape}")
        n = X.shape[0]
        if self._W[K.T_THRUST_RATE] != 0.0 and (thrust is None or prev_thrust is None):
            raise ValueError("the thrust_rate term needs thrust and prev_thrust")
        f = self._commands(thrust, n)
        fp = self._commands(prev_thrust, n)
        yaw = float(dock_pose[2])
        dock = np.array([float(dock_pose[0]), float(dock_pose[1]), yaw, math.cos(yaw),
                         math.sin(yaw)])
        terms = np.empty((N_TERMS, n))
        fld = self._field
        _state_costs(X, f, fp, dock, fld.data, self._meta, self._W, self._q_on, self._q_off,
                     self._entry_offset, self._entrance_radius, self._hull, fld.walls, terms)
        return terms.T

    def _commands(self, f, n: int) -> np.ndarray:
        if f is None:
            return np.zeros((n, 4)) if n != 1 else self._zero
        f = np.ascontiguousarray(f, dtype=np.float64)
        if f.shape != (n, 4):
            raise ValueError(f"thrust and prev_thrust must have shape ({n}, 4) like the "
                             f"states, got {f.shape}")
        return f
