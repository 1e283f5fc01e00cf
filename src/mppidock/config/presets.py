"""The built-in presets (``default``, ``paper``, ``realistic``) and loading a configuration
from a preset name or a TOML file.

Part of :mod:`mppidock.config` (import from there)."""

from __future__ import annotations

import dataclasses

from mppidock.config.control import CostConfig, MPPIConfig
from mppidock.config.episode import Config, _default_perception
from mppidock.config.toml import override


def paper_config() -> Config:
    """The paper as published: Table I weights, its formulas, the ref code's MPPI settings."""
    cost = CostConfig(
        formulation="paper", speed_penalty="paper", w_dock_goal=1.0, w_max_speed=5.0,
        w_dock_entrance=3.0, w_collision=0.0, w_arrival=0.0, w_terminal=0.0, w_hold=0.0,
    )
    mppi = MPPIConfig(
        samples=500, horizon=30, noise_knots=30, control_cost=0.0, null_sample=False,
        zero_sample=False, adaptive_temperature=False, goal_noise_min=1.0, smoothing=0.0,
        sg_window=0,
    )
    return Config(name="paper", cost=cost, mppi=mppi)


def realistic_config() -> Config:
    """The default controller with navigation from sensors (docs/navigation.md): GNSS
    (1 m noise, 1 m Gauss-Markov bias), compass (1 deg), gyro and speed log, fused by the
    EKF; the dock-relative final approach."""
    from mppidock.navigation.config import NavigationConfig

    # m/sqrt(s): the dock track follows its readings faster than with the true state (0.01),
    # since the navigation estimate the scans are posed with drifts by ~0.1 m/sqrt(s) (a
    # 1 m Gauss-Markov bias over 300 s): docs/navigation.md, "Perception"
    # Keyframes (earlier scans a late reading is checked against) are posed with the
    # estimate of their time: keep the last 3 (~3 m of path), over which it drifts little
    # (with 15, a behind start's right reading was refuted by old views and the vessel
    # steered for a wrong-way berth into a side wall)
    perception = dataclasses.replace(_default_perception(), track_q_pos=0.1,
                                     track_keyframes=3)
    return Config(name="realistic", navigation=NavigationConfig(enabled=True),
                  perception=perception)


PRESETS = {"default": Config, "paper": paper_config, "realistic": realistic_config}


def load_config(spec: str | None = None) -> Config:
    """A built-in preset name (``default``, ``paper``) or a TOML file of overrides.

    A TOML file may set ``preset = "paper"`` at its top level to start from that preset
    (default: ``default``); every other key must name a field, e.g. ``[cost] w_back = 0.2``.

    Raises
    ------
    ValueError
        Unknown preset, unreadable or invalid TOML, unknown key, invalid value.
    """
    return load_config_and_preset(spec)[0]


def load_config_and_preset(spec: str | None = None) -> tuple[Config, str]:
    """:func:`load_config`, and the name of the preset the configuration started from (for
    the provenance: a TOML file's ``preset`` key, ``default`` when it has none)."""
    import tomllib
    from pathlib import Path

    if spec is None or spec in PRESETS:
        return PRESETS[spec or "default"](), spec or "default"
    path = Path(spec)
    if not path.is_file():
        raise ValueError(
            f"config {spec!r} is neither a preset ({', '.join(PRESETS)}) nor a readable file")
    try:
        data = tomllib.loads(path.read_text())
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"cannot read config {spec!r}: {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"invalid TOML in {spec!r}: {exc}") from None
    preset = data.pop("preset", "default")
    if preset not in PRESETS:
        raise ValueError(f"{spec}: unknown preset {preset!r}; expected one of {list(PRESETS)}")
    base = PRESETS[preset]()
    data.setdefault("name", path.stem)
    try:
        return override(base, data), preset
    except ValueError as exc:
        raise ValueError(f"{spec}: {exc}") from None
