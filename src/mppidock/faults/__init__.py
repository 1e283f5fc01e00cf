"""Fault injection and handling (docs/faults.md): thruster, LiDAR, navigation and plant
faults, drawn per episode from its ``faults`` stream; detection from the model's prediction
residual, reconfiguration, slowing down and aborting."""

from mppidock.faults.config import FAULT_NAMES, FaultsConfig, parse_fault

__all__ = ["FAULT_NAMES", "FaultsConfig", "parse_fault"]
