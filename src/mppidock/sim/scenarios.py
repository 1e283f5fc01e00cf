"""Scenario presets, defined in the dock frame (origin at the dock center, +x into the berth
toward the back wall) and moved with the dock into the world frame."""

from __future__ import annotations

import math

import numpy as np

from mppidock.world.frames import compose

# name -> dock-frame start pose (x [m], y [m], heading [rad])
SCENARIOS = {
    "front": (-10.0, 0.0, 0.0),
    "side": (0.0, -8.0, 0.0),
    "behind": (10.0, 0.0, math.pi),
}


def scenario_start(name: str, dock_pose) -> np.ndarray:
    """World start pose ``(3,)`` of scenario ``name`` for a dock at world ``dock_pose``."""
    if name not in SCENARIOS:
        raise ValueError(f"unknown scenario {name!r}; expected one of {', '.join(SCENARIOS)}")
    return compose(dock_pose, SCENARIOS[name])
