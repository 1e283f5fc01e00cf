"""What the Gymnasium environments put in the docking loop's controller and perception slots
(:mod:`mppidock.envs.docking`): the agent-supplied thrust, the true dock pose of
``DockingState-v0`` and ``perception=False``, and the one-thread numerics while perception runs."""

from __future__ import annotations

import contextlib

import numpy as np

_THREADPOOLS = None


def _one_thread(active: bool):
    """One thread for the per-scan numerics (BLAS, OpenMP) while perception runs, as
    ``mppidock run`` does (the work per call is small; thread pools add only hand-off
    latency, and the same thread count gives the same numbers)."""
    global _THREADPOOLS
    if not active:
        return contextlib.nullcontext()
    if _THREADPOOLS is None:
        from threadpoolctl import ThreadpoolController

        import mppidock.perception  # noqa: F401 - load its libraries before looking
        _THREADPOOLS = ThreadpoolController()
    if all(lib.num_threads == 1 for lib in _THREADPOOLS.lib_controllers):
        # already one thread each (OPENBLAS_NUM_THREADS=1, a worker process): the limit
        # would set 1 and restore 1 on every step (~15 us)
        return contextlib.nullcontext()
    return _THREADPOOLS.limit(limits=1)


class _NoController:
    """The loop's controller slot: the agent supplies every thrust, so it is never asked."""

    last = None

    def command(self, state, target):  # pragma: no cover - the env always passes thrust
        raise RuntimeError("the Gymnasium environment supplies the thrust")

    def reset(self) -> None:
        pass


class _TruePerception:
    """DockingState-v0's perception: the true dock pose, always ``full`` (explicitly the
    ground-truth task; the LiDAR is off)."""

    def __init__(self, dock_pose, entry_offset: float) -> None:
        from mppidock.perception.estimate import DockEstimate, entry_point

        center = np.asarray(dock_pose[:2], dtype=float)
        theta = float(dock_pose[2])
        self.estimate = DockEstimate(status="full", center=center, theta=theta,
                                     entry=entry_point(center, theta, entry_offset),
                                     quality=1.0)

    def update(self, scan):
        return self.estimate

    def predict(self, t):
        return self.estimate

    def reset(self) -> None:
        pass


class _NoPerception:
    """``perception=False``: no dock detection runs (an agent that learns from the LiDAR
    sectors alone); every estimate says "no dock"."""

    def update(self, scan):
        from mppidock.perception.estimate import DockEstimate

        return DockEstimate.none(scan.stamp)

    def predict(self, t):
        from mppidock.perception.estimate import DockEstimate

        return DockEstimate.none(t)

    def reset(self) -> None:
        pass

