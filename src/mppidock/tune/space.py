"""The search space of ``mppidock tune``: a TOML file, read and checked before any trial.

Format (docs/scaling.md)::

    base = "paper"                  # preset or configuration TOML the trials start from
                                    # (default "default"; a relative path is read beside
                                    # this file)
    [campaign]                      # each trial's campaign: CampaignParams fields
    scenarios = ["front", "side", "behind"]
    episodes = 2                    # per family
    seed = 100                      # the same starts for every trial

    [space.cost.w_dock_goal]        # a float field: low / high, optional log or step
    low = 0.1
    high = 20.0
    log = true

    [space.mppi.samples]            # an integer field: integer low / high, optional step
    low = 200
    high = 1000
    step = 100

    [space.cost.speed_penalty]      # any field: a list of choices
    choices = ["paper", "excess"]

Only ``CostConfig`` (``cost``) and ``MPPIConfig`` (``mppi``) fields can be searched. Every
bound and choice is applied to the base configuration alone and must give a valid one;
errors are :class:`~mppidock.errors.ParameterError` (field ``space``) naming the file, the
key, the bad value and what was expected (``mppidock tune`` exits 2, nothing written).
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mppidock.config import PRESETS, Config, load_config_and_preset, override
from mppidock.errors import ParameterError
from mppidock.evaluation.params import CampaignParams

SECTIONS = ("cost", "mppi")  # Config fields whose own fields may be searched
TOP_KEYS = ("base", "campaign", "space")
SPEC_KEYS = ("low", "high", "log", "step", "choices")


def _bad(where: str, message: str, **values) -> ParameterError:
    return ParameterError("space", "{where}: " + message, where=where, **values)


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


@dataclass(frozen=True)
class Param:
    """One searched field: ``name`` is ``"cost.w_dock_goal"``; ``kind`` ``float``, ``int``
    or ``categorical``."""

    name: str
    kind: str
    low: float | int | None = None
    high: float | int | None = None
    log: bool = False
    step: float | int | None = None
    choices: tuple = ()

    @property
    def section(self) -> str:
        return self.name.split(".", 1)[0]

    @property
    def field(self) -> str:
        return self.name.split(".", 1)[1]

    def suggest(self, trial) -> Any:
        """The value of this parameter in Optuna ``trial`` (drawn, or the stored one)."""
        if self.kind == "categorical":
            return trial.suggest_categorical(self.name, list(self.choices))
        if self.kind == "int":
            return trial.suggest_int(self.name, int(self.low), int(self.high),
                                     step=int(self.step or 1), log=self.log)
        return trial.suggest_float(self.name, float(self.low), float(self.high),
                                   step=self.step, log=self.log)

    def contains(self, value: Any) -> bool:
        """Whether ``value`` lies in this parameter's range (or is one of its choices)."""
        if self.kind == "categorical":
            return value in self.choices
        return _is_number(value) and self.low <= value <= self.high

    def to_dict(self) -> dict[str, Any]:
        if self.kind == "categorical":
            return {"choices": list(self.choices)}
        out: dict[str, Any] = {"low": self.low, "high": self.high}
        if self.log:
            out["log"] = True
        if self.step is not None:
            out["step"] = self.step
        return out


@dataclass(frozen=True)
class SearchSpace:
    """A parsed, checked search space.

    Attributes
    ----------
    base : str
        Preset name or absolute path of the configuration TOML the trials start from.
    base_config : Config
    base_preset : str
        The preset under ``base`` (a TOML file's ``preset`` key).
    campaign : CampaignParams
        Each trial's campaign (the same starts for every trial).
    params : tuple of Param
    source : str
        The file it was read from (for messages).
    """

    base: str
    base_config: Config
    base_preset: str
    campaign: CampaignParams
    params: tuple[Param, ...]
    source: str = "<space>"

    def config_for(self, values: Mapping[str, Any], name: str) -> Config:
        """The base configuration with ``values`` (``{"cost.w_dock_goal": 2.0, ...}``)
        applied and named ``name`` (``ValueError`` when the combination is invalid)."""
        return override(self.base_config, {**nested(values), "name": name})

    def base_values(self) -> dict[str, Any] | None:
        """The base configuration's value of every parameter, or ``None`` when one of them
        lies outside its range (then the base cannot be a trial)."""
        out = {}
        for p in self.params:
            value = getattr(getattr(self.base_config, p.section), p.field)
            if not p.contains(value):
                return None
            out[p.name] = value
        return out

    def to_dict(self) -> dict[str, Any]:
        """What ``study.json`` records (``--resume`` reads it back with :func:`parse_space`)."""
        space: dict[str, dict] = {}
        for p in self.params:
            space.setdefault(p.section, {})[p.field] = p.to_dict()
        return {"base": self.base, "campaign": self.campaign.to_dict(), "space": space}


