"""Fault settings: the ``[faults]`` TOML table (docs/faults.md).

``names`` lists the named faults of an episode (:data:`FAULT_NAMES`), each ``NAME`` (start
time drawn from the episode's ``faults`` stream, uniform in ``[start_min_s, start_max_s]``)
or ``NAME@T`` (start at ``T`` seconds). The other fields size the faults and tune their
handling. Values are this project's choices (no source) unless a comment names one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

# name -> what it does (docs/faults.md, "Named faults")
FAULTS = {
    "thruster-loss": "one thruster stuck at zero",
    "thruster-stuck": "one thruster stuck at a value drawn uniformly within its limits",
    "thruster-reduced": "one thruster limited to reduced_fraction of its limits",
    "two-thruster-loss": "two thrusters stuck at zero",
    "lidar-blackout": "no LiDAR scans for blackout_s",
    "gnss-outage": "no GNSS fixes for outage_s",
    "gnss-jump": "GNSS fixes offset by jump_m (random direction) for jump_s",
    "compass-bias": "compass bias steps by compass_step_deg",
    "nav-lidar-loss": "GNSS outage and LiDAR blackout together, for outage_s",
    "plant-mismatch": "plant mass and damping (1 + mismatch) x the model's, from the start",
    "thrust-mismatch": "plant thrust (1 - thrust_mismatch) x the command, from the start",
}
FAULT_NAMES = tuple(FAULTS)
# faults that act on the navigation sensors (they need navigation.enabled)
NAV_FAULTS = ("gnss-outage", "gnss-jump", "compass-bias", "nav-lidar-loss")
# faults present from t = 0 (a start time is meaningless)
STATIC_FAULTS = ("plant-mismatch", "thrust-mismatch")


def parse_fault(text: str) -> tuple[str, float | None]:
    """``"NAME"`` or ``"NAME@T"`` -> ``(name, T or None)``; ValueError naming the bad part."""
    if not isinstance(text, str):
        raise ValueError(f"a fault must be a string NAME or NAME@T, got {text!r}")
    name, sep, at = text.strip().partition("@")
    if name not in FAULTS:
        raise ValueError(f"unknown fault {name!r}; expected one of {', '.join(FAULT_NAMES)} "
                         "(optionally NAME@T with T in seconds)")
    if not sep:
        return name, None
    try:
        t = float(at)
    except ValueError:
        t = math.nan
    if not math.isfinite(t) or t < 0:
        raise ValueError(f"fault start time in {text!r} must be a finite number of seconds "
                         f">= 0, got {at!r}")
    return name, t


def _number(name: str, value, lo: float, hi: float, *, open_lo: bool = False) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    if value < lo or value > hi or (open_lo and value == lo):
        raise ValueError(f"{name} must be in {'(' if open_lo else '['}{lo:g}, {hi:g}], "
                         f"got {value!r}")


@dataclass(frozen=True)
class FaultsConfig:
    """Injected faults and how the vessel handles them (docs/faults.md)."""

    names: tuple = ()  # of "NAME" / "NAME@T" (FAULT_NAMES)
    start_min_s: float = 5.0  # s, earliest drawn start time
    start_max_s: float = 30.0  # s, latest drawn start time
    thruster: int = -1  # which thruster (0-3, THRUSTER_NAMES order); -1: drawn per episode
    reduced_fraction: float = 0.5  # -, thruster-reduced's share of the limits
    blackout_s: float = 5.0  # s
    outage_s: float = 30.0  # s
    jump_m: float = 3.0  # m
    jump_s: float = 10.0  # s
    compass_step_deg: float = 5.0  # deg
    mismatch: float = 0.3  # -, plant mass and damping factor 1 + mismatch
    thrust_mismatch: float = 0.3  # -, plant thrust factor 1 - thrust_mismatch
    # --- handling (docs/faults.md, "Handling") ---
    handling: bool = True  # detect, reconfigure, slow down and abort (False: never)
    # N: a residual above this (and above 3 x the quiet residual's RMS) starts a diagnosis;
    # a thruster whose delivered thrust differs from the command by more than this on
    # average over it is declared failed (docs/faults.md, "Handling"). Small, so that a
    # thruster the approach uses lightly (0.2-0.3 N) is still diagnosed within ~1 s
    detect_threshold_n: float = 0.15
    detect_window_s: float = 1.0  # s
    # s: after an abort the vessel brakes and holds for this long, then the episode ends
    abort_hold_s: float = 5.0
    # s: LiDAR silent this long counts as lost (slow down; with navigation lost: abort)
    lidar_lost_s: float = 0.5
    # s: no GNSS fix fused for this long counts as navigation lost (with the LiDAR lost:
    # abort)
    gnss_lost_s: float = 3.0

    def __post_init__(self) -> None:
        names = self.names
        if isinstance(names, str) or not isinstance(names, (list, tuple)):
            raise ValueError(f"names must be a list of fault names, got {names!r}")
        for n in names:
            parse_fault(n)
        object.__setattr__(self, "names", tuple(n.strip() for n in names))
        _number("start_min_s", self.start_min_s, 0.0, 1e5)
        _number("start_max_s", self.start_max_s, 0.0, 1e5)
        if self.start_max_s < self.start_min_s:
            raise ValueError(f"start_max_s ({self.start_max_s}) must not be below "
                             f"start_min_s ({self.start_min_s})")
        if (isinstance(self.thruster, bool) or not isinstance(self.thruster, int)
                or not -1 <= self.thruster <= 3):
            raise ValueError(f"thruster must be an integer in [-1, 3] (-1: drawn), got "
                             f"{self.thruster!r}")
        _number("reduced_fraction", self.reduced_fraction, 0.0, 1.0)
        for name in ("blackout_s", "outage_s", "jump_s", "abort_hold_s", "detect_window_s",
                     "lidar_lost_s", "gnss_lost_s"):
            _number(name, getattr(self, name), 0.0, 1e5, open_lo=True)
        _number("jump_m", self.jump_m, 0.0, 1e3)
        _number("compass_step_deg", self.compass_step_deg, -180.0, 180.0)
        _number("mismatch", self.mismatch, -0.9, 10.0)
        _number("thrust_mismatch", self.thrust_mismatch, -1.0, 0.99)
        _number("detect_threshold_n", self.detect_threshold_n, 0.0, 1e3, open_lo=True)
        if not isinstance(self.handling, bool):
            raise ValueError(f"handling must be true or false, got {self.handling!r}")

    @property
    def parsed(self) -> tuple[tuple[str, float | None], ...]:
        """``names`` as ``(name, start or None)`` pairs."""
        return tuple(parse_fault(n) for n in self.names)

    @property
    def needs_navigation(self) -> tuple[str, ...]:
        """The named faults that act on the navigation sensors."""
        return tuple(n for n, _ in self.parsed if n in NAV_FAULTS)


def with_faults(cfg, names, flag: str = "faults"):
    """``cfg`` with ``names`` added to ``cfg.faults.names``; ValueError (naming ``flag``)
    on an unknown name or a navigation fault without navigation."""
    import dataclasses

    for n in names:
        try:
            parse_fault(n)
        except ValueError as exc:
            raise ValueError(f"{flag}: {exc}") from None
    try:
        return dataclasses.replace(cfg, faults=dataclasses.replace(
            cfg.faults, names=tuple(cfg.faults.names) + tuple(n.strip() for n in names)))
    except ValueError as exc:
        raise ValueError(f"{flag}: {exc}") from None


def fault_entries(entries, text: str, flag: str = "--faults") -> list:
    """eval's ``--faults NAME[,NAME...]``: each configuration entry once per fault, named
    ``CONFIG+NAME``, with that fault added (ValueError naming ``flag`` on a bad name)."""
    import dataclasses

    names = [n.strip() for n in str(text).split(",") if n.strip()]
    if not names:
        raise ValueError(f"{flag} must name at least one fault, got {text!r}")
    out = []
    for e in entries:
        for n in names:
            cfg = with_faults(e.config, [n], flag)
            cfg = dataclasses.replace(cfg, name=f"{e.config.name}+{n}")
            out.append(dataclasses.replace(e, name=cfg.name, config=cfg))
    return out
