"""A finished run as files: ``trajectory.csv``, ``metrics.json``, ``scene.npz``, and back.

``mppidock run`` writes its results with :func:`write_run` and draws its figures from what
:func:`read_run` reads back, the same way ``mppidock replay`` does: a figure depends only on
the saved files (the CSV's 6 significant digits included), never on in-memory state.

:class:`Scene` holds what the 10 Hz log does not: the LiDAR returns and the best MPPI
rollouts every :data:`SCENE_EVERY_S` of simulated time (for the GIF and the figure's
snapshots), collected by :class:`SceneRecorder`, an observer of the docking loop.
"""

from __future__ import annotations

import dataclasses
import io
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mppidock.config import Config, override, to_dict
from mppidock.sim.metrics import LOG_COLUMNS

SCENE_EVERY_S = 0.5  # s of simulated time between scene frames (the GIF's frame step)
SCENE_ROLLOUTS = 10  # best rollouts kept per scene frame
# At most this many frames are kept (~28 kB each in a berth: a scan's returns and the
# rollouts): past it every other frame is dropped and the frame step doubles, so a long
# episode's scene stays within ~9 MB (320 frames = 160 s at SCENE_EVERY_S: a default 150 s
# episode keeps every frame).
SCENE_MAX_FRAMES = 320
RUN_FILES = ("trajectory.csv", "metrics.json", "scene.npz")


@dataclass
class Scene:
    """LiDAR returns and best rollouts at a few instants of an episode.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Frame times [s].
    points : list of ndarray, each (m_i, 2)
        World-frame returns of the latest scan at each frame [m].
    rollouts : ndarray, shape (n, k, T + 1, 3)
        The latest solve's ``k`` lowest-cost rollout poses ``(x, y, psi)`` at each frame,
        lowest cost first; NaN where there was no solve (or fewer rollouts).
    last_points : ndarray, shape (m, 2)
        World-frame returns of the last scan of the episode [m].
    every_s : float
        Frame step [s].
    """

    t: np.ndarray
    points: list[np.ndarray]
    rollouts: np.ndarray
    last_points: np.ndarray
    every_s: float = SCENE_EVERY_S

    def to_bytes(self) -> bytes:
        """The ``scene.npz`` file (float32 coordinates, compressed)."""
        offsets = np.cumsum([0] + [len(p) for p in self.points]).astype(np.int64)
        pts = (np.vstack(self.points) if self.points else np.zeros((0, 2))).astype(np.float32)
        buf = io.BytesIO()
        np.savez_compressed(buf, t=np.asarray(self.t, float), every_s=np.float64(self.every_s),
                            points=pts.reshape(-1, 2), point_offsets=offsets,
                            rollouts=np.asarray(self.rollouts, np.float32),
                            last_points=np.asarray(self.last_points, np.float32).reshape(-1, 2))
        return buf.getvalue()

    @classmethod
    def from_bytes(cls, data: bytes) -> Scene:
        """Read a ``scene.npz`` file's bytes.

        Raises
        ------
        ValueError
            When the bytes are not a scene file.
        """
        try:
            with np.load(io.BytesIO(data), allow_pickle=False) as z:
                off, pts = z["point_offsets"], z["points"]
                points = [pts[a:b] for a, b in zip(off[:-1], off[1:], strict=True)]
                return cls(t=z["t"], points=points,
                           rollouts=z["rollouts"], last_points=z["last_points"],
                           every_s=float(z["every_s"]))
        except (OSError, KeyError, ValueError) as exc:
            raise ValueError(f"not a scene.npz file: {exc}") from None