def nested(values: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    """``{"cost.w": 1}`` -> ``{"cost": {"w": 1}}``."""
    out: dict[str, dict[str, Any]] = {}
    for name, value in values.items():
        section, field = name.split(".", 1)
        out.setdefault(section, {})[field] = value
    return out


def load_space(path: str) -> SearchSpace:
    """Read and check the search-space TOML at ``path``."""
    p = Path(path)
    if not p.is_file():
        raise ParameterError("space", "{space} {where} is not a readable file", where=path)
    try:
        data = tomllib.loads(p.read_text())
    except (OSError, UnicodeDecodeError) as exc:
        raise _bad(path, "cannot read it ({why})", why=str(exc)) from None
    except tomllib.TOMLDecodeError as exc:
        raise _bad(path, "invalid TOML ({why})", why=str(exc)) from None
    return parse_space(data, path, p.resolve().parent)


def parse_space(data: Mapping[str, Any], source: str = "<space>",
                folder: Path | None = None) -> SearchSpace:
    """Check the search-space ``data`` (a parsed TOML document); see the module docstring."""
    unknown = [k for k in data if k not in TOP_KEYS]
    if unknown:
        raise _bad(source, "unknown key {key!r}; expected any of {names}", key=unknown[0],
                   names=", ".join(TOP_KEYS))
    base = data.get("base", "default")
    if not isinstance(base, str) or not base:
        raise _bad(source, "base must be a preset ({names}) or a configuration TOML path, "
                   "got {got!r}", names=", ".join(PRESETS), got=base)
    if base not in PRESETS:
        bp = Path(base)
        if not bp.is_absolute() and folder is not None:
            bp = folder / bp
        base = str(bp.resolve())
    try:
        base_config, base_preset = load_config_and_preset(base)
    except ValueError as exc:
        raise _bad(source, "base: {why}", why=str(exc)) from None
    campaign = _campaign(data.get("campaign", {}), source)
    space = data.get("space")
    if not isinstance(space, Mapping) or not space:
        raise _bad(source, "needs a [space.cost.<field>] or [space.mppi.<field>] table "
                   "naming at least one field to search")
    params: list[Param] = []
    for section, fields in space.items():
        if section not in SECTIONS:
            raise _bad(source, "space.{section}: only {names} fields can be searched",
                       section=section, names=", ".join(SECTIONS))
        if not isinstance(fields, Mapping) or not fields:
            raise _bad(source, "space.{section} must be a table of fields, got {got!r}",
                       section=section, got=fields)
        obj = getattr(base_config, section)
        known = {f.name: f for f in dataclasses.fields(obj)}
        for field, spec in fields.items():
            key = f"space.{section}.{field}"
            if field not in known:
                raise _bad(source, "{key}: {section} has no field {fname!r}; expected one "
                           "of {names}", key=key, section=section, fname=field,
                           names=", ".join(sorted(known)))
            params.append(_param(source, key, f"{section}.{field}",
                                 getattr(obj, field), spec, base_config))
    return SearchSpace(base, base_config, base_preset, campaign, tuple(params), source)


def _campaign(table: Any, source: str) -> CampaignParams:
    if not isinstance(table, Mapping):
        raise _bad(source, "campaign must be a table, got {got!r}", got=table)
    names = set(CampaignParams.__dataclass_fields__)
    for key in table:
        if key not in names:
            raise _bad(source, "campaign.{key}: unknown campaign parameter; expected any "
                       "of {names}", key=key, names=", ".join(sorted(names)))
    values = dict(table)
    if "episodes" not in values:
        values["episodes"] = 2  # a small campaign per trial
    try:
        return CampaignParams.from_dict(values)
    except ParameterError as exc:
        raise _bad(source, "campaign.{fname}: {why}", fname=exc.field,
                   why=exc.worded({f: f"campaign.{f}" for f in names})) from None
    except (TypeError, ValueError) as exc:
        raise _bad(source, "campaign: {why}", why=str(exc)) from None


def _param(source: str, key: str, name: str, current: Any, spec: Any,
           base: Config) -> Param:
    if not isinstance(spec, Mapping):
        raise _bad(source, "{key} must be a table with low and high (or choices), got "
                   "{got!r}", key=key, got=spec)
    unknown = [k for k in spec if k not in SPEC_KEYS]
    if unknown:
        raise _bad(source, "{key}.{bad}: unknown key; expected any of {names}", key=key,
                   bad=unknown[0], names=", ".join(SPEC_KEYS))
    if isinstance(current, tuple) or dataclasses.is_dataclass(current):
        raise _bad(source, "{key} is not a scalar field and cannot be searched", key=key)
    if "choices" in spec:
        if set(spec) - {"choices"}:
            raise _bad(source, "{key}: choices excludes low, high, log and step", key=key)
        choices = spec["choices"]
        if not isinstance(choices, list) or not choices:
            raise _bad(source, "{key}.choices must be a non-empty list, got {got!r}",
                       key=key, got=choices)
        if len(set(map(repr, choices))) != len(choices):
            raise _bad(source, "{key}.choices has a repeated value: {got!r}", key=key,
                       got=choices)
        param = Param(name, "categorical", choices=tuple(choices))
        for i, value in enumerate(choices):
            _try(source, f"{key}.choices[{i}]", name, value, base)
        return param
    if isinstance(current, (bool, str)):
        raise _bad(source, "{key} is a {kind} field: give choices = [...]", key=key,
                   kind="boolean" if isinstance(current, bool) else "string")
    for end in ("low", "high"):
        if end not in spec:
            raise _bad(source, "{key} needs {end} (or choices)", key=key, end=end)
    low, high = spec["low"], spec["high"]
    log = spec.get("log", False)
    step = spec.get("step")
    if not isinstance(log, bool):
        raise _bad(source, "{key}.log must be true or false, got {got!r}", key=key, got=log)
    is_int = isinstance(current, int)
    for end, value in (("low", low), ("high", high)):
        if is_int and (isinstance(value, bool) or not isinstance(value, int)):
            raise _bad(source, "{key}.{end} must be an integer ({name} is one), got {got!r}",
                       key=key, end=end, name=name, got=value)
        if not _is_number(value):
            raise _bad(source, "{key}.{end} must be a finite number, got {got!r}", key=key,
                       end=end, got=value)
    if not low < high:
        raise _bad(source, "{key}: low must be below high, got low = {low!r}, high = "
                   "{high!r}", key=key, low=low, high=high)
    if log and low <= 0:
        raise _bad(source, "{key}.low must be > 0 with log = true, got {got!r}", key=key,
                   got=low)
    if step is not None:
        if log:
            raise _bad(source, "{key}: step excludes log = true", key=key)
        ok = (isinstance(step, int) and not isinstance(step, bool) and step >= 1) if is_int \
            else (_is_number(step) and step > 0)
        if not ok or step > high - low:
            raise _bad(source, "{key}.step must be {what} no larger than high - low, got "
                       "{got!r}", key=key, got=step,
                       what="an integer >= 1" if is_int else "a number > 0")
    for end, value in (("low", low), ("high", high)):
        _try(source, f"{key}.{end}", name, value, base)
    if is_int:
        return Param(name, "int", int(low), int(high), log, int(step) if step else None)
    return Param(name, "float", float(low), float(high), log,
                 float(step) if step is not None else None)


def _try(source: str, key: str, name: str, value: Any, base: Config) -> None:
    """The base configuration with only ``name = value`` must be valid."""
    try:
        override(base, nested({name: value}))
    except ValueError as exc:
        raise _bad(source, "{key} = {got!r} gives no valid configuration ({why})", key=key,
                   got=value, why=str(exc)) from None


__all__ = ["Param", "SearchSpace", "load_space", "nested", "parse_space"]
