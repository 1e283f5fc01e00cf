"""MPPI controller (paper section III) with the practitioners' additions.

Per call: draw ``K`` noise sequences, roll them out from the current state through the shared
vessel model, cost them (:mod:`mppidock.control.kernel`), weight them
``w_k = exp(-(S_k - S_min) / lambda) / sum``, and average ``U* = sum_k w_k U_k``; apply
``U*[0]`` and keep ``U*`` shifted by one step as the next call's nominal sequence.

Additions, each an option of :class:`mppidock.config.MPPIConfig`: importance-sampling control
cost ``lambda gamma u^T Sigma^-1 eps``; samples costed as applied (thrust saturated before the
rollout and the average); a null sample (the nominal itself) and a zero-thrust sample;
temperature adapted toward a target effective sample size; noise drawn at a few knots and
interpolated (smooth thrust, fewer draws); exploration noise scaled down near the berth; an
online disturbance estimate from the model's one-step prediction error, fed into rollouts.
"""

from __future__ import annotations

import math
import threading

import numba
import numpy as np

from mppidock.config import AvoidConfig, CostConfig, DockConfig, MPPIConfig, VesselParams
from mppidock.control import kernel as K
from mppidock.control.field import CostField, build_field
from mppidock.control.noise import knot_gain, lowpass_knots, standard_normal_f32
from mppidock.control.savgol import savgol_center_weights
from mppidock.control.step import MPPIStep, dock_pose
from mppidock.control.terms import hull_points, settings_vector, weight_vector
from mppidock.vessel.model import (
    N_DIST,
    W_FX,
    W_FY,
    W_N,
    param_vector,
    rk4_single,
)
from mppidock.world.frames import entry_point_xy

# The kernel's parallel loops run on numba's default "workqueue" threading layer, which
# aborts the process when two threads launch parallel work at once: controllers used from
# several threads take turns.
_KERNEL_LOCK = threading.Lock()

_DIVERGED_COST = 1e300  # cost given to a non-finite rollout: exp(-(S - S_min) / lambda) = 0

__all__ = ["MPPIController", "MPPIStep", "dock_pose"]


