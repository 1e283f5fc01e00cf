"""What a :class:`~mppidock.sim.loop.DockingLoop` is made of, built from its spec.

:func:`build_parts` makes the simulator (with the onboard navigation and faults, when the
spec turns them on), the default perception and controller where the driver gives none,
and the hull-to-obstacle checker that the ``min_obstacle_clearance_m`` metric uses. The
loop itself (sim/loop.py) only runs them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from mppidock.sim.spec import EpisodeSpec


@dataclass
class LoopParts:
    """The built pieces of one docking loop."""

    world: Any  # World: walls and obstacles (spec.world())
    sim: Any  # Simulator
    perception: Any  # update(scan) / predict(t) / reset()
    controller: Any  # command(state, target) / reset() / last
    built_controller: Any  # the controller when built here (its stream is respawned), else None
    onboard: Any  # the onboard navigation and faults (sim/onboard.py), None when all off
    obstacle_checker: Any  # CollisionChecker over the obstacles only (a metric), or None


def build_parts(spec: EpisodeSpec, streams, *, controller=None, perception=None,
                rollouts_kept: int = 0, backend_options: dict | None = None,
                scans: bool = True) -> LoopParts:
    """Build the simulator, onboard systems, perception and controller of ``spec``.

    Parameters
    ----------
    spec : EpisodeSpec
        The checked episode spec.
    streams : EpisodeStreams
        The episode's random streams (:func:`~mppidock.sim.seeding.episode_streams`).
    controller, perception : object, optional
        The driver's own; default an ``MPPIController`` on ``streams.mppi`` and a
        ``DockPerception`` of the spec's configuration.
    rollouts_kept, backend_options, scans
        As :class:`~mppidock.sim.loop.DockingLoop` takes them.

    Returns
    -------
    LoopParts
        On an exception while building the perception or controller the simulator is
        closed first.
    """
    from mppidock.sim.onboard import build_onboard
    from mppidock.sim.simulator import Simulator

    cfg = spec.config
    world = spec.world()
    obstacle_checker = None
    if world.obstacles:
        from mppidock.world.collision import CollisionChecker

        obstacle_checker = CollisionChecker(world, cfg.vessel, obstacles_only=True)
    # navigation from sensors, injected faults and their handling (None when all off:
    # docs/navigation.md, docs/faults.md)
    onboard = build_onboard(spec, streams)
    plant_vessel = cfg.vessel if onboard is None else onboard.plant_vessel()
    sim = Simulator(world, plant_vessel, cfg.lidar, streams.lidar, plant=cfg.plant,
                    disturbance=spec.disturbance, dt=cfg.sim.dt, backend=spec.backend,
                    backend_options=backend_options, scans=scans)
    built = None
    try:
        if perception is None:
            from mppidock.perception import DockPerception

            perception = DockPerception(cfg.dock, cfg.perception)
        if controller is None:
            from mppidock.control.mppi import MPPIController

            controller = built = MPPIController(cfg.vessel, cfg.mppi, cfg.cost, cfg.dock,
                                                streams.mppi, n_rollouts_kept=rollouts_kept,
                                                avoid=cfg.avoid)
    except BaseException:
        sim.close()
        raise
    return LoopParts(world, sim, perception, controller, built, onboard, obstacle_checker)
