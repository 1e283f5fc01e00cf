"""The simulation step and :class:`Config`, everything an episode needs.

Part of :mod:`mppidock.config` (import from there)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from mppidock import bounds
from mppidock.config.checks import _check_positive
from mppidock.config.control import AvoidConfig, CostConfig, MPPIConfig
from mppidock.config.sensors import LidarConfig
from mppidock.config.vessel import PlantOptions, VesselParams
from mppidock.config.world import DockConfig, WorldConfig


@dataclass(frozen=True)
class SimConfig:
    """Episode timing."""

    dt: float = 0.1  # s, control period, 10 Hz (ref code)
    duration: float = 150.0  # s, episode time limit
    hold_s: float = 10.0  # s, a dock counts once held this long (VRX docking task)

    def __post_init__(self) -> None:
        for name in ("dt", "duration", "hold_s"):
            _check_positive(name, getattr(self, name))
        if self.dt < bounds.MIN_SIM_DT_S:
            raise ValueError(f"dt must be at least {bounds.MIN_SIM_DT_S:g} s, got {self.dt!r}")
        bounds.check_duration("duration", self.duration, self.dt)
        if self.hold_s > bounds.MAX_DURATION_S:
            raise ValueError(f"hold_s must be at most {bounds.MAX_DURATION_S:g} s, got "
                             f"{self.hold_s!r}")


def _default_perception():
    from mppidock.perception import PerceptionConfig

    return PerceptionConfig()


def _default_navigation():
    from mppidock.navigation.config import NavigationConfig

    return NavigationConfig()


def _default_faults():
    from mppidock.faults.config import FaultsConfig

    return FaultsConfig()


@dataclass(frozen=True)
class Config:
    """Everything an episode needs; ``dock`` gives the nominal berth dimensions (perception
    and the world share them) and the default dock pose."""

    # the configuration's name: the preset's, or the TOML file's (docs/outputs.md, config_name)
    name: str = "default"
    # the controller's vessel model: hull, damping, thrusters (docs/model.md)
    vessel: VesselParams = dataclasses.field(default_factory=VesselParams)
    # how the simulated plant differs: integrator, thruster lag, rate limit (docs/model.md)
    plant: PlantOptions = dataclasses.field(default_factory=PlantOptions)
    dock: DockConfig = dataclasses.field(default_factory=DockConfig)  # the U (docs/model.md)
    lidar: LidarConfig = dataclasses.field(default_factory=LidarConfig)  # docs/perception.md
    sim: SimConfig = dataclasses.field(default_factory=SimConfig)  # timing (docs/outputs.md)
    # dock detection and tracking (docs/perception.md)
    perception: Any = dataclasses.field(default_factory=_default_perception)
    mppi: MPPIConfig = dataclasses.field(default_factory=MPPIConfig)  # docs/mppi.md
    cost: CostConfig = dataclasses.field(default_factory=CostConfig)  # docs/costs.md
    # obstacles in the world, for the simulator and the metrics only (docs/model.md)
    world: WorldConfig = dataclasses.field(default_factory=WorldConfig)
    # LiDAR obstacle map, clearance, search (docs/costs.md, "Obstacles")
    avoid: AvoidConfig = dataclasses.field(default_factory=AvoidConfig)
    # own-ship navigation from sensors (docs/navigation.md; off: the true state is read)
    navigation: Any = dataclasses.field(default_factory=_default_navigation)
    # injected faults and their handling (docs/faults.md; none by default)
    faults: Any = dataclasses.field(default_factory=_default_faults)

    def __post_init__(self) -> None:
        need = self.faults.needs_navigation
        if need and not self.navigation.enabled:
            raise ValueError(f"faults.names: {need[0]} acts on the navigation sensors; "
                             "expected navigation.enabled = true (e.g. --config realistic)")
        # The fields' relations (each field checked itself): the controller and the LiDAR
        # run on whole control periods of sim.dt.
        dt = self.sim.dt
        for key, period in (("mppi.dt", self.mppi.dt), ("lidar.rate_hz", 1 / self.lidar.rate_hz)):
            ratio = period / dt
            if round(ratio) < 1 or abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio):
                what = (f"mppi.dt = {period:g} s" if key == "mppi.dt" else
                        f"the LiDAR period 1 / lidar.rate_hz = {period:g} s")
                raise ValueError(f"{what} must be a whole multiple of sim.dt = {dt:g} s")
