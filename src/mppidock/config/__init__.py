"""Configuration: one frozen dataclass per component, the paper's values as defaults.

Every physical constant carries its unit and its source. Overrides happen only at the edge
(CLI flags, a TOML file) through :func:`dataclasses.replace`; unknown keys raise
``ValueError`` naming the key.

Sources
-------
paper
    Vijayakumar, Atmanand, Somayajula, "Model Predictive Path Integral Docking of Fully
    Actuated Surface Vessel" (arXiv 2501.09668).
ref code
    The authors' published code (``QuarterRoboatDynamics``, ``dockbay.urdf``), figures as
    listed with their sources in docs/model.md and docs/mppi.md.

Layout (each part documents its own fields): :mod:`~mppidock.config.vessel` (vessel, plant,
disturbance), :mod:`~mppidock.config.world` (berth, obstacles),
:mod:`~mppidock.config.sensors` (LiDAR), :mod:`~mppidock.config.control` (MPPI, cost terms,
avoidance), :mod:`~mppidock.config.episode` (simulation step, :class:`Config`),
:mod:`~mppidock.config.presets` (presets, loading), :mod:`~mppidock.config.toml` (dicts and
TOML), :mod:`~mppidock.config.checks` (value checks). Every public name is importable from
``mppidock.config`` itself.
"""

from __future__ import annotations

from mppidock.config.checks import (  # noqa: F401
    _check_finite,
    _check_positive,
    _check_range,
)
from mppidock.config.control import (  # noqa: F401
    FORMULATIONS,
    INTEGRATORS,
    PRECISIONS,
    SPEED_PENALTIES,
    AvoidConfig,
    CostConfig,
    MPPIConfig,
)
from mppidock.config.episode import (  # noqa: F401
    Config,
    SimConfig,
    _default_faults,
    _default_navigation,
    _default_perception,
)
from mppidock.config.presets import (  # noqa: F401
    PRESETS,
    load_config,
    load_config_and_preset,
    paper_config,
    realistic_config,
)
from mppidock.config.sensors import (  # noqa: F401
    LidarConfig,
)
from mppidock.config.toml import (  # noqa: F401
    _fields_to_dict,
    override,
    to_dict,
    to_toml,
)
from mppidock.config.vessel import (  # noqa: F401
    Disturbance,
    PlantOptions,
    VesselParams,
)
from mppidock.config.world import (  # noqa: F401
    DockConfig,
    WorldConfig,
    u_circumradius,
)
from mppidock.control.terms import COST_TERM_NAMES  # noqa: F401 (re-exported)

__all__ = [
    "Config",
    "MPPIConfig",
    "CostConfig",
    "load_config",
    "load_config_and_preset",
    "paper_config",
    "realistic_config",
    "PRESETS",
    "VesselParams",
    "PlantOptions",
    "Disturbance",
    "DockConfig",
    "LidarConfig",
    "SimConfig",
    "WorldConfig",
    "AvoidConfig",
    "to_dict",
    "override",
    "to_toml",
]
