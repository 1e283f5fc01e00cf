"""ROS 2-typed MCAP recording of an episode (reading it back: :mod:`mppidock.logs.mcap_read`).

:class:`McapRecorder` is an observer of :class:`~mppidock.sim.loop.DockingLoop`: after the
loop's reset it takes the world, the disturbance and the configuration
(:meth:`McapRecorder.begin`), then turns every tick into ROS 2 messages (CDR-encoded through
``mcap-ros2-support``, no ROS installation needed). The topics, their types, rates and
frames are listed in ``docs/outputs.md`` ("The MCAP recording"): frames follow REP 103 / REP
105 (``map`` is the world frame, ENU, z up; ``base_link`` is the hull, x forward, y to port,
z up). Log time and header stamps are the simulation time (nanoseconds from 0).

The file is written to a temporary name beside the target and renamed onto it by
:meth:`McapRecorder.finish` (after the run's ``trajectory.csv``, ``metrics.json`` and
``scene.npz`` are attached, so that ``mppidock replay run.mcap`` redraws the run's figures);
:meth:`McapRecorder.abort` removes it.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
import tempfile
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from mppidock.logs import ros_msgs as R
from mppidock.vessel.model import THRUSTER_NAMES

MAP, BASE_LINK, LIDAR, DOCK, DOCK_ESTIMATE = "map", "base_link", "lidar", "dock", \
    "dock_estimate"
# Float64MultiArray dim[0].label: the data's order, f0..f3 by name (docs/model.md)
THRUSTER_LABEL = ",".join(THRUSTER_NAMES)
RECORDED_ROLLOUTS = 5  # best rollouts published (at each new scan, 5 Hz)
ROLLOUT_POSE_STRIDE = 2  # every 2nd pose of a rollout (0.2 s apart), and its last
CURRENT_ARROW_M_PER_MPS = 10.0  # m of arrow per m/s of current
FORCE_ARROW_M_PER_N = 0.5  # m of arrow per N of wind force / observed force

# topic -> message type (package/Type); docs/outputs.md describes each, in this order.
TOPICS: dict[str, str] = {
    "/tf_static": "tf2_msgs/TFMessage",
    "/tf": "tf2_msgs/TFMessage",
    "/scan": "sensor_msgs/LaserScan",
    "/odom": "nav_msgs/Odometry",
    "/dock/estimate": "geometry_msgs/PoseStamped",
    "/dock/status": "std_msgs/UInt8",
    "/dock/stale": "std_msgs/Bool",
    "/cmd/wrench": "geometry_msgs/WrenchStamped",
    "/cmd/thrusters": "std_msgs/Float64MultiArray",
    "/disturbance/observed": "geometry_msgs/WrenchStamped",
    "/markers/world": "visualization_msgs/MarkerArray",
    "/markers/rollouts": "visualization_msgs/MarkerArray",
    "/markers/disturbance": "visualization_msgs/MarkerArray",
}

# Okabe & Ito's colour-blind-safe palette (RGBA, 0-1).
_GREY = {"r": 0.45, "g": 0.45, "b": 0.45, "a": 1.0}
_GREEN = {"r": 0.0, "g": 0.62, "b": 0.45, "a": 0.8}
_SKY = {"r": 0.34, "g": 0.71, "b": 0.91, "a": 1.0}
_ORANGE = {"r": 0.9, "g": 0.62, "b": 0.0, "a": 1.0}
_PURPLE = {"r": 0.8, "g": 0.47, "b": 0.65, "a": 1.0}
_YELLOW = {"r": 0.94, "g": 0.89, "b": 0.26, "a": 0.6}


def _ns(t: float) -> int:
    return int(round(float(t) * 1e9))


def _stamp(ns: int) -> dict:
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def _header(ns: int, frame: str) -> dict:
    return {"stamp": _stamp(ns), "frame_id": frame}


def _quat(yaw: float) -> dict:
    return {"x": 0.0, "y": 0.0, "z": math.sin(yaw / 2), "w": math.cos(yaw / 2)}


def _pose(x: float, y: float, yaw: float, z: float = 0.0) -> dict:
    return {"position": {"x": float(x), "y": float(y), "z": float(z)},
            "orientation": _quat(float(yaw))}


def _transform(ns: int, parent: str, child: str, x: float, y: float, yaw: float,
               z: float = 0.0) -> dict:
    return {"header": _header(ns, parent), "child_frame_id": child,
            "transform": {"translation": {"x": float(x), "y": float(y), "z": float(z)},
                          "rotation": _quat(float(yaw))}}


def _marker(ns: int, namespace: str, mid: int, mtype: int, pose: dict, scale, color: dict,
            points=()) -> dict:
    return {"header": _header(ns, MAP), "ns": namespace, "id": mid, "type": mtype,
            "action": R.MARKER_ADD, "pose": pose,
            "scale": {"x": float(scale[0]), "y": float(scale[1]), "z": float(scale[2])},
            "color": color, "frame_locked": False,
            "points": [{"x": float(p[0]), "y": float(p[1]), "z": 0.0} for p in points]}


def _arrow(ns: int, mid: int, x: float, y: float, direction: float, length: float,
           color: dict) -> dict:
    return _marker(ns, "disturbance", mid, R.MARKER_ARROW, _pose(x, y, direction, 0.5),
                   (length, 0.08, 0.16), color)


class McapRecorder:
    """Record an episode as a ROS 2-typed MCAP file.

    Parameters
    ----------
    path : str or Path
        The ``.mcap`` file to write (its folder is created).
    rollouts : int
        Best rollouts published at each tick with a new scan and a new solve (the
        controller must keep them: ``DockingLoop(rollouts_kept=...)``; none are published
        when it keeps none).

    Raises
    ------
    ValueError
        A path not ending in ``.mcap``, or a negative rollout count.
    """

    def __init__(self, path, *, rollouts: int = RECORDED_ROLLOUTS) -> None:
        self.path = Path(path)
        if self.path.suffix.lower() != ".mcap":
            raise ValueError(f"a recording must end in .mcap, got {str(self.path)!r}")
        if isinstance(rollouts, bool) or not isinstance(rollouts, int) or rollouts < 0:
            raise ValueError(f"rollouts must be an integer >= 0, got {rollouts!r}")
        self.rollouts = rollouts
        self.counts: dict[str, int] = {}
        self._writer = None
        self._file = None
        self._tmp: str | None = None
        self._done = False

    # --- life cycle ---------------------------------------------------------------------

    def begin(self, loop) -> None:
        """Open the temporary file and write what is known at reset: metadata, static
        transforms, the world markers. ``loop`` is a reset :class:`DockingLoop`."""
        from mcap.writer import CompressionType
        from mcap_ros2.writer import Writer

        from mppidock import __version__
        from mppidock.config import to_dict
        from mppidock.vessel.model import thrust_matrix

        if self._writer is not None:
            raise RuntimeError("this McapRecorder has already begun")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd, self._tmp = tempfile.mkstemp(prefix=f".{self.path.name}.", suffix=".mcap",
                                         dir=self.path.parent)
        self._file = os.fdopen(fd, "wb")
        self._writer = Writer(self._file, compression=CompressionType.ZSTD)
        self._schemas = {msg: self._writer.register_msgdef(R.schema_name(msg),
                                                           R.schema_text(msg))
                         for msg in sorted(set(TOPICS.values()))}
        spec, cfg, sim = loop.spec, loop.config, loop.sim
        self._world = sim.world
        self._B = thrust_matrix(cfg.vessel)
        self._dist = sim.disturbance
        self._last_scan = None
        self._last_mppi = None
        self._ticks = 0
        self._t_end = 0
        self._writer.add_metadata("mppidock", {
            "version": __version__, "scenario": spec.scenario, "seed": str(spec.seed),
            "start": json.dumps(list(spec.start)), "dock": json.dumps(list(spec.dock)),
            "backend": spec.backend, "oracle_dock": json.dumps(spec.oracle_dock),
            "config_name": cfg.name,
            "current": json.dumps([self._dist.current_speed, self._dist.current_dir]),
            "wind": json.dumps([self._dist.wind_force, self._dist.wind_dir]),
            "config": json.dumps(to_dict(cfg)),
        })
        d = loop.dock_pose
        self._write("/tf_static", 0, {"transforms": [
            _transform(0, MAP, DOCK, d[0], d[1], d[2]),
            _transform(0, BASE_LINK, LIDAR, 0.0, 0.0, 0.0, cfg.lidar.mount_height)]})
        self._write("/markers/world", 0, {"markers": self._world_markers(0)})

    def __call__(self, tick) -> None:
        """Publish one tick (the loop calls it after logging the tick's row)."""
        ns = _ns(tick.t)
        self._ticks += 1
        self._t_end = ns
        x, y, psi, u, v, r = (float(a) for a in tick.state)
        est = tick.estimate
        tfs = [_transform(ns, MAP, BASE_LINK, x, y, psi)]
        seen = est.status != "none"
        if seen:
            tfs.append(_transform(ns, MAP, DOCK_ESTIMATE, est.center[0], est.center[1],
                                  est.theta))
        self._write("/tf", ns, {"transforms": tfs})
        new_scan = tick.scan is not None and tick.scan is not self._last_scan
        if new_scan:
            self._last_scan = tick.scan
            self._write_scan(tick.scan)
        self._write_odom(ns, tick.state)
        if seen:
            self._write("/dock/estimate", ns, {"header": _header(ns, MAP),
                                               "pose": _pose(est.center[0], est.center[1],
                                                             est.theta)})
        from mppidock.sim.metrics import STATUS_CODE

        self._write("/dock/status", ns, {"data": STATUS_CODE[est.status]})
        self._write("/dock/stale", ns, {"data": bool(est.stale)})
        f = np.asarray(tick.thrust, dtype=float)
        tau = self._B @ f
        self._write("/cmd/wrench", ns, {"header": _header(ns, BASE_LINK), "wrench": {
            "force": {"x": float(tau[0]), "y": float(tau[1]), "z": 0.0},
            "torque": {"x": 0.0, "y": 0.0, "z": float(tau[2])}}})
        self._write("/cmd/thrusters", ns, {
            "layout": {"dim": [{"label": THRUSTER_LABEL, "size": 4, "stride": 4}],
                       "data_offset": 0},
            "data": [float(a) for a in f]})
        mppi = tick.mppi
        observed = None
        if mppi is not None:
            from mppidock.vessel.model import W_FX, W_FY, W_N

            observed = mppi.disturbance[[W_FX, W_FY, W_N]]
            self._write("/disturbance/observed", ns, {"header": _header(ns, MAP), "wrench": {
                "force": {"x": float(observed[0]), "y": float(observed[1]), "z": 0.0},
                "torque": {"x": 0.0, "y": 0.0, "z": float(observed[2])}}})
            # With each new scan (5 Hz), when the controller solved at this tick: the
            # encoder is pure Python, and rollouts at 10 Hz cost more than all else.
            if (new_scan and mppi is not self._last_mppi and mppi.rollouts is not None
                    and self.rollouts):
                self._write_rollouts(ns, mppi.rollouts[: self.rollouts])
        self._last_mppi = mppi
        self._write("/markers/disturbance", ns,
                    {"markers": self._disturbance_markers(ns, x, y, observed)})

    def end(self, loop) -> None:
        """After the episode: publish the state of a row the observers did not see (the
        collision row) as ``/odom`` and ``/tf``."""
        log = loop.log()
        for k in range(self._ticks, len(log["t"])):
            ns = _ns(log["t"][k])
            self._t_end = ns
            state = [log[c][k] for c in ("x", "y", "psi", "u", "v", "r")]
            self._write("/tf", ns, {"transforms": [
                _transform(ns, MAP, BASE_LINK, state[0], state[1], state[2])]})
            self._write_odom(ns, state)

    def finish(self, attachments: Mapping[str, bytes] | None = None) -> Path:
        """Attach ``attachments`` (file name -> bytes), close, rename onto :attr:`path`."""
        if self._writer is None or self._done:
            raise RuntimeError("finish() needs a recorder that has begun and not finished")
        media = {".csv": "text/csv", ".json": "application/json"}
        for name, data in (attachments or {}).items():
            self._writer.add_attachment(create_time=0, log_time=self._t_end, name=name,
                                        media_type=media.get(Path(name).suffix,
                                                             "application/octet-stream"),
                                        data=bytes(data))
        try:
            self._writer.finish()
            self._file.close()
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(self._tmp, 0o666 & ~umask)  # mkstemp made it 0600
            os.replace(self._tmp, self.path)
        except BaseException:
            self.abort()
            raise
        self._done = True
        self._tmp = None
        return self.path

    def abort(self) -> None:
        """Close and delete the temporary file (nothing is written at :attr:`path`)."""
        self._done = True
        if self._file is not None and not self._file.closed:
            self._file.close()
        if self._tmp is not None:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(self._tmp)
            self._tmp = None

    def __enter__(self) -> McapRecorder:
        return self

    def __exit__(self, *exc) -> None:
        if not self._done:
            self.abort()

    # --- messages -----------------------------------------------------------------------

    def _write(self, topic: str, ns: int, msg: dict) -> None:
        self._writer.write_message(topic, self._schemas[TOPICS[topic]], msg, log_time=ns,
                                   publish_time=ns, sequence=self.counts.get(topic, 0))
        self.counts[topic] = self.counts.get(topic, 0) + 1

    def _write_scan(self, scan) -> None:
        ns = _ns(scan.stamp)
        a = np.asarray(scan.angles, dtype=float)
        inc = float(a[1] - a[0]) if len(a) > 1 else 0.0
        ranges = np.asarray(scan.ranges, dtype=np.float32)
        self._write("/scan", ns, {
            "header": _header(ns, LIDAR), "angle_min": float(a[0]),
            "angle_max": float(a[-1]), "angle_increment": inc, "time_increment": 0.0,
            "scan_time": 0.0, "range_min": 0.0, "range_max": float(scan.max_range),
            "ranges": ranges.tolist(), "intensities": []})

    def _write_odom(self, ns: int, state) -> None:
        x, y, psi, u, v, r = (float(a) for a in state)
        self._write("/odom", ns, {
            "header": _header(ns, MAP), "child_frame_id": BASE_LINK,
            "pose": {"pose": _pose(x, y, psi), "covariance": [0.0] * 36},
            "twist": {"twist": {"linear": {"x": u, "y": v, "z": 0.0},
                                "angular": {"x": 0.0, "y": 0.0, "z": r}},
                      "covariance": [0.0] * 36}})

    def _write_rollouts(self, ns: int, rollouts: np.ndarray) -> None:
        n = len(rollouts)
        steps = rollouts.shape[1]
        keep = np.unique(np.r_[np.arange(0, steps, ROLLOUT_POSE_STRIDE), steps - 1])
        markers = [{"header": _header(ns, MAP), "ns": "rollouts", "id": 0,
                    "action": R.MARKER_DELETEALL}]
        for i, ro in enumerate(rollouts):
            color = dict(_GREEN, a=float(0.9 - 0.6 * i / max(1, n - 1)))
            markers.append(_marker(ns, "rollouts", i, R.MARKER_LINE_STRIP,
                                   _pose(0.0, 0.0, 0.0), (0.03, 0.0, 0.0), color,
                                   points=ro[keep, :2]))
        self._write("/markers/rollouts", ns, {"markers": markers})

    def _world_markers(self, ns: int) -> list[dict]:
        markers = []
        for i, box in enumerate(self._world.boxes):
            markers.append(_marker(ns, "walls" if i < 3 else "obstacles", i, R.MARKER_CUBE,
                                   _pose(box.x, box.y, box.yaw, 0.5),
                                   (box.length, box.width, 1.0), _GREY))
        for i, c in enumerate(self._world.circles):
            markers.append(_marker(ns, "obstacles", 100 + i, R.MARKER_CYLINDER,
                                   _pose(c.x, c.y, 0.0, 0.5), (2 * c.radius, 2 * c.radius, 1.0),
                                   _GREY))
        for i, poly in enumerate(self._world.polygons):
            outline = np.vstack([poly.corners(), poly.corners()[:1]])
            markers.append(_marker(ns, "obstacles", 200 + i, R.MARKER_LINE_STRIP,
                                   _pose(0.0, 0.0, 0.0), (0.05, 0.0, 0.0), _GREY,
                                   points=outline))
        d = self._world.dock
        ang = np.linspace(0.0, 2 * math.pi, 73)
        ring = np.column_stack([d.x + d.safety_zone * np.cos(ang),
                                d.y + d.safety_zone * np.sin(ang)])
        markers.append(_marker(ns, "safety_zone", 0, R.MARKER_LINE_STRIP, _pose(0.0, 0.0, 0.0),
                               (0.03, 0.0, 0.0), _YELLOW, points=ring))
        return markers

    def _disturbance_markers(self, ns: int, x: float, y: float, observed) -> list[dict]:
        dist = self._dist
        markers = [
            _arrow(ns, 0, x, y, dist.current_dir,
                   CURRENT_ARROW_M_PER_MPS * dist.current_speed, _SKY),
            _arrow(ns, 1, x, y, dist.wind_dir, FORCE_ARROW_M_PER_N * dist.wind_force, _ORANGE),
        ]
        if observed is not None:
            f = float(np.hypot(observed[0], observed[1]))
            markers.append(_arrow(ns, 2, x, y, float(np.arctan2(observed[1], observed[0])),
                                  FORCE_ARROW_M_PER_N * f, _PURPLE))
        return markers


def recording_name(spec) -> str:
    """``<config>_<scenario>_seed<seed>.mcap``: a campaign episode's recording (unique within
    a campaign: the seed depends on family and index; odd characters become ``_``)."""
    config = re.sub(r"[^A-Za-z0-9_.-]", "_", spec.config.name) or "config"
    return f"{config}_{spec.scenario}_seed{spec.seed}.mcap"


class RecordedEpisode:
    """An episode function for campaigns that records each episode (``mppidock eval
    --record``): :func:`~mppidock.sim.episode.run_episode` with a :class:`McapRecorder`
    writing ``folder/`` :func:`recording_name`, the episode's ``trajectory.csv``,
    ``metrics.json`` and ``scene.npz`` attached. Picklable, for worker processes.

    Parameters
    ----------
    folder : str or Path
        Where the recordings go (created).
    """

    def __init__(self, folder) -> None:
        self.folder = str(folder)

    def __call__(self, spec):
        from mppidock.logs.rundir import csv_bytes, metrics_bytes
        from mppidock.sim.episode import run_episode

        with McapRecorder(Path(self.folder) / recording_name(spec)) as rec:
            result = run_episode(spec, keep_rollouts=True, record=rec)
            files = {"trajectory.csv": csv_bytes(result.log),
                     "metrics.json": metrics_bytes(result.metrics)}
            if result.scene is not None:
                files["scene.npz"] = result.scene.to_bytes()
            rec.finish(files)
        return result