class MPPIController:
    """Sampling-based docking controller.

    Parameters
    ----------
    vessel : VesselParams
        Model parameters (the same the plant uses unless deliberately changed).
    mppi : MPPIConfig
        Sampling settings.
    cost : CostConfig
        Cost terms and weights.
    dock : DockConfig
        Nominal berth dimensions (its pose is not used: the dock comes from ``command``).
    rng : numpy.random.Generator
        Sampling noise stream.
    observer : bool
        Estimate a constant disturbance force online and feed it into the rollouts.
    n_rollouts_kept : int
        Rollouts kept in :attr:`last` for plotting (0: none, saves copying).
    avoid : AvoidConfig, optional
        Obstacle avoidance from the LiDAR (:mod:`mppidock.control.obstacles`): the scans
        given to :meth:`observe` build the obstacle map the rollouts are costed against;
        ``None`` (or ``enabled = False``): no map, :meth:`observe` does nothing.
    """

    def __init__(self, vessel: VesselParams, mppi: MPPIConfig, cost: CostConfig,
                 dock: DockConfig, rng: np.random.Generator, *, observer: bool = True,
                 n_rollouts_kept: int = 0, avoid: AvoidConfig | None = None) -> None:
        from mppidock.config import CostConfig, DockConfig, MPPIConfig, VesselParams

        for name, value, kind in (("vessel", vessel, VesselParams), ("mppi", mppi, MPPIConfig),
                                  ("cost", cost, CostConfig), ("dock", dock, DockConfig)):
            if not isinstance(value, kind):
                raise TypeError(f"{name} must be a mppidock.config.{kind.__name__}, got "
                                f"{type(value).__name__} {value!r}")
        if not isinstance(rng, np.random.Generator):
            raise ValueError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        if mppi.threads > numba.config.NUMBA_NUM_THREADS:
            raise ValueError(f"MPPIConfig.threads = {mppi.threads} exceeds the "
                             f"{numba.config.NUMBA_NUM_THREADS} threads numba may use "
                             "(NUMBA_NUM_THREADS)")
        self.vessel = vessel
        self.mppi = mppi
        self.cost = cost
        self.dock = dock
        self.rng = rng
        self.observer = observer
        self.n_rollouts_kept = int(n_rollouts_kept)
        self.field: CostField = build_field(dock, cost)
        self._p = param_vector(vessel)
        self._W = weight_vector(cost)
        self._hull = hull_points(vessel)
        self._q_on = settings_vector(cost, dock, vessel, True)
        self._q_off = settings_vector(cost, dock, vessel, False)
        Kn, T = mppi.samples, mppi.horizon
        self._costs = np.empty(Kn)
        self._ctrl = np.empty(Kn)
        self._weights = np.empty(Kn)
        self._terms = np.empty((K.N_TERMS, Kn))
        # MPPIConfig.precision: the dtype the rollouts are computed in, of the sampled thrust
        # and of the grids the kernel reads (float32: copies, made once per grid), and the
        # kernel: at float32 the one mppidock.control.kernel32 derives from kernel.py, fed
        # float32 copies of the small vectors and writing float32 costs and per-term sums,
        # which are copied into the float64 ones the weighting reads (docs/mppi.md
        # "Precision").
        self._dtype = np.float32 if mppi.precision == "float32" else np.float64
        self._grids: dict[str, tuple] = {}  # role -> (source, version, float32 copy)
        self._applied = np.empty((4, T, Kn), dtype=self._dtype)
        self._traj = np.empty((3, 1, 1), dtype=self._dtype)  # pose output, unused here
        self._kernel32 = None  # the float32 kernel's module (perturb, rollout_costs)
        if self._dtype is np.float32:
            from mppidock.control import kernel32

            self._kernel32 = kernel32.load()
            self._costs32 = np.empty(Kn, dtype=np.float32)
            self._ctrl32 = np.empty(Kn, dtype=np.float32)
            self._terms32 = np.empty((K.N_TERMS, Kn), dtype=np.float32)
            # the constant vectors as the float32 kernel reads them
            self._p32, self._W32, self._hull32, self._q_on32, self._q_off32 = (
                a.astype(np.float32) for a in (self._p, self._W, self._hull, self._q_on,
                                               self._q_off))
        self._meta = self.field.meta()
        # N per rollout step: the thrust-rate limit (inf: off)
        self._max_step = (mppi.thrust_rate_limit * mppi.dt if mppi.thrust_rate_limit > 0
                          else math.inf)
        self._knot_gain = knot_gain(mppi.noise_lowpass_s, mppi.horizon, mppi.noise_knots,
                                    mppi.dt)
        self._sg = None
        if mppi.sg_window:
            # smoothing weights of the window's center sample, in the window's time order
            self._sg = savgol_center_weights(mppi.sg_window, mppi.sg_order)
            self._seq = np.empty((mppi.horizon + 2 * (mppi.sg_window // 2), 4))
        self.avoid = avoid if avoid is not None and avoid.enabled else None
        self.map = None
        if self.avoid is not None:
            from mppidock.control.obstacles import ObstacleMap

            self.map = ObstacleMap(self.avoid, dock)
        self.search = None  # the search planner: explores while no dock estimate exists
        hull_r = math.hypot(vessel.length / 2, vessel.beam / 2)  # center to corner [m]
        if self.avoid is not None and self.avoid.search:
            from mppidock.control.search import SearchPlanner

            self.search = SearchPlanner(self.avoid, hull_r)
        self._obs_gate = math.sqrt(2.0) * hull_r + cost.d_warn + 1e-9
        # Per-thruster limits ((4,) low, (4,) high) [N] within the vessel's, set when a
        # thruster has failed (docs/faults.md); None: the vessel's limits for all four.
        self.thrust_limits: tuple[np.ndarray, np.ndarray] | None = None
        self._no_obs = np.zeros((2, 2), dtype=self._dtype)
        self._no_obs_meta = np.zeros(5)
        self._no_order = np.zeros(0, dtype=np.int64)
        self.reset()

    def reset(self) -> None:
        """Forget the warm start, temperature and disturbance estimate."""
        self.U = np.zeros((self.mppi.horizon, 4))
        self.temperature = self.mppi.temperature
        self.disturbance = np.zeros(N_DIST)
        self._prev: tuple[np.ndarray, np.ndarray] | None = None
        self._last_action = np.zeros(4)
        # the last sg_window // 2 applied commands, oldest first (the filter's past)
        self._history = np.zeros((self.mppi.sg_window // 2, 4))
        self.last: MPPIStep | None = None
        self._calls = 0
        self._ofield: CostField | None = None  # the cost-to-go around the mapped obstacles
        self._ofield_key: tuple | None = None  # (map version, dock pose) it was built for
        self._ofield_call = -(10 ** 9)
        self._sfield: CostField | None = None  # the cost-to-go to the search waypoint
        self._sfield_key: tuple | None = None
        self._sfield_call = -(10 ** 9)
        self.phase: str | None = None  # "search", "approach" or "hold" (None: not yet)
        if getattr(self, "map", None) is not None:
            self.map.reset()
        if getattr(self, "search", None) is not None:
            self.search.reset()

    def observe(self, scan, estimate) -> None:
        """Add a LiDAR ``scan`` and the dock ``estimate`` perceived from it to the obstacle
        map (a no-op without ``avoid``)."""
        if self.map is not None and scan is not None:
            self.map.update(scan, estimate)

    def _fields(self, pose: np.ndarray):
        """The cost field and obstacle arguments of a call steering to ``pose``."""
        m = self.map
        if m is None or m.field is None:
            self._ofield = None
            return self.field, self._meta, self._no_obs, self._no_obs_meta, False
        f = m.field
        obs_meta = np.array([f.x0, f.y0, f.h, f.cap, self._obs_gate])
        a = self.avoid
        key = self._ofield_key
        stale = key is not None and key[0] != m.version and self._changed_enough(key)
        moved = key is not None and (
            math.hypot(pose[0] - key[1][0], pose[1] - key[1][1]) > a.replan_shift_m
            or abs(math.remainder(pose[2] - key[1][2], 2 * math.pi)) > math.radians(5.0))
        due = (self._calls - self._ofield_call) * self.mppi.dt >= a.replan_period_s
        if self._ofield is None or ((stale or moved) and due):
            from mppidock.control.obstacle_costs import obstacle_cost_field

            self._ofield = obstacle_cost_field(self.dock, self.cost, a, pose, m.cells)
            self._ofield_key = (m.version, pose.copy(), m.mask.copy())
            self._ofield_call = self._calls
        of = self._ofield
        return of, of.meta(), f.data, obs_meta, True

    def _search_fields(self, goal: np.ndarray):
        """The cost field (to the search waypoint ``goal``, around the mapped obstacles) and
        obstacle arguments of a search call; rebuilt when the waypoint or (at most every
        ``replan_period_s``) the obstacle cells change."""
        from mppidock.control.obstacle_costs import search_cost_field

        m = self.map
        key = self._sfield_key
        new_goal = key is None or not np.array_equal(key[0], goal)
        due = (self._calls - self._sfield_call) * self.mppi.dt >= self.avoid.replan_period_s
        if new_goal or (key[1] != m.version and due):
            self._sfield = search_cost_field(self.avoid, goal, m.cells)
            self._sfield_key = (goal.copy(), m.version)
            self._sfield_call = self._calls
        f = m.field
        if f is None:
            return self._sfield, self._sfield.meta(), self._no_obs, self._no_obs_meta, False
        obs_meta = np.array([f.x0, f.y0, f.h, f.cap, self._obs_gate])
        return self._sfield, self._sfield.meta(), f.data, obs_meta, True

    def _grid(self, role: str, data: np.ndarray, source, version=None) -> np.ndarray:
        """``data`` as the kernel reads it: itself at float64; at float32 a float32 copy,
        made again only when ``source`` (the field object holding ``data``) or ``version``
        changes (the obstacle map rewrites its field in place, its version bumps)."""
        if self._dtype is np.float64:
            return data
        hit = self._grids.get(role)
        if hit is None or hit[0] is not source or hit[1] != version:
            hit = (source, version, data.astype(np.float32))
            self._grids[role] = hit
        return hit[2]

    def _changed_enough(self, key) -> bool:
        return int(np.count_nonzero(self.map.mask ^ key[2])) >= self.avoid.replan_cells

    def _update_observer(self, state: np.ndarray) -> None:
        if not self.observer or self._prev is None:
            return
        x_prev, f_prev = self._prev
        cfg = self.mppi
        vessel = self.vessel
        pred = rk4_single(x_prev, f_prev, self._p, self.disturbance, cfg.dt,
                          cfg.observer_substeps)
        # Body-frame force / moment that would explain the velocity prediction error, in
        # scalar arithmetic (the same IEEE operations as the elementwise numpy it replaced,
        # at a third of the cost).
        dt = cfg.dt
        t0 = vessel.m11 * (float(state[3]) - float(pred[3])) / dt
        t1 = vessel.m22 * (float(state[4]) - float(pred[4])) / dt
        t2 = vessel.m33 * (float(state[5]) - float(pred[5])) / dt
        c, s = math.cos(state[2]), math.sin(state[2])
        fx = c * t0 - s * t1
        fy = s * t0 + c * t1
        gain = cfg.observer_gain
        d = self.disturbance.copy()
        # N, sanity bounds (MPPIConfig.observer_force_limit, observer_moment_limit)
        limit = cfg.observer_force_limit * (vessel.thrust_max - vessel.thrust_min) / 2
        mlim = cfg.observer_moment_limit
        d[W_FX] = min(limit, max(-limit, float(d[W_FX]) + gain * fx))
        d[W_FY] = min(limit, max(-limit, float(d[W_FY]) + gain * fy))
        d[W_N] = min(mlim, max(-mlim, float(d[W_N]) + gain * t2))
        self.disturbance = d

    def _applied_now(self, x0: np.ndarray, action: np.ndarray) -> None:
        """Remember the command applied at ``x0``: the observer's last step, the thrust-rate
        term's previous command and the Savitzky-Golay filter's history."""
        self._prev = (x0.copy(), action)
        self._last_action = action
        if len(self._history):  # shifted in place (numpy copies overlapping slices safely)
            self._history[:-1] = self._history[1:]
            self._history[-1] = action

    def applied(self, x0, action) -> None:
        """The command really applied at ``x0`` after :meth:`command` (a caller that
        overrode it, e.g. a brake law: docs/faults.md): the observer, the thrust-rate term
        and the smoothing filter then remember it instead of the controller's."""
        action = np.asarray(action, dtype=float).copy()
        self._prev = (np.asarray(x0, dtype=float).copy(), action)
        self._last_action = action
        if len(self._history):
            self._history[-1] = action

    def _filtered(self, U_star: np.ndarray) -> np.ndarray:
        """``U*`` through the Savitzky-Golay filter (``MPPIConfig.sg_window``, ``sg_order``):
        each step is the filter's value at the center of its window over the applied history,
        ``U*`` and ``U*``'s last step repeated past the horizon."""
        half = self.mppi.sg_window // 2
        seq = self._seq  # history, U*, U*'s last step repeated: (half + T + half, 4)
        T = U_star.shape[0]
        seq[:half] = self._history
        seq[half:half + T] = U_star
        seq[half + T:] = U_star[-1]
        # The windows as numpy's sliding_window_view(seq, window, axis=0) lays them out (the
        # same view, so the same matmul), through the plain ndarray constructor (as_strided's
        # Python layer cost ~10 us a call).
        windows = np.ndarray((T, 4, self.mppi.sg_window), dtype=seq.dtype, buffer=seq,
                             strides=(seq.strides[0], seq.strides[1], seq.strides[0]))
        return windows @ self._sg  # (T, 4, window) @ (window,)

    def command(self, state, dock) -> np.ndarray:
        """Thrust ``(4,)`` [N] for ``state`` ``(6,)`` and the dock estimate (thrusters in
        :data:`mppidock.vessel.model.THRUSTER_NAMES` order, docs/model.md).

        ``dock`` is a DockEstimate (its ``center``, ``theta``, ``status``) or a world pose
        ``(x, y, yaw)``. With no dock estimate (status ``none``, or ``None``) the vessel
        searches (:mod:`mppidock.control.search`, with ``avoid.search``): it steers to
        waypoints toward unexplored water; without a search (or before the first scan) it
        holds zero thrust and keeps the warm start. :attr:`phase` says which. An unknown
        status or a non-finite pose raises ``ValueError`` (see :func:`dock_pose` for why it
        is not taken as "no dock").
        """
        x0 = np.asarray(state, dtype=float).reshape(-1)
        if x0.shape != (6,) or not all(map(math.isfinite, x0.tolist())):
            raise ValueError(f"state must be 6 finite numbers, got {x0.tolist()}")
        pose = dock_pose(dock)  # checked before anything changes
        self._update_observer(x0)
        self._calls += 1
        searching = False
        if pose is None:
            target = None
            if self.search is not None:
                target = self.search.target(x0, self._calls * self.mppi.dt, self.map)
            if target is None:
                action = np.zeros(4)
                self._applied_now(x0, action)
                self.phase = "search" if self.search is not None else None
                return action
            pose, searching = np.asarray(target, dtype=float), True
        elif self.search is not None:
            self.search.waypoint = None  # a dock reading ends the search
        cfg, cost = self.mppi, self.cost
        cth, sth = math.cos(pose[2]), math.sin(pose[2])
        dock_vec = np.array([pose[0], pose[1], pose[2], cth, sth])
        d_goal = math.hypot(x0[0] - pose[0], x0[1] - pose[1])
        ex, ey = entry_point_xy(pose[0], pose[1], pose[2], self.dock.entry_offset)
        entrance_active = math.hypot(x0[0] - ex, x0[1] - ey) > cost.entrance_radius
        if searching:
            entrance_active = False  # a waypoint has no entrance
            self.phase = "search"
        else:
            self.phase = "hold" if d_goal < cost.hold_radius else "approach"
        Q = self._q_on if entrance_active else self._q_off
        scale = min(1.0, max(cfg.goal_noise_min, d_goal / cfg.goal_noise_radius))
        sigma = math.sqrt(cfg.noise_variance) * scale
        # rng.standard_normal(..., dtype=float32), the same numbers, drawn faster.
        eps = standard_normal_f32(self.rng, (4, cfg.noise_knots, cfg.samples))
        if cfg.noise_lowpass_s > 0:
            lowpass_knots(eps, self._knot_gain)
        integ = K.INTEG_EULER if cfg.integrator == "euler" else K.INTEG_RK4
        store = self.n_rollouts_kept > 0
        umin, umax = self.vessel.thrust_min, self.vessel.thrust_max
        if self._kernel32 is None:
            K.perturb(self.U, eps, sigma, umin, umax, cfg.null_sample, cfg.zero_sample,
                      self._applied, self._ctrl, self._last_action, self._max_step)
        else:
            f32 = np.float32
            self._kernel32.perturb(self.U.astype(f32), eps, f32(sigma), f32(umin), f32(umax),
                                   cfg.null_sample, cfg.zero_sample, self._applied,
                                   self._ctrl32, self._last_action.astype(f32),
                                   f32(self._max_step))
            self._ctrl[:] = self._ctrl32
        if self.thrust_limits is not None:
            lo, hi = self.thrust_limits
            np.clip(self._applied, lo[:, None, None], hi[:, None, None], out=self._applied)
        if searching:
            field, meta, obs, obs_meta, has_obs = self._search_fields(pose)
        else:
            field, meta, obs, obs_meta, has_obs = self._fields(pose)
        data = self._grid("cost", field.data, field)
        if has_obs:
            obs = self._grid("obstacle", obs, self.map.field, self.map.version)
        with _KERNEL_LOCK:
            numba.set_num_threads(cfg.threads)  # per calling thread
            if self._kernel32 is None:
                K.rollout_costs(x0, self._applied, self._last_action, self._p, self.disturbance,
                                cfg.dt, integ, dock_vec, data, meta, self._W, Q,
                                self._hull, field.walls, self._costs, self._terms,
                                self._traj, False, obs, obs_meta, has_obs)
            else:
                f32 = np.float32
                Q32 = self._q_on32 if entrance_active else self._q_off32
                self._kernel32.rollout_costs(
                    x0.astype(f32), self._applied, self._last_action.astype(f32), self._p32,
                    self.disturbance.astype(f32), f32(cfg.dt), integ, dock_vec.astype(f32),
                    data, meta.astype(f32), self._W32, Q32, self._hull32,
                    field.walls.astype(f32), self._costs32, self._terms32, self._traj, False,
                    obs, obs_meta.astype(f32), has_obs)
                self._costs[:] = self._costs32
                self._terms[:] = self._terms32
        # Importance-sampling control cost, lambda gamma u^T Sigma^-1 eps (base lambda: the
        # adapted temperature only reweights).
        self._costs += (cfg.temperature * cfg.control_cost / (sigma * sigma)) * self._ctrl
        # A rollout that diverged (forward Euler blows up at high yaw rates, e.g. under a
        # large disturbance estimate) costs NaN / inf: it gets no weight instead of poisoning
        # the average.
        # (the sum is finite when every cost is, and inf / NaN when one is not; a sum of
        # finite costs overflowing to inf only takes the exact test below)
        if not math.isfinite(self._costs.sum()):
            finite = np.isfinite(self._costs)
            self._costs[~finite] = _DIVERGED_COST
            self._terms[:, ~finite] = 0.0
        lam = self.temperature
        ess = K.path_weights(self._costs, lam, self._weights)
        if cfg.adaptive_temperature:
            target = max(1.0, cfg.target_ess * cfg.samples)
            low = (1.0 - cfg.ess_tolerance) * target
            high = (1.0 + cfg.ess_tolerance) * target
            for _ in range(cfg.temperature_iterations):
                if low <= ess <= high:
                    break
                # (np.clip's value, NaN included, without its dispatch)
                lam = float(min(max(lam * (target / ess) ** cfg.temperature_rate,
                                    cfg.temperature_min), cfg.temperature_max))
                ess = K.path_weights(self._costs, lam, self._weights)
            self.temperature = lam
        U_star = np.empty_like(self.U)
        if store:
            # The best samples, whose poses the figure keeps (np.argsort(costs)[:n] for
            # distinct costs, without sorting all K), copied out by weighted_sequence.
            order = np.empty(min(self.n_rollouts_kept, cfg.samples), dtype=np.int64)
            K.lowest(self._costs, order)
        else:
            order = self._no_order
        picked = np.empty((4, cfg.horizon, len(order)), dtype=self._dtype)
        K.weighted_sequence(self._weights, self._applied, U_star, order, picked)
        if self._sg is not None:
            U_star = self._filtered(U_star)
        # In Python floats: the same IEEE operations as numpy's on the four values (and
        # np.clip's, NaN included), without numpy's dispatch per operation.
        act = U_star[0].tolist()
        if cfg.smoothing > 0:
            sm, rest = cfg.smoothing, 1 - cfg.smoothing
            act = [sm * a + rest * b for a, b in zip(self._last_action.tolist(), act, strict=True)]
        lo, hi = self.vessel.thrust_min, self.vessel.thrust_max
        action = np.array([min(max(a, lo), hi) for a in act], dtype=float)
        if self.thrust_limits is not None:
            action = np.clip(action, *self.thrust_limits)
        U = np.empty_like(U_star)  # U* shifted by one step, its last step repeated
        U[:-1] = U_star[1:]
        U[-1] = U_star[-1]
        self.U = U
        self._applied_now(x0, action)
        rollouts = None
        if store:
            # The best rollouts' poses, rolled out again for these few samples only (the
            # kernel stores no poses for all K: a tenth of a call's time, for a figure that
            # keeps one set every 15 s).
            rollouts = np.empty((len(order), cfg.horizon + 1, 3))
            K.rollout_poses(x0, picked, self._p, self.disturbance, cfg.dt, integ, rollouts)
        self.last = MPPIStep(action=action, nominal=U_star, costs=self._costs.copy(),
                             weights=self._weights.copy(),
                             terms=self._terms @ self._weights, temperature=lam,
                             ess=float(ess), sigma=sigma, rollouts=rollouts,
                             disturbance=self.disturbance.copy(),
                             obstacle_cells=0 if self.map is None else len(self.map.cells))
        return action