class SceneRecorder:
    """Observer of :class:`~mppidock.sim.loop.DockingLoop` collecting a :class:`Scene`.

    Parameters
    ----------
    every_s : float
        Frame step [s]: a frame at the first tick at or after each multiple of it.
    rollouts : int
        Rollouts kept per frame (the controller must keep at least as many; fewer are
        padded with NaN).
    max_frames : int
        Frames kept at most: one more drops every other frame and doubles :attr:`every_s`
        (memory stays bounded however long the episode; the frames stay evenly spaced).
    """

    def __init__(self, every_s: float = SCENE_EVERY_S, rollouts: int = SCENE_ROLLOUTS,
                 max_frames: int = SCENE_MAX_FRAMES) -> None:
        if not (np.isfinite(every_s) and every_s > 0):
            raise ValueError(f"every_s must be a finite number > 0 [s], got {every_s!r}")
        self.every_s = float(every_s)
        self.k = int(rollouts)
        self._next = 0.0
        self._t: list[float] = []
        self._points: list[np.ndarray] = []
        self._rollouts: list[np.ndarray | None] = []
        self._horizon = 0
        if isinstance(max_frames, bool) or not isinstance(max_frames, int) or max_frames < 2:
            raise ValueError(f"max_frames must be an integer >= 2, got {max_frames!r}")
        self.max_frames = max_frames

    def __call__(self, tick) -> None:
        if tick.t + 1e-9 < self._next:
            return
        # The next multiple of every_s after this tick.
        self._next += self.every_s * (np.floor((tick.t + 1e-9 - self._next) / self.every_s) + 1)
        self._t.append(tick.t)
        self._points.append(tick.scan.points_world().astype(np.float32) if tick.scan is not None
                            else np.zeros((0, 2), np.float32))
        ro = tick.mppi.rollouts if tick.mppi is not None else None
        if ro is not None:
            ro = np.asarray(ro[: self.k], np.float32)
            self._horizon = ro.shape[1]
        self._rollouts.append(ro)
        if len(self._t) > self.max_frames:
            self._t, self._points = self._t[::2], self._points[::2]
            self._rollouts = self._rollouts[::2]
            self.every_s *= 2
            self._next = self._t[-1] + self.every_s

    def scene(self, last_scan=None) -> Scene:
        """The frames so far; ``last_scan`` (a Scan) gives ``last_points``."""
        n, steps = len(self._t), max(1, self._horizon)
        ro = np.full((n, self.k, steps, 3), np.nan, np.float32)
        for i, r in enumerate(self._rollouts):
            if r is not None and r.shape[1] == steps:
                ro[i, : len(r)] = r
        last = last_scan.points_world() if last_scan is not None else np.zeros((0, 2))
        return Scene(t=np.array(self._t, float), points=list(self._points), rollouts=ro,
                     last_points=np.asarray(last, np.float32), every_s=self.every_s)


@dataclass
class RunData:
    """A finished run as its saved files give it.

    Attributes
    ----------
    log : dict of str to ndarray (n,)
        Every column of :data:`~mppidock.sim.metrics.LOG_COLUMNS` (a column missing from an
        older file is NaN).
    metrics : dict
        ``metrics.json``.
    config : Config
        The effective configuration (from ``metrics.json``'s provenance, else the MCAP's
        metadata, else the default).
    scene : Scene or None
        ``scene.npz`` when there is one.
    source : str
        Where it was read from.
    """

    log: dict[str, np.ndarray]
    metrics: dict
    config: Config
    scene: Scene | None = None
    source: str = ""

    @property
    def dock(self) -> np.ndarray:
        """``(3,)`` the true world dock pose ``(x, y, yaw)`` of the run."""
        d = self.metrics.get("dock")
        return np.asarray(d if d is not None else self.config.dock.pose, dtype=float)

    @property
    def world(self):
        """The run's :class:`~mppidock.world.geometry.World`: the berth at :attr:`dock` and
        the obstacles ``metrics.json`` lists (else the configuration's)."""
        from mppidock.world.geometry import World
        from mppidock.world.obstacles import obstacles_from_tables

        d = self.dock
        tables = self.metrics.get("obstacles")
        obstacles = (obstacles_from_tables(tables, "metrics.json obstacles") if tables
                     is not None else self.config.world.shapes())
        return World(dock=dataclasses.replace(self.config.dock, x=float(d[0]), y=float(d[1]),
                                              yaw=float(d[2])), obstacles=obstacles)


def log_table(log: dict[str, np.ndarray]) -> np.ndarray:
    """``(n, len(LOG_COLUMNS))`` the log's columns side by side."""
    if len(log["t"]) == 0:
        return np.zeros((0, len(LOG_COLUMNS)))
    return np.column_stack([log[c] for c in LOG_COLUMNS])


def csv_bytes(log: dict[str, np.ndarray]) -> bytes:
    """``trajectory.csv``: a header line, 6 significant digits, ``nan`` where none."""
    buf = io.BytesIO()
    np.savetxt(buf, log_table(log), delimiter=",", header=",".join(LOG_COLUMNS), comments="",
               fmt="%.6g")
    return buf.getvalue()


