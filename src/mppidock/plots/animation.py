"""The top-view GIF of a saved run: :func:`animate_run`."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from matplotlib.patches import Polygon

from mppidock.plots.common import (
    BLUE,
    GREEN,
    ORANGE,
    PURPLE,
    VERMILLION,
    draw_hull,
    draw_world,
    plt,
)
from mppidock.world.geometry import World

GIF_MIN_FRAME_S = 0.05  # s, shortest frame shown: 20 frames/s (GIF delays are in 10 ms)


def gif_timing(step_s: float, speed: float) -> tuple[int, int, float]:
    """Frames for a GIF at ``speed`` times real time from frames every ``step_s`` [s].

    Returns
    -------
    stride : int
        Use every ``stride``-th frame (so no frame lasts under :data:`GIF_MIN_FRAME_S`).
    duration_ms : int
        Display time of a frame [ms], a multiple of 10 (the GIF format's unit).
    speed : float
        The speed-up the file then plays at (``stride * step_s`` per frame).

    Raises
    ------
    ValueError
        A speed that is not a finite number > 0.
    """
    if isinstance(speed, bool) or not (isinstance(speed, (int, float)) and math.isfinite(speed)
                                       and speed > 0):
        raise ValueError(f"the GIF speed must be a finite number > 0 (times real time), got "
                         f"{speed!r}")
    stride = max(1, math.ceil(GIF_MIN_FRAME_S * speed / step_s - 1e-9))
    duration = max(10, int(round(100.0 * stride * step_s / speed)) * 10)
    return stride, duration, stride * step_s / (duration / 1000.0)


def _frame_rows(run, step_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Log rows ``(n,)`` and scene frames ``(n,)`` (``-1``: none) of the GIF's frames."""
    t = run.log["t"]
    if run.scene is not None and len(run.scene.t):
        rows = np.searchsorted(t, run.scene.t - 1e-9)
        return np.minimum(rows, len(t) - 1), np.arange(len(run.scene.t))
    dt = t[1] - t[0] if len(t) > 1 else step_s
    rows = np.arange(0, len(t), max(1, int(round(step_s / dt))))
    return rows, np.full(len(rows), -1)


def draw_gif_frame(run, row: int, scene_frame: int, ax, speed: float, limits) -> None:
    """One GIF frame on ``ax``: the world, the path so far, the hull, the scan, the best
    rollouts, the estimated berth, a title with the time and the speed-up."""
    log, world = run.log, run.world
    ax.clear()
    draw_world(world, ax, entry=False)
    ax.plot(log["x"][: row + 1], log["y"][: row + 1], color=BLUE, lw=1.0, label="path")
    draw_hull((log["x"][row], log["y"][row], log["psi"][row]), ax, run.config.vessel)
    if scene_frame >= 0:
        pts = run.scene.points[scene_frame]
        if len(pts):
            ax.scatter(pts[:, 0], pts[:, 1], s=1.5, c=VERMILLION, alpha=0.6, zorder=2,
                       label="LiDAR scan")
        first = True
        for r in run.scene.rollouts[scene_frame]:
            if not np.all(np.isnan(r)):
                ax.plot(r[:, 0], r[:, 1], color=GREEN, lw=0.7, alpha=0.6, zorder=1,
                        label="best rollouts" if first else None)
                first = False
    code = int(log["est_status"][row])
    if code > 0:
        est = dataclasses.replace(world.dock, x=float(log["est_x"][row]),
                                  y=float(log["est_y"][row]), yaw=float(log["est_theta"][row]))
        for k, box in enumerate(World(dock=est).walls):
            ax.add_patch(Polygon(box.corners(), closed=True, fc="none",
                                 ec=ORANGE if code == 1 else PURPLE, lw=1.2, ls="--", zorder=6,
                                 label="dock estimate" if k == 0 else None))
    ax.set_aspect("equal")
    ax.set_xlim(*limits[0])
    ax.set_ylim(*limits[1])
    names = {0: "none", 1: "partial", 2: "full"}
    from mppidock.sim.metrics import PHASE_CODE

    phase = log["phase"][row] if "phase" in log else np.nan
    phase_name = {v: k for k, v in PHASE_CODE.items()}.get(phase)
    ax.set_title(f"t = {log['t'][row]:.1f} s   ({speed:.3g}x real time)\n"
                 f"speed {log['speed_mps'][row]:.2f} m/s, dock estimate {names[code]}"
                 + (f", {phase_name}" if phase_name else ""), fontsize=9)
    ax.legend(loc="upper left", bbox_to_anchor=(0.0, -0.08), ncol=3, fontsize=7,
              frameon=False)


def animate_run(run, path, speed: float = 5.0, dpi: int = 80) -> float:
    """Top-view GIF of a saved run at ``speed`` times real time, written atomically.

    Frames are the scene's (every :data:`~mppidock.logs.rundir.SCENE_EVERY_S` of simulated
    time; rows of the log at that step without a scene), thinned by :func:`gif_timing`.
    Returns the speed-up the file plays at (the title of every frame states it).

    Raises
    ------
    ValueError
        A run without logged rows, or a bad speed.
    """
    from PIL import Image

    from mppidock.io import atomic_path
    from mppidock.logs.rundir import SCENE_EVERY_S

    log = run.log
    t = log["t"]
    if len(t) == 0:
        raise ValueError("the episode has no logged steps to animate")
    step = run.scene.every_s if run.scene is not None else SCENE_EVERY_S
    stride, duration, actual = gif_timing(step, speed)
    rows, frames_ = _frame_rows(run, step)
    d = run.world.dock
    pad = 3.0
    limits = ((min(log["x"].min(), d.x) - pad, max(log["x"].max(), d.x) + pad),
              (min(log["y"].min(), d.y) - pad, max(log["y"].max(), d.y) + pad))
    # Axes 4.7 in wide, as tall as the data's aspect needs (2.5 to 6 in), with room for the
    # title above and the legend below.
    ax_h = min(6.0, max(2.5, 4.7 * (limits[1][1] - limits[1][0])
                        / (limits[0][1] - limits[0][0])))
    fig_h = ax_h + 1.5
    fig = plt.figure(figsize=(5.5, fig_h), dpi=dpi)
    ax = fig.add_axes((0.1, 0.9 / fig_h, 0.85, ax_h / fig_h))
    frames = []
    try:
        for row, sf in list(zip(rows, frames_, strict=True))[::stride]:
            draw_gif_frame(run, int(row), int(sf), ax, actual, limits)
            fig.canvas.draw()
            buf = np.asarray(fig.canvas.buffer_rgba())[:, :, :3]
            frames.append(Image.fromarray(buf.copy()))
    finally:
        plt.close(fig)
    with atomic_path(path) as tmp:
        frames[0].save(tmp, format="GIF", save_all=True, append_images=frames[1:],
                       duration=duration, loop=0)
    return actual
