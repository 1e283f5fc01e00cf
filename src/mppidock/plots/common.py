"""Shared pieces of the figures: the palette, the world and hull drawings, the scan figure and
the small helpers the run figures share (see :mod:`mppidock.plots`)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Circle as CirclePatch  # noqa: E402
from matplotlib.patches import Patch, Polygon  # noqa: E402

from mppidock.config import VesselParams  # noqa: E402
from mppidock.sensors.lidar import Scan  # noqa: E402
from mppidock.sim.metrics import STRICT_WINDOW_S  # noqa: E402
from mppidock.world.collision import hull_polygon  # noqa: E402
from mppidock.world.frames import wrap_angle  # noqa: E402
from mppidock.world.geometry import World  # noqa: E402

# Okabe & Ito (2008), "Color Universal Design": distinguishable with every common form of
# colour-vision deficiency.
OKABE_ITO = ("#000000", "#E69F00", "#56B4E9", "#009E73", "#F0E442", "#0072B2", "#D55E00",
             "#CC79A7")
BLACK, ORANGE, SKY, GREEN, YELLOW, BLUE, VERMILLION, PURPLE = OKABE_ITO
THRUST_COLORS = (BLUE, ORANGE, GREEN, PURPLE)
# est_status -> (band colour, alpha, label); full has no band.
STATUS_BANDS = {0: ("0.55", 0.30, "estimate: none"), 1: (YELLOW, 0.35, "estimate: partial")}
FLIP_DEG = 45.0  # deg, a jump of the estimated heading between ticks marked as a flip
PANELS = ("map", "disturbance_arrows", "legend", "speed", "errors", "velocity", "thrust",
          "estimate", "disturbance", "costs")


OBSTACLE_COLOR = "#8c6d4f"  # obstacles besides the berth (moored boats, quays, pilings)


def _phase_mask(log, phase: str) -> np.ndarray:
    """Rows whose ``phase`` column is ``phase`` (all False for an older log without it)."""
    from mppidock.sim.metrics import PHASE_CODE

    col = log.get("phase")
    if col is None:
        return np.zeros(len(log["t"]), dtype=bool)
    return np.asarray(col) == PHASE_CODE[phase]


def _axes(ax, figsize=(7, 6)):
    if ax is None:
        fig, ax = plt.subplots(figsize=figsize)
    else:
        fig = ax.figure
    return fig, ax


def draw_world(world: World, ax, *, entry: bool = True) -> None:
    """Walls (filled boxes), obstacles (boxes, circles, polygons, in brown), dock center and
    entry point."""
    n_walls = len(world.walls)
    for i, box in enumerate(world.boxes):
        fc = "0.35" if i < n_walls else OBSTACLE_COLOR
        ax.add_patch(Polygon(box.corners(), closed=True, fc=fc, ec="0.1", lw=0.8, zorder=3))
    for poly in world.polygons:
        ax.add_patch(Polygon(poly.corners(), closed=True, fc=OBSTACLE_COLOR, ec="0.1", lw=0.8,
                             zorder=3))
    for c in world.circles:
        ax.add_patch(CirclePatch((c.x, c.y), c.radius, fc=OBSTACLE_COLOR, ec="0.1", zorder=3))
    d = world.dock
    ax.plot([d.x], [d.y], "k+", ms=10, zorder=4, label="dock center")
    if entry:
        e = world.entry_point()
        ax.plot([e[0]], [e[1]], "kx", ms=7, zorder=4, label="entry point")


def draw_hull(pose, ax, params: VesselParams | None = None, **kwargs) -> None:
    """Hull footprint at ``pose = (x, y, psi)`` with a bow marker."""
    poly = hull_polygon(pose, params)
    style = {"fc": BLUE, "ec": BLACK, "alpha": 0.6, "lw": 0.8, "zorder": 5}
    style.update(kwargs)
    ax.add_patch(Polygon(poly, closed=True, **style))
    bow = 0.5 * (poly[0] + poly[3])
    ax.plot([pose[0], bow[0]], [pose[1], bow[1]], color=style["ec"], lw=1.0, zorder=6)


def plot_scan(world: World, scan: Scan, ax=None, params: VesselParams | None = None):
    """World, vessel footprint at the scan pose and the LiDAR returns (world frame)."""
    fig, ax = _axes(ax)
    draw_world(world, ax)
    pts = scan.points_world()
    ax.scatter(pts[:, 0], pts[:, 1], s=2, c=VERMILLION, zorder=2,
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


# --- what the run figure derives from the log -------------------------------------------

def spans(t: np.ndarray, mask: np.ndarray) -> list[tuple[float, float]]:
    """``[(t0, t1), ...]``: the time intervals over which ``mask`` ``(n,)`` holds, each
    running from its first row to the row after its last (or the last row)."""
    mask = np.asarray(mask, bool)
    out = []
    i, n = 0, len(mask)
    while i < n:
        if mask[i]:
            j = i
            while j + 1 < n and mask[j + 1]:
                j += 1
            out.append((float(t[i]), float(t[min(j + 1, n - 1)])))
            i = j + 1
        else:
            i += 1
    return out


def heading_flips(t: np.ndarray, theta: np.ndarray, threshold_deg: float = FLIP_DEG):
    """Times [s] ``(m,)`` and jumps [deg] ``(m,)`` where the estimated heading ``theta``
    ``(n,)`` [rad] changed by more than ``threshold_deg`` from the previous row that had an
    estimate (NaN rows, no estimate, are skipped)."""
    t, theta = np.asarray(t, float), np.asarray(theta, float)
    ok = np.flatnonzero(np.isfinite(theta))
    if len(ok) < 2:
        return np.zeros(0), np.zeros(0)
    jump = np.degrees(wrap_angle(np.diff(theta[ok])))
    big = np.abs(jump) > threshold_deg
    return t[ok[1:][big]], jump[big]


def hold_windows(metrics: dict, hold_s: float):
    """``(hold, strict)``: the successful hold ``(t0, t1)`` [s] and its last
    :data:`~mppidock.sim.metrics.STRICT_WINDOW_S` (the strict criteria's window), or
    ``(None, None)`` when the episode did not dock."""
    t0 = metrics.get("docked_at_s")
    if t0 is None:
        return None, None
    t1 = float(t0) + hold_s
    return (float(t0), t1), (t1 - STRICT_WINDOW_S, t1)


def estimate_errors(log: dict, dock) -> tuple[np.ndarray, np.ndarray]:
    """Dock estimate against the true dock: center distance [m] and signed heading error
    [deg] ``(n,)`` each (NaN without an estimate)."""
    pos = np.hypot(log["est_x"] - dock[0], log["est_y"] - dock[1])
    return pos, np.degrees(wrap_angle(log["est_theta"] - dock[2]))


def speed_limit(log: dict, config) -> np.ndarray:
    """The speed limit the controller's cost applied at each row [m/s] ``(n,)``: from the
    distance to the dock it steered to (the estimate; NaN without one)."""
    from mppidock.control.terms import speed_limit_at

    d = np.hypot(log["x"] - log["est_x"], log["y"] - log["est_y"])
    return speed_limit_at(d, config.cost, config.dock)


# --- the run figure ---------------------------------------------------------------------

def _legend_above(ax, handles=None, ncol=4) -> None:
    if handles is None:
        handles, labels = ax.get_legend_handles_labels()
    else:
        labels = [h.get_label() for h in handles]
    if handles:
        ax.legend(handles, labels, loc="lower left", bbox_to_anchor=(0.0, 1.0), ncol=ncol,
                  fontsize=6.5, frameon=False, borderaxespad=0.1, handlelength=1.6,
                  columnspacing=1.0)


def _shade_windows(ax, hold, strict) -> None:
    if hold is not None:
        ax.axvspan(*hold, fc="none", ec=GREEN, hatch="///", lw=0.0, zorder=0)
        ax.axvspan(*strict, fc=GREEN, alpha=0.25, lw=0.0, zorder=0)


def _window_keys(hold) -> list:
    """Legend entries of the hold and strict windows (for the shared legend)."""
    if hold is None:
        return []
    return [Patch(fc="none", ec=GREEN, hatch="///",
                  label=f"hold window, time panels ({hold[0]:.1f}-{hold[1]:.1f} s)"),
            Patch(fc=GREEN, alpha=0.25,
                  label=f"strict window, its last {STRICT_WINDOW_S:g} s")]