def parse_csv(data: bytes | str, where: str = "trajectory.csv") -> dict[str, np.ndarray]:
    """The log of a ``trajectory.csv``: every :data:`LOG_COLUMNS` column (NaN for a column the
    file lacks, such as those added after it was written).

    Raises
    ------
    ValueError
        An empty file, a header without ``t``, or rows that are not numbers.
    """
    text = data.decode() if isinstance(data, bytes) else data
    # the header line only: the rows are parsed in place (no list of lines, no joined copy:
    # a long run's log would cost several times its size)
    first = text.split("\n", 1)[0].rstrip("\r")
    if not first or "t" not in first.split(","):
        raise ValueError(f"{where}: expected a header line starting with t, x, y, ...")
    header = first.split(",")
    try:
        table = np.loadtxt(io.StringIO(text), delimiter=",", ndmin=2, skiprows=1)
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from None
    table = table.reshape(-1, len(header))
    n = table.shape[0]
    return {c: table[:, header.index(c)] if c in header else np.full(n, np.nan)
            for c in LOG_COLUMNS}


def metrics_bytes(metrics: dict) -> bytes:
    """``metrics.json`` (indented, non-finite numbers as null)."""
    from mppidock.io import json_text

    return json_text(metrics).encode()


def config_from_tree(tree: dict | None) -> Config:
    """The :class:`Config` of a configuration tree as ``metrics.json``'s provenance stores it
    (``None`` values, non-finite numbers written as null, keep the default)."""

    def clean(d):
        return {k: clean(v) if isinstance(v, dict) else v for k, v in d.items()
                if v is not None}

    return override(Config(), clean(tree)) if tree else Config()


def config_tree(config: Config) -> dict:
    """The configuration tree stored in provenance (``mppidock config``'s fields)."""
    return to_dict(config)


def write_run(out: Path, log: dict[str, np.ndarray], metrics: dict,
              scene: Scene | None) -> dict[str, bytes]:
    """Write ``trajectory.csv``, ``metrics.json`` and (with a scene) ``scene.npz`` into
    ``out``, each atomically; return ``{file name: bytes written}``."""
    from mppidock.io import atomic_path

    files = {"trajectory.csv": csv_bytes(log)}
    if scene is not None:
        files["scene.npz"] = scene.to_bytes()
    files["metrics.json"] = metrics_bytes(metrics)
    out.mkdir(parents=True, exist_ok=True)
    for name, data in files.items():
        with atomic_path(out / name) as tmp:
            tmp.write_bytes(data)
    return files


def run_from_files(files: dict[str, bytes], source: str,
                   config_tree_fallback: dict | None = None) -> RunData:
    """A :class:`RunData` from the bytes of a run's files (``trajectory.csv`` and
    ``metrics.json`` required, ``scene.npz`` optional)."""
    for name in ("trajectory.csv", "metrics.json"):
        if name not in files:
            raise ValueError(f"{source}: no {name}")
    try:
        metrics = json.loads(files["metrics.json"])
    except ValueError as exc:
        raise ValueError(f"{source}: metrics.json is not JSON: {exc}") from None
    tree = (metrics.get("provenance") or {}).get("config") or config_tree_fallback
    scene = Scene.from_bytes(files["scene.npz"]) if "scene.npz" in files else None
    return RunData(log=parse_csv(files["trajectory.csv"], f"{source}: trajectory.csv"),
                   metrics=metrics, config=config_from_tree(tree), scene=scene, source=source)


def read_run(path) -> RunData:
    """A saved run: a run directory (``trajectory.csv`` + ``metrics.json`` [+ ``scene.npz``])
    or an MCAP file written by ``--record`` (its attachments).

    Raises
    ------
    ValueError
        A path that is neither, or files that do not parse.
    """
    path = Path(path)
    if path.is_file() and path.suffix.lower() == ".mcap":
        from mppidock.logs.mcap_read import read_attachments, read_metadata

        meta = read_metadata(path).get("mppidock", {})
        tree = json.loads(meta["config"]) if "config" in meta else None
        return run_from_files(read_attachments(path), str(path), tree)
    if not path.is_dir():
        raise ValueError(f"{str(path)!r} is neither a run directory nor an .mcap file")
    files = {n: (path / n).read_bytes() for n in RUN_FILES if (path / n).is_file()}
    return run_from_files(files, str(path))
