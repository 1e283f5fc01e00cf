"""Obstacles as users write them: the ``--obstacle`` flag, TOML ``[[world.obstacles]]``
tables, and the checks an episode's obstacles must pass.

Three shapes (world frame, metres, radians), docs/model.md "Obstacles":

========  ==============================  =========================================
shape     ``--obstacle``                  TOML table
========  ==============================  =========================================
box       ``box:X,Y,YAW,L,W``             ``shape = "box"``, ``x``, ``y``, ``yaw``,
                                          ``length``, ``width``
circle    ``circle:X,Y,R``                ``shape = "circle"``, ``x``, ``y``, ``radius``
polygon   ``polygon:X1,Y1,X2,Y2,X3,Y3...`` ``shape = "polygon"``, ``vertices =
                                          [[x1, y1], [x2, y2], ...]`` (convex, >= 3)
========  ==============================  =========================================

:func:`check_obstacles` rejects an obstacle that overlaps the berth's opening (the
inside of the U and :data:`OPENING_APRON` m in front of its open face) or the start hull.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

from mppidock.config import DockConfig, VesselParams
from mppidock.errors import ParameterError
from mppidock.world.frames import transform_points
from mppidock.world.geometry import Box, Circle, Obstacle, Polygon

SHAPES = ("box", "circle", "polygon")
#: m, the apron in front of the berth's open face that must stay free of obstacles.
OPENING_APRON = 1.0
_FLAG_FORMS = "box:X,Y,YAW,L,W, circle:X,Y,R or polygon:X1,Y1,X2,Y2,X3,Y3,..."
_TABLE_KEYS = {"box": ("x", "y", "yaw", "length", "width"), "circle": ("x", "y", "radius"),
               "polygon": ("vertices",)}


def _numbers(text: str, field: str, raw: str) -> list[float]:
    out = []
    for part in text.split(","):
        try:
            v = float(part)
        except ValueError:
            raise ParameterError(field, f"{{{field}}} expects numbers ({_FLAG_FORMS}), "
                                 "got {got!r}", got=raw) from None
        if not math.isfinite(v):
            raise ParameterError(field, f"{{{field}}} values must be finite numbers, "
                                 "got {got!r}", got=raw)
        out.append(v)
    return out


def _build(shape: str, values, field: str, raw: Any, label: str | None = None) -> Obstacle:
    label = f"{{{field}}}" if label is None else label
    try:
        if shape == "box":
            return Box(*values)
        if shape == "circle":
            return Circle(*values)
        return Polygon(tuple(values))
    except ValueError as exc:
        raise ParameterError(field, f"{label} {shape}: {{why}} (got {{got!r}})",
                             why=str(exc), got=raw) from None


def parse_obstacle(text: str, field: str = "obstacle") -> Obstacle:
    """One obstacle from the flag form ``box:X,Y,YAW,L,W``, ``circle:X,Y,R`` or
    ``polygon:X1,Y1,...`` (raises :class:`ParameterError` on ``field``)."""
    shape, sep, rest = str(text).partition(":")
    shape = shape.strip().lower()
    if not sep or shape not in SHAPES:
        raise ParameterError(field, f"{{{field}}} must be {_FLAG_FORMS}, got {{got!r}}",
                             got=text)
    v = _numbers(rest, field, text)
    want = {"box": 5, "circle": 3}.get(shape)
    if want is not None and len(v) != want:
        raise ParameterError(field, f"{{{field}}} {shape} takes {want} numbers, got "
                             f"{len(v)} in {{got!r}}", got=text)
    if shape == "polygon":
        if len(v) % 2 or len(v) < 6:
            raise ParameterError(field, f"{{{field}}} polygon needs at least 3 vertices X,Y "
                                 f"(an even count >= 6 of numbers), got {len(v)} numbers in "
                                 "{got!r}", got=text)
        v = [(v[i], v[i + 1]) for i in range(0, len(v), 2)]
    return _build(shape, v, field, text)


def obstacle_from_table(table: Mapping[str, Any], where: str = "world.obstacles",
                        field: str = "world") -> Obstacle:
    """One obstacle from a TOML table (``shape`` and the shape's keys, see the module
    docstring); raises :class:`ParameterError` on ``field`` whose message starts with
    ``where`` (the table's TOML key, e.g. ``world.obstacles[2]``)."""
    w = where.replace("{", "{{").replace("}", "}}")
    if not isinstance(table, Mapping):
        raise ParameterError(field, w + " must be a table with shape = \"box\" | \"circle\" "
                             "| \"polygon\", got {got!r}", got=table)
    shape = table.get("shape")
    if shape not in SHAPES:
        raise ParameterError(field, w + ".shape must be \"box\", \"circle\" or "
                             "\"polygon\", got {got!r}", got=shape)
    keys = _TABLE_KEYS[shape]
    extra = sorted(set(table) - set(keys) - {"shape", "name"})
    missing = [k for k in keys if k not in table]
    if extra or missing:
        raise ParameterError(field, w + f" ({shape}) takes keys shape, {', '.join(keys)}, "
                             "optional name; got {got}", got=sorted(table))
    if shape == "polygon":
        verts = table["vertices"]
        ok = isinstance(verts, (list, tuple)) and all(
            isinstance(p, (list, tuple)) and len(p) == 2
            and all(isinstance(c, (int, float)) and not isinstance(c, bool) for c in p)
            for p in verts)
        if not ok:
            raise ParameterError(field, w + ".vertices must be a list of [x, y] number pairs, "
                                 "got {got!r}", got=verts)
        values = [(float(x), float(y)) for x, y in verts]
        if len(values) < 3:
            raise ParameterError(field, w + ".vertices: a polygon needs at least 3 vertices, "
                                 "got {n}", n=len(values))
    else:
        values = []
        for k in keys:
            v = table[k]
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise ParameterError(field, w + f".{k} must be a number, got {{got!r}}", got=v)
            values.append(float(v))
    name = table.get("name")
    ob = _build(shape, values, field, dict(table), label=w)
    if isinstance(name, str) and name:
        import dataclasses

        ob = dataclasses.replace(ob, name=name)
    return ob


def obstacle_to_table(ob: Obstacle) -> dict[str, Any]:
    """The TOML / JSON table of ``ob`` (inverse of :func:`obstacle_from_table`)."""
    if isinstance(ob, Box):
        d = {"shape": "box", "x": ob.x, "y": ob.y, "yaw": ob.yaw, "length": ob.length,
             "width": ob.width}
    elif isinstance(ob, Circle):
        d = {"shape": "circle", "x": ob.x, "y": ob.y, "radius": ob.radius}
    elif isinstance(ob, Polygon):
        d = {"shape": "polygon", "vertices": [[x, y] for x, y in ob.vertices]}
    else:
        raise ValueError(f"not an obstacle: {ob!r}")
    if ob.name not in SHAPES:
        d["name"] = ob.name
    return d


def obstacles_from_tables(tables: Iterable[Mapping[str, Any]], where: str = "world.obstacles",
                          field: str = "world") -> tuple[Obstacle, ...]:
    """Every table of a ``[[world.obstacles]]`` list (``where[i]`` names the bad one)."""
    return tuple(obstacle_from_table(t, f"{where}[{i}]", field) for i, t in enumerate(tables))


def opening_polygon(dock: DockConfig) -> np.ndarray:
    """``(4, 2)`` world corners of the berth's opening: the inside of the U (between the side
    walls' inner faces, up to the back wall's inner face) and :data:`OPENING_APRON` m in
    front of the open face."""
    hd, hw, ht = dock.depth / 2, dock.width / 2, dock.wall_thickness / 2
    x0, x1, y = -hd - OPENING_APRON, hd - ht, hw - ht
    local = np.array([[x1, y], [x0, y], [x0, -y], [x1, -y]])
    return transform_points(local, dock.pose)


def obstacle_clearance(ob: Obstacle, polygon: np.ndarray) -> float:
    """Signed distance [m] between obstacle ``ob`` and a convex CCW ``polygon`` ``(N, 2)``
    (<= 0: they touch or overlap)."""
    from mppidock.world.collision import circle_polygon_distance, polygon_distance

    poly = np.ascontiguousarray(polygon, dtype=np.float64)
    if isinstance(ob, Circle):
        return float(circle_polygon_distance(ob.x, ob.y, ob.radius, poly))
    return float(polygon_distance(np.ascontiguousarray(ob.corners()), poly))


def check_obstacles(obstacles: Iterable[Obstacle], dock: DockConfig, start=None,
                    vessel: VesselParams | None = None, field: str = "obstacles") -> None:
    """Raise :class:`ParameterError` on ``field`` for an obstacle overlapping the berth's
    opening (:func:`opening_polygon`) or, with ``start``, the hull at the start pose."""
    from mppidock.world.collision import hull_polygon

    opening = opening_polygon(dock)
    hull = hull_polygon(start, vessel) if start is not None else None
    for ob in obstacles:
        if obstacle_clearance(ob, opening) <= 0.0:
            raise ParameterError(field, f"{{{field}}} {ob.name} ({describe(ob)}) overlaps the "
                                 f"berth's opening (the inside of the U and {OPENING_APRON:g} "
                                 "m in front of it); expected it clear of the berth")
        if hull is not None and obstacle_clearance(ob, hull) <= 0.0:
            s = [float(v) for v in start]
            raise ParameterError(field, f"{{{field}}} {ob.name} ({describe(ob)}) overlaps the "
                                 f"start pose ({s[0]:g}, {s[1]:g}, {s[2]:g}); expected a "
                                 "start clear of every obstacle")


def describe(ob: Obstacle, precise: bool = False) -> str:
    """An obstacle in its ``--obstacle`` form (``precise``: every digit, so that
    :func:`parse_obstacle` gives the same obstacle back; else short)."""
    f = repr if precise else (lambda v: f"{v:g}")
    if isinstance(ob, Box):
        vals = (ob.x, ob.y, ob.yaw, ob.length, ob.width)
        return "box:" + ",".join(f(float(v)) for v in vals)
    if isinstance(ob, Circle):
        return "circle:" + ",".join(f(float(v)) for v in (ob.x, ob.y, ob.radius))
    return "polygon:" + ",".join(f"{f(float(x))},{f(float(y))}" for x, y in ob.vertices)


__all__ = ["OPENING_APRON", "SHAPES", "check_obstacles", "describe", "obstacle_clearance",
           "obstacle_from_table", "obstacle_to_table", "obstacles_from_tables",
           "opening_polygon", "parse_obstacle"]
