"""Figures. Every function takes its data and ``ax=None``, returns the figure, never shows."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Circle as CirclePatch  # noqa: E402
from matplotlib.patches import Polygon  # noqa: E402

from mppidock.config import VesselParams  # noqa: E402
from mppidock.sensors.lidar import Scan  # noqa: E402
from mppidock.world.collision import hull_polygon  # noqa: E402
from mppidock.world.geometry import World  # noqa: E402


def _axes(ax, figsize=(7, 6)):
    if ax is None:
        fig, ax = plt.subplots(figsize=figsize)
    else:
        fig = ax.figure
    return fig, ax


def draw_world(world: World, ax, *, entry: bool = True) -> None:
    """Walls (filled boxes), circles, dock center and entry point."""
    for box in world.boxes:
        ax.add_patch(Polygon(box.corners(), closed=True, fc="0.35", ec="0.1", lw=0.8, zorder=3))
    for c in world.circles:
        ax.add_patch(CirclePatch((c.x, c.y), c.radius, fc="0.35", ec="0.1", zorder=3))
    d = world.dock
    ax.plot([d.x], [d.y], "k+", ms=10, zorder=4, label="dock center")
    if entry:
        e = world.entry_point()
        ax.plot([e[0]], [e[1]], "kx", ms=7, zorder=4, label="entry point")


def draw_hull(pose, ax, params: VesselParams | None = None, **kwargs) -> None:
    """Hull footprint at ``pose = (x, y, psi)`` with a bow marker."""
    poly = hull_polygon(pose, params)
    style = {"fc": "tab:blue", "ec": "navy", "alpha": 0.6, "lw": 0.8, "zorder": 5}
    style.update(kwargs)
    ax.add_patch(Polygon(poly, closed=True, **style))
    bow = 0.5 * (poly[0] + poly[3])
    ax.plot([pose[0], bow[0]], [pose[1], bow[1]], color=style["ec"], lw=1.0, zorder=6)


def plot_scan(world: World, scan: Scan, ax=None, params: VesselParams | None = None):
    """World, vessel footprint at the scan pose and the LiDAR returns (world frame)."""
    fig, ax = _axes(ax)
    draw_world(world, ax)
    pts = scan.points_world()
    ax.scatter(pts[:, 0], pts[:, 1], s=2, c="tab:red", zorder=2,
               label=f"LiDAR returns ({len(pts)} of {len(scan.ranges)})")
    draw_hull(scan.pose, ax, params)
    ax.set_aspect("equal")
    span = np.vstack([pts, scan.pose[None, :2], world.dock.pose[None, :2]]) if len(pts) else \
        np.vstack([scan.pose[None, :2], world.dock.pose[None, :2]])
    lo, hi = span.min(axis=0) - 3.0, span.max(axis=0) + 3.0
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"LiDAR scan from ({scan.pose[0]:.1f}, {scan.pose[1]:.1f}, "
                 f"{scan.pose[2]:.2f} rad), t = {scan.stamp:.1f} s")
    ax.legend(loc="best", fontsize=8)
    ax.grid(alpha=0.3)
    return fig
