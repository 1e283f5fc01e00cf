"""Configurations as plain dicts and TOML: :func:`to_dict`, :func:`override`, :func:`to_toml`.

Part of :mod:`mppidock.config` (import from there)."""

from __future__ import annotations

import dataclasses
import math
from typing import Any


def _fields_to_dict(obj: Any) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            out[f.name] = _fields_to_dict(value)
        elif isinstance(value, tuple):
            out[f.name] = list(value)
        else:
            out[f.name] = value
    return out


def to_dict(obj: Any) -> dict[str, Any]:
    """Nested plain dict of a (nested) configuration dataclass."""
    return _fields_to_dict(obj)


def override(obj: Any, values: dict[str, Any], where: str = "") -> Any:
    """Return a copy of dataclass ``obj`` with ``values`` applied (nested dicts recurse).

    Raises
    ------
    ValueError
        On an unknown key (named with its dotted path) or a value of the wrong kind.
    """
    names = {f.name: f for f in dataclasses.fields(obj)}
    changes: dict[str, Any] = {}
    for key, value in values.items():
        path = f"{where}.{key}" if where else key
        if key not in names:
            raise ValueError(
                f"unknown configuration key {path!r}; expected one of {sorted(names)}"
            )
        current = getattr(obj, key)
        if dataclasses.is_dataclass(current):
            if not isinstance(value, dict):
                raise ValueError(f"{path} must be a table, got {value!r}")
            changes[key] = override(current, value, path)
        elif isinstance(current, bool):
            if not isinstance(value, bool):
                raise ValueError(f"{path} must be true or false, got {value!r}")
            changes[key] = value
        elif isinstance(current, int) and not isinstance(current, bool):
            if isinstance(value, bool) or not isinstance(value, int):
                raise ValueError(f"{path} must be an integer, got {value!r}")
            changes[key] = value
        elif isinstance(current, float):
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"{path} must be a number, got {value!r}")
            changes[key] = float(value)
        elif isinstance(current, str):
            if not isinstance(value, str):
                raise ValueError(f"{path} must be a string, got {value!r}")
            changes[key] = value
        elif isinstance(current, tuple):
            if not isinstance(value, (list, tuple)):
                raise ValueError(f"{path} must be a list, got {value!r}")
            changes[key] = tuple(value)
        else:
            changes[key] = value
    try:
        return dataclasses.replace(obj, **changes)
    except ValueError as exc:
        raise ValueError(f"{where + ': ' if where else ''}{exc}") from None


def to_toml(values: dict[str, Any]) -> str:
    """Render a nested dict of scalars / lists as TOML (tables for nested dicts)."""

    def scalar(v: Any) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, (int, float)):
            if isinstance(v, float) and not math.isfinite(v):
                return "inf" if v > 0 else ("-inf" if v < 0 else "nan")
            return repr(v)
        if isinstance(v, str):
            return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(scalar(x) for x in v) + "]"
        raise TypeError(f"cannot render {v!r} as TOML")

    lines: list[str] = []

    def tables(v: Any) -> bool:  # a non-empty list of tables: [[array of tables]]
        return isinstance(v, (list, tuple)) and bool(v) and all(isinstance(x, dict) for x in v)

    def table(prefix: str, d: dict[str, Any]) -> None:
        plain = {k: v for k, v in d.items() if not isinstance(v, dict) and not tables(v)}
        nested = {k: v for k, v in d.items() if isinstance(v, dict)}
        arrays = {k: v for k, v in d.items() if tables(v)}
        if prefix and plain:
            lines.append(f"[{prefix}]")
        for k, v in plain.items():
            lines.append(f"{k} = {scalar(v)}")
        if plain:
            lines.append("")
        for k, items in arrays.items():
            for item in items:
                lines.append(f"[[{prefix}.{k}]]" if prefix else f"[[{k}]]")
                for ik, iv in item.items():
                    lines.append(f"{ik} = {scalar(iv)}")
                lines.append("")
        for k, v in nested.items():
            table(f"{prefix}.{k}" if prefix else k, v)

    table("", values)
    return "\n".join(lines).rstrip() + "\n"
