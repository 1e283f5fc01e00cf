"""Compile the controller and exercise perception before an episode's timed loop.

The first MPPI call of a process compiles the numba kernels (about 30 s) unless numba's
on-disk cache holds them (then loading takes well under a second). :class:`WarmUp` makes
that happen once per process and sample shape, outside the loop's timing and without
touching any episode stream; :meth:`WarmUp.announce` says so first when it is going to
compile.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

COMPILE_NOTICE = "compiling the controller (first run only, ~30 s)"


def kernels_ready(precision: str = "float64") -> bool:
    """True when the controller's numba kernels for ``precision`` (``MPPIConfig.precision``;
    at float32 :mod:`mppidock.control.kernel32`'s rollouts and perturb) are compiled in this
    process or held in numba's on-disk cache (read from its index files: cheap). False
    when unsure."""
    from mppidock.control import kernel as K

    fns = list(K.CALL_KERNELS)
    if precision == "float32":
        from mppidock.control import kernel32

        try:
            rollouts = kernel32.load().ROLLOUT_KERNELS
        except Exception:  # noqa: BLE001  (it is loaded again, and fails loudly, when used)
            return False
        fns = [*rollouts, *(f for f in fns if f not in K.ROLLOUT_KERNELS)]
    for fn in fns:
        if fn.signatures:
            continue
        try:  # numba's cache index (private API: any failure counts as "not cached")
            if not fn._cache._cache_file._load_index():
                return False
        except Exception:  # noqa: BLE001
            return False
    return True


class WarmUp:
    """Which controller shapes this process has warmed up.

    One instance per process is enough (:data:`PROCESS_WARM_UP`, the default of
    :class:`~mppidock.sim.loop.DockingLoop` and :func:`~mppidock.sim.episode.run_episode`);
    a fresh instance warms up again.
    """

    def __init__(self) -> None:
        self._done: set[tuple[int, int, int, str]] = set()
        self._announced = False

    def announce(self, notice: Callable[[str], None], precision: str = "float64") -> bool:
        """``notice(COMPILE_NOTICE)`` when the kernels (for ``precision``,
        :func:`kernels_ready`) are neither compiled nor cached, once per instance (call it
        before building the simulator: its kernels compile too). Returns True when it
        spoke."""
        if self._announced or kernels_ready(precision):
            return False
        self._announced = True
        notice(COMPILE_NOTICE)
        return True

    def __call__(self, cfg, obs) -> bool:
        """Warm up for ``cfg`` (a :class:`~mppidock.config.Config`) from the observation
        ``obs`` (its ``state`` and ``scan``), unless this shape was warmed up already.
        Returns True when it ran."""
        key = (cfg.mppi.samples, cfg.mppi.horizon, cfg.mppi.noise_knots, cfg.mppi.precision)
        if key in self._done:
            return False
        from mppidock.control.mppi import MPPIController
        from mppidock.perception import DockPerception

        rng = np.random.default_rng(0)
        ctl = MPPIController(cfg.vessel, cfg.mppi, cfg.cost, cfg.dock, rng)
        ctl.command(obs.state, (obs.state[0] + 5.0, obs.state[1], 0.0))
        ctl.command(obs.state, (obs.state[0] + 5.0, obs.state[1], 0.0))
        if obs.scan is not None:
            estimate = DockPerception(cfg.dock, cfg.perception).update(obs.scan)
            from mppidock.control.obstacles import ObstacleMap

            ObstacleMap(cfg.avoid, cfg.dock).update(obs.scan, estimate)  # compiles its kernels
        self._done.add(key)
        return True


PROCESS_WARM_UP = WarmUp()
