"""The dock database: the berths a vessel may be sent to, read from a TOML file.

A file holds one ``[[docks]]`` table per berth (docs/procedure.md, "Dock database")::

    [[docks]]
    id = "A"
    pose = [10.0, -5.0, 0.0]     # world x [m], y [m], yaw [rad] of the berth center
    width = 4.0                  # m, between the side-wall center lines
    depth = 4.0                  # m, open face to back-wall center line
    staging_distance = 6.0       # m, optional: staging pose this far out along the axis

It is checked as a configuration is (:mod:`mppidock.config`): an unknown key, a missing or
repeated id, a pose or dimension out of bounds, two berths too close together are bad input
(:class:`~mppidock.errors.ParameterError` on the parameter ``docks``, exit code 2 on the
command line), before any work starts. Whether a well-formed berth can be docked by the
vessel at hand is the procedure's question (error 902, :mod:`mppidock.procedure.codes`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mppidock.config import DockConfig, u_circumradius
from mppidock.errors import ParameterError

KEYS = ("id", "pose", "width", "depth", "staging_distance")
# m, the staging pose's default distance beyond the open face (4 hull lengths of the
# default 1 m vessel: room to stop and turn in front of the berth; mppidock's choice).
STAGING_BEYOND_FACE_M = 4.0
MAX_DIMENSION_M = 100.0  # m, bound of a berth's width, depth and staging distance
# m, least free water between two berths' circumcircles (the 1 m apron
# mppidock.world.obstacles keeps free in front of a berth, and as much again).
BERTH_SEPARATION_M = 2.0


@dataclass(frozen=True)
class Berth:
    """One entry of the dock database (world frame, metres and radians)."""

    id: str
    x: float
    y: float
    yaw: float
    width: float = DockConfig.width
    depth: float = DockConfig.depth
    staging_distance: float | None = None

    @property
    def pose(self) -> np.ndarray:
        """``(3,)`` world pose of the berth center ``(x, y, yaw)``."""
        return np.array([self.x, self.y, self.yaw])

    @property
    def staging(self) -> float:
        """[m] distance of the staging pose from the berth center (``staging_distance``, or
        :data:`STAGING_BEYOND_FACE_M` beyond the open face)."""
        if self.staging_distance is not None:
            return float(self.staging_distance)
        return self.depth / 2 + STAGING_BEYOND_FACE_M

    def staging_pose(self) -> np.ndarray:
        """``(3,)`` world staging pose: on the berth axis, :attr:`staging` m out from the
        center through the open face, heading into the berth (the berth's yaw)."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        d = self.staging
        return np.array([self.x - d * c, self.y - d * s, self.yaw])

    def dock_config(self, base: DockConfig) -> DockConfig:
        """``base`` (wall thickness, entry offset, safety zone) at this berth's pose and with
        its width and depth."""
        return dataclasses.replace(base, x=self.x, y=self.y, yaw=self.yaw, width=self.width,
                                   depth=self.depth)

    def to_dict(self) -> dict:
        d = {"id": self.id, "pose": [self.x, self.y, self.yaw], "width": self.width,
             "depth": self.depth}
        if self.staging_distance is not None:
            d["staging_distance"] = self.staging_distance
        return d


@dataclass(frozen=True)
class DockDatabase:
    """The berths of a dock database, in file order."""

    berths: tuple[Berth, ...]
    source: str = ""

    @property
    def ids(self) -> tuple[str, ...]:
        return tuple(b.id for b in self.berths)

    def get(self, dock_id: str) -> Berth | None:
        """The berth ``dock_id``, or ``None`` when the database has none of that id."""
        for b in self.berths:
            if b.id == dock_id:
                return b
        return None

    def others(self, dock_id: str | None) -> tuple[Berth, ...]:
        """Every berth but ``dock_id``."""
        return tuple(b for b in self.berths if b.id != dock_id)

    def wall_obstacles(self, base: DockConfig, except_id: str | None = None) -> tuple:
        """The wall boxes (:func:`~mppidock.world.geometry.dock_walls`) of every berth but
        ``except_id``: the other berths of a world whose berth is ``except_id``."""
        from mppidock.world.geometry import Box, dock_walls

        boxes = []
        for b in self.others(except_id):
            for w in dock_walls(b.dock_config(base)):
                boxes.append(Box(w.x, w.y, w.yaw, w.length, w.width,
                                 f"berth {b.id} {w.name}"))
        return tuple(boxes)

    def to_dict(self) -> dict:
        return {"docks": [b.to_dict() for b in self.berths]}


def _bad(where: str, message: str, **values) -> ParameterError:
    where = where.replace("{", "{{").replace("}", "}}")  # a file or id is text, not a field
    return ParameterError("docks", "{docks} " + where + ": " + message, **values)


def _number(value, where: str, key: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not math.isfinite(float(value)):
        raise _bad(where, f"{key} must be a finite number, got {{got!r}}", got=value)
    return float(value)


def parse_docks(data, source: str = "docks", base: DockConfig | None = None) -> DockDatabase:
    """A :class:`DockDatabase` from the parsed TOML ``data`` (``{"docks": [table, ...]}``);
    ``source`` names the file in messages; ``base`` supplies the wall thickness the
    dimensions are checked against (default :class:`~mppidock.config.DockConfig`).

    Raises
    ------
    ParameterError
        On the parameter ``docks``, naming the file, the entry and the key.
    """
    from mppidock import bounds

    base = base or DockConfig()
    if not isinstance(data, dict):
        raise _bad(source, "expected a table with [[docks]] entries")
    extra = sorted(set(data) - {"docks"})
    if extra:
        raise _bad(source, "unknown key {key!r}; expected only [[docks]] tables",
                   key=extra[0])
    tables = data.get("docks")
    if not isinstance(tables, list) or not tables:
        raise _bad(source, "expected at least one [[docks]] table (id, pose, width, depth)")
    berths: list[Berth] = []
    for i, t in enumerate(tables):
        where = f"{source} [[docks]] #{i + 1}"
        if not isinstance(t, dict):
            raise _bad(where, "expected a table, got {got!r}", got=t)
        unknown = sorted(set(t) - set(KEYS))
        if unknown:
            raise _bad(where, "unknown key {key!r}; expected {keys}", key=unknown[0],
                       keys=", ".join(KEYS))
        for key in ("id", "pose"):
            if key not in t:
                raise _bad(where, f"missing {key}; expected {', '.join(KEYS[:4])}")
        dock_id = t["id"]
        if not isinstance(dock_id, str) or not dock_id.strip():
            raise _bad(where, "id must be a non-empty string, got {got!r}", got=dock_id)
        where = f"{source} dock {dock_id!r}"
        if any(b.id == dock_id for b in berths):
            raise _bad(where, "id appears twice; expected each id once")
        try:
            x, y, yaw = bounds.check_pose("pose", t["pose"], "pose")
        except ParameterError as exc:
            raise _bad(where, "{why}", why=exc.worded({"pose": "pose"})) from None
        dims = {}
        for key in ("width", "depth", "staging_distance"):
            if key in t:
                v = _number(t[key], where, key)
                if not 0 < v <= MAX_DIMENSION_M:
                    raise _bad(where, f"{key} must be in (0, {MAX_DIMENSION_M:g}] m, got "
                               "{got!r}", got=t[key])
                dims[key] = v
        berth = Berth(dock_id, x, y, yaw, **dims)
        if berth.width <= 2 * base.wall_thickness:
            raise _bad(where, "width {got:g} m leaves no room between the walls (wall "
                       "thickness {t:g} m)", got=berth.width, t=base.wall_thickness)
        if berth.staging <= berth.depth / 2:
            raise _bad(where, "staging_distance {got:g} m must be beyond the open face "
                       "(more than depth / 2 = {half:g} m)", got=berth.staging,
                       half=berth.depth / 2)
        berths.append(berth)
    _check_separation(berths, source, base)
    return DockDatabase(tuple(berths), source)


def berth_radius(b: Berth, base: DockConfig) -> float:
    """[m] the circumradius of berth ``b``'s walls about its center."""
    return u_circumradius(b.width, b.depth, base.wall_thickness)


def _check_separation(berths, source: str, base: DockConfig) -> None:
    for i, a in enumerate(berths):
        for b in berths[i + 1:]:
            gap = math.hypot(a.x - b.x, a.y - b.y) - berth_radius(a, base) \
                - berth_radius(b, base)
            if gap < BERTH_SEPARATION_M:
                raise _bad(f"{source} docks {a.id!r} and {b.id!r}",
                           "are {gap:.2f} m apart (between their circumcircles); expected "
                           "at least {sep:g} m of water between two berths", gap=gap,
                           sep=BERTH_SEPARATION_M)
        for b in berths:
            if b is a:
                continue
            sx, sy, _ = a.staging_pose()
            if math.hypot(sx - b.x, sy - b.y) < berth_radius(b, base) + 1.0:
                raise _bad(f"{source} dock {a.id!r}", "staging pose ({sx:.2f}, {sy:.2f}) "
                           "lies within 1 m of berth {other!r}; expected it in open water",
                           sx=sx, sy=sy, other=b.id)


def load_docks(path, base: DockConfig | None = None) -> DockDatabase:
    """Read and check a dock database TOML file (see the module docstring).

    Raises
    ------
    ParameterError
        On ``docks``: the file is missing or unreadable, not TOML, or a bad entry.
    """
    return parse_docks(read_toml_file(path, _bad), str(path), base)


def read_toml_file(path, bad) -> dict:
    """The TOML table of the file ``path``; ``bad(where, template, **values)`` builds the
    ``ParameterError`` for a missing or unreadable file or invalid TOML (the dock database
    and the mission file word it for their own field)."""
    import tomllib

    p = Path(path)
    if not p.is_file():
        raise bad(repr(str(path)), "is not a readable file")
    try:
        return tomllib.loads(p.read_text())
    except (OSError, UnicodeDecodeError) as exc:
        raise bad(repr(str(path)), "cannot be read: {why}", why=str(exc)) from None
    except tomllib.TOMLDecodeError as exc:
        raise bad(repr(str(path)), "is not valid TOML: {why}", why=str(exc)) from None


__all__ = ["Berth", "DockDatabase", "load_docks", "parse_docks", "berth_radius"]
