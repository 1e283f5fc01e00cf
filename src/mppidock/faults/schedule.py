"""The faults of one episode, drawn from its ``faults`` stream, and their effect on the
plant and the sensors (docs/faults.md, "Injection").

:func:`draw_faults` turns ``FaultsConfig.names`` into :class:`FaultEvent` s (start time,
thruster(s), value: always drawn in the same order, so a given name list and seed give the
same events whatever else changes). :class:`InjectedFaults` answers the simulator side:
the thrust the plant really delivers, whether the LiDAR and GNSS deliver, the GNSS and
compass offsets, and the plant's parameters.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from mppidock.config import VesselParams
from mppidock.faults.config import STATIC_FAULTS, FaultsConfig


@dataclass(frozen=True)
class FaultEvent:
    """One injected fault.

    Attributes
    ----------
    name : str
        Its name (:data:`~mppidock.faults.config.FAULT_NAMES`).
    start_s, end_s : float
        Active over ``[start_s, end_s)`` [s] (``end_s`` inf: to the end).
    thrusters : tuple of int
        The thrusters it acts on (thruster faults).
    value : float
        Stuck thrust [N], limit fraction, offset [m] or bias step [rad], by kind.
    direction : float
        GNSS jump direction [rad, world].
    """

    name: str
    start_s: float
    end_s: float
    thrusters: tuple = ()
    value: float = 0.0
    direction: float = 0.0

    def active(self, t: float) -> bool:
        return self.start_s <= t < self.end_s

    def to_dict(self) -> dict:
        return {"name": self.name, "start_s": self.start_s,
                "end_s": self.end_s if math.isfinite(self.end_s) else None,
                "thrusters": list(self.thrusters), "value": self.value}


def draw_faults(cfg: FaultsConfig, vessel: VesselParams,
                rng: np.random.Generator) -> tuple[FaultEvent, ...]:
    """The events of ``cfg.names`` for one episode (``rng``: its ``faults`` stream)."""
    events = []
    for name, at in cfg.parsed:
        # every draw happens for every name, in this order (stable streams)
        t_draw = float(rng.uniform(cfg.start_min_s, cfg.start_max_s))
        perm = rng.permutation(4)
        u = float(rng.uniform())
        ang = float(rng.uniform(0.0, 2 * math.pi))
        t0 = 0.0 if name in STATIC_FAULTS else (t_draw if at is None else at)
        first = int(perm[0]) if cfg.thruster < 0 else cfg.thruster
        second = int(perm[1]) if perm[1] != first else int(perm[0])
        inf = math.inf
        if name == "thruster-loss":
            events.append(FaultEvent(name, t0, inf, (first,), 0.0))
        elif name == "thruster-stuck":
            v = vessel.thrust_min + u * (vessel.thrust_max - vessel.thrust_min)
            events.append(FaultEvent(name, t0, inf, (first,), v))
        elif name == "thruster-reduced":
            events.append(FaultEvent(name, t0, inf, (first,), cfg.reduced_fraction))
        elif name == "two-thruster-loss":
            events.append(FaultEvent(name, t0, inf, (first, second), 0.0))
        elif name == "lidar-blackout":
            events.append(FaultEvent(name, t0, t0 + cfg.blackout_s))
        elif name == "gnss-outage":
            events.append(FaultEvent(name, t0, t0 + cfg.outage_s))
        elif name == "gnss-jump":
            events.append(FaultEvent(name, t0, t0 + cfg.jump_s, value=cfg.jump_m,
                                     direction=ang))
        elif name == "compass-bias":
            events.append(FaultEvent(name, t0, inf, value=math.radians(cfg.compass_step_deg)))
        elif name == "nav-lidar-loss":
            events.append(FaultEvent(name, t0, t0 + cfg.outage_s))
        elif name == "plant-mismatch":
            events.append(FaultEvent(name, 0.0, inf, value=cfg.mismatch))
        elif name == "thrust-mismatch":
            events.append(FaultEvent(name, 0.0, inf, value=cfg.thrust_mismatch))
    return tuple(events)


class InjectedFaults:
    """The simulator's side of an episode's faults (hooks read by the loop, the plant and
    the navigation sensors)."""

    def __init__(self, events: tuple[FaultEvent, ...], vessel: VesselParams) -> None:
        self.events = events
        self.vessel = vessel
        self._thr = [e for e in events if e.thrusters]
        self._gain = 1.0
        for e in events:
            if e.name == "thrust-mismatch":
                self._gain *= 1.0 - e.value

    def plant_vessel(self, vessel: VesselParams) -> VesselParams:
        """The plant's parameters (plant-mismatch scales mass and damping)."""
        for e in self.events:
            if e.name == "plant-mismatch":
                k = 1.0 + e.value
                vessel = dataclasses.replace(
                    vessel, m11=vessel.m11 * k, m22=vessel.m22 * k, m33=vessel.m33 * k,
                    d11=vessel.d11 * k, d22=vessel.d22 * k, d33=vessel.d33 * k,
                    d11q=vessel.d11q * k, d22q=vessel.d22q * k, d33q=vessel.d33q * k)
        return vessel

    def actuate(self, cmd: np.ndarray, t: float) -> np.ndarray:
        """The thrust the plant delivers [N] for the command ``cmd`` (4,) at time ``t``."""
        if not self._thr and self._gain == 1.0:
            return cmd
        v = self.vessel
        out = np.clip(np.asarray(cmd, dtype=float), v.thrust_min, v.thrust_max) * self._gain
        for e in self._thr:
            if not e.active(t):
                continue
            for i in e.thrusters:
                if e.name == "thruster-reduced":
                    out[i] = float(np.clip(out[i], v.thrust_min * e.value,
                                           v.thrust_max * e.value))
                else:
                    out[i] = e.value
        return out

    def lidar_ok(self, t: float) -> bool:
        return not any(e.active(t) for e in self.events
                       if e.name in ("lidar-blackout", "nav-lidar-loss"))

    def gnss_available(self, t: float) -> bool:
        return not any(e.active(t) for e in self.events
                       if e.name in ("gnss-outage", "nav-lidar-loss"))

    def gnss_offset(self, t: float) -> np.ndarray:
        off = np.zeros(2)
        for e in self.events:
            if e.name == "gnss-jump" and e.active(t):
                off += e.value * np.array([math.cos(e.direction), math.sin(e.direction)])
        return off

    def compass_offset(self, t: float) -> float:
        return sum(e.value for e in self.events if e.name == "compass-bias" and e.active(t))

    def first_start(self, kinds=None) -> float | None:
        """The earliest start of the events (of ``kinds`` when given)."""
        ts = [e.start_s for e in self.events if kinds is None or e.name in kinds]
        return min(ts) if ts else None
