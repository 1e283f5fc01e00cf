"""The simulator: Fossen plant + world + LiDAR + collision, stepped at the control rate."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from mppidock.config import Disturbance, LidarConfig, PlantOptions, VesselParams
from mppidock.sensors.lidar import Scan, add_noise, beam_angles
from mppidock.sim.backends import Backend, make_backend
from mppidock.vessel.model import (
    N_STATE,
    N_THRUST,
    disturbance_vector,
    euler_single,
    param_vector,
    rk4_single,
    saturate,
    wrap_angle,
)
from mppidock.world.frames import wrap_angle_scalar
from mppidock.world.geometry import World


@dataclass(frozen=True)
class Observation:
    """What one simulator step returns.

    Attributes
    ----------
    t : float
        Simulation time after the step [s].
    state : ndarray, shape (6,)
        True state ``[x, y, psi, u, v, r]``.
    thrust : ndarray, shape (4,)
        Thrust actually applied during the step [N] (after saturation, lag and rate limit).
    scan : Scan or None
        A new LiDAR sweep if one was taken at this instant, else ``None``.
    clearance : float
        Signed least hull-to-obstacle distance [m].
    collided : bool
        True when the hull touches or overlaps an obstacle (the episode is over).
    """

    t: float
    state: np.ndarray
    thrust: np.ndarray
    scan: Scan | None
    clearance: float
    collided: bool


@numba.njit(cache=True)
def _held_mean(cmd: np.ndarray, n: int) -> np.ndarray:
    """Mean of ``cmd`` held over ``n`` sub-steps, summed sub-step by sub-step as the
    lagged / rate-limited loop of :meth:`Simulator.step` sums them (the same numbers)."""
    out = np.zeros(cmd.shape[0])
    for _ in range(n):
        for i in range(cmd.shape[0]):
            out[i] += cmd[i]
    for i in range(cmd.shape[0]):
        out[i] /= n
    return out


class Simulator:
    """Vessel in a world, stepped at ``dt`` with a LiDAR sweep every ``1 / rate_hz`` s.

    Parameters
    ----------
    world : World
        Dock and obstacles.
    vessel : VesselParams
        Plant parameters.
    lidar : LidarConfig
        Sensor settings.
    seed : int or numpy.random.Generator
        LiDAR-noise stream (an int seeds a fresh ``PCG64``).
    plant : PlantOptions
        Integrator, sub-steps, thruster lag, thrust-rate limit.
    disturbance : Disturbance, optional
        Constant current and wind acting on the plant.
    dt : float
        Control period [s].
    backend : str or Backend
        ``"embedded"`` (default) or ``"pybullet"``, or a built backend object.
    scans : bool
        Take LiDAR sweeps (default). ``False``: nothing is cast and every observation's
        ``scan`` is ``None`` (for a driver that never reads the scan, e.g. the state-only
        Gymnasium environment); the LiDAR-noise stream is then not drawn from.
    """

    def __init__(
        self,
        world: World,
        vessel: VesselParams | None = None,
        lidar: LidarConfig | None = None,
        seed: int | np.random.Generator = 0,
        *,
        plant: PlantOptions | None = None,
        disturbance: Disturbance | None = None,
        dt: float = 0.1,
        backend: str | Backend = "embedded",
        backend_options: dict | None = None,
        scans: bool = True,
    ) -> None:
        self.world = world
        self.scans = bool(scans)
        self.vessel = vessel or VesselParams()
        self.lidar_config = lidar or LidarConfig()
        self.plant = plant or PlantOptions()
        self.disturbance = disturbance or Disturbance()
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a finite number > 0, got {dt!r}")
        self.dt = float(dt)
        period = 1.0 / self.lidar_config.rate_hz
        ratio = period / self.dt
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ValueError(
                f"LiDAR period {period} s must be a whole multiple of dt {self.dt} s"
            )
        self.scan_every = int(round(ratio))
        self.rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        if isinstance(backend, str):
            self.backend = make_backend(backend, world, self.vessel, self.lidar_config,
                                        **(backend_options or {}))
        else:
            self.backend = backend
        self.angles = beam_angles(self.lidar_config.n_beams)
        self._p = param_vector(self.vessel)
        # Compiled single-state integrators over the shared model (same as model.integrate).
        self._advance = rk4_single if self.plant.integrator == "rk4" else euler_single
        self._w = disturbance_vector(self.disturbance)
        self.state = np.zeros(N_STATE)
        self.thrust = np.zeros(N_THRUST)
        self.t = 0.0
        self.steps = 0
        self.collided = False

    def _scan(self) -> Scan:
        true = self.backend.cast(self.state[:3])
        return add_noise(true, self.angles, self.state[:3], self.t, self.lidar_config, self.rng)

    def reset(self, start_pose, start_velocity=None) -> Observation:
        """Place the vessel at world ``start_pose = (x, y, psi)`` (at rest unless
        ``start_velocity = (u, v, r)`` is given) and take the first sweep.

        Raises
        ------
        ValueError
            If the pose is not three finite numbers, or the hull overlaps an obstacle.
        """
        pose = np.asarray(start_pose, dtype=float).reshape(-1)
        if pose.shape != (3,) or not np.all(np.isfinite(pose)):
            raise ValueError(
                f"start pose must be three finite numbers X Y YAW, got {pose.tolist()}"
            )
        vel = np.zeros(3) if start_velocity is None else np.asarray(start_velocity, float)
        if vel.shape != (3,) or not np.all(np.isfinite(vel)):
            raise ValueError(f"start velocity must be three finite numbers, got {vel.tolist()}")
        clearance = self.backend.clearance(pose)
        if clearance <= 0.0:
            raise ValueError(
                f"start pose ({pose[0]:g}, {pose[1]:g}, {pose[2]:g}) overlaps an obstacle "
                f"(clearance {clearance:.3f} m); expected a pose clear of every wall"
            )
        self.state = np.concatenate([pose, vel])
        self.state[2] = wrap_angle(self.state[2])
        self.thrust = np.zeros(N_THRUST)
        self.t = 0.0
        self.steps = 0
        self.collided = False
        self.backend.sync(self.state, self.thrust)
        return Observation(self.t, self.state.copy(), self.thrust.copy(),
                           self._scan() if self.scans else None, clearance, False)

    def step(self, thrust) -> Observation:
        """Apply commanded ``thrust`` ``(4,)`` [N] for one control period (thrusters in
        :data:`mppidock.vessel.model.THRUSTER_NAMES` order).

        Raises
        ------
        ValueError
            On a wrong shape or non-finite thrust.
        RuntimeError
            When stepping after a collision (call :meth:`reset`).
        """
        cmd = np.asarray(thrust, dtype=float).reshape(-1)
        if cmd.shape != (N_THRUST,) or not all(map(math.isfinite, cmd.tolist())):
            raise ValueError(f"thrust must be {N_THRUST} finite numbers [N], got {cmd.tolist()}")
        if self.collided:
            raise RuntimeError("the episode ended in a collision; call reset() first")
        cmd = saturate(cmd, self.vessel)
        x = self.state
        h = self.dt / self.plant.substeps
        lag = self.plant.thruster_lag_s
        rate = self.plant.thrust_rate_limit
        n = self.plant.substeps
        if lag <= 0.0 and rate <= 0.0:
            # Ideal thrusters: the command holds over every sub-step, so one compiled call
            # integrates them all (the numbers of the sub-step loop below, one call each).
            self.thrust = cmd
            applied = _held_mean(cmd, n)
            x = self._advance(x, cmd, self._p, self._w, self.dt, n)
        else:
            applied_sum = np.zeros(N_THRUST)
            for _ in range(n):
                if lag > 0.0:
                    # Exact first-order response over a sub-step to a constant command.
                    target = cmd + (self.thrust - cmd) * math.exp(-h / lag)
                else:
                    target = cmd
                if rate > 0.0:
                    # Rate-limited thruster: at most rate * h [N] of change per sub-step.
                    target = np.clip(target, self.thrust - rate * h, self.thrust + rate * h)
                self.thrust = target
                applied_sum += self.thrust
                x = self._advance(x, self.thrust, self._p, self._w, h, 1)
            applied = applied_sum / n
        # x is the integrators' new array (they copy their input): wrapped in place.
        x[2] = wrap_angle_scalar(float(x[2]))  # wrap_angle's numbers, as a scalar
        self.state = x
        self.steps += 1
        self.t = self.steps * self.dt
        clearance = self.backend.clearance(self.state[:3])
        self.collided = clearance <= 0.0
        self.backend.sync(self.state, self.thrust)
        scan = self._scan() if self.scans and self.steps % self.scan_every == 0 else None
        return Observation(self.t, self.state.copy(), applied, scan, clearance, self.collided)

    def close(self) -> None:
        """Release the backend."""
        self.backend.close()
