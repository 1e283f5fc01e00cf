"""The run figure, ``trajectory.png``: :func:`plot_trajectory` and its panels."""

from __future__ import annotations

import math

import numpy as np
from matplotlib.patches import Circle as CirclePatch
from matplotlib.ticker import FuncFormatter

from mppidock.plots.common import (
    BLACK,
    BLUE,
    FLIP_DEG,
    GREEN,
    OKABE_ITO,
    ORANGE,
    PURPLE,
    SKY,
    STATUS_BANDS,
    THRUST_COLORS,
    VERMILLION,
    _legend_above,
    _phase_mask,
    _shade_windows,
    _window_keys,
    draw_hull,
    draw_world,
    estimate_errors,
    heading_flips,
    hold_windows,
    plt,
    spans,
    speed_limit,
)
from mppidock.sim.metrics import DOCK_POS_M
from mppidock.vessel.model import THRUSTER_NAMES


def _map_panel(ax, run, log, params) -> None:
    world, m = run.world, run.metrics
    draw_world(world, ax)
    d = world.dock
    ax.add_patch(CirclePatch((d.x, d.y), d.safety_zone, fc="none", ec=SKY, ls="--", lw=0.9,
                             zorder=2, label=f"safety zone ({d.safety_zone:g} m)"))
    scene = run.scene
    if scene is not None:
        pts = scene.last_points
        if len(pts):
            ax.scatter(pts[:, 0], pts[:, 1], s=1.5, c=VERMILLION, alpha=0.5, zorder=2,
                       label="LiDAR (last scan)")
        first = True
        for i in _snapshot_frames(scene):
            for r in scene.rollouts[i]:
                if np.all(np.isnan(r)):
                    continue
                ax.plot(r[:, 0], r[:, 1], color=GREEN, lw=0.6, alpha=0.45, zorder=1,
                        label=f"best {scene.rollouts.shape[1]} MPPI rollouts" if first else None)
                first = False
    x, y, psi, t = log["x"], log["y"], log["psi"], log["t"]
    ax.plot(x, y, color=BLUE, lw=1.4, zorder=4, label="path")
    searching = _phase_mask(log, "search")
    if searching.any():
        ax.plot(np.where(searching, x, np.nan), np.where(searching, y, np.nan), color=PURPLE,
                lw=2.2, zorder=4, label="path while searching (no dock estimate)")
    step = max(1, int(round(5.0 / max(t[1] - t[0], 1e-9)))) if len(t) > 1 else 1
    for i in range(0, len(t), step):
        draw_hull((x[i], y[i], psi[i]), ax, params, alpha=0.2, zorder=4)
    if len(t):
        draw_hull((x[-1], y[-1], psi[-1]), ax, params, fc=ORANGE, ec=BLACK, alpha=0.85)
        ax.plot([x[0]], [y[0]], "o", color=BLUE, ms=5, label="start")
    status = log["est_status"]
    every = max(1, int(round(1.0 / max(t[1] - t[0], 1e-9)))) if len(t) > 1 else 1
    for code, color, name in ((1, ORANGE, "partial"), (2, BLUE, "full")):
        sel = np.flatnonzero(status == code)
        sel = sel[sel % every == 0]
        if len(sel):
            ax.scatter(log["est_x"][sel], log["est_y"][sel], s=9, marker="D", fc="none",
                       ec=color, lw=0.7, zorder=6, label=f"dock estimate ({name}), 1 s")
    ft, _ = heading_flips(t, log["est_theta"])
    for k, tf in enumerate(ft):
        i = int(np.searchsorted(t, tf))
        ax.annotate("", xy=(log["est_x"][i] + 1.2 * math.cos(log["est_theta"][i]),
                            log["est_y"][i] + 1.2 * math.sin(log["est_theta"][i])),
                    xytext=(log["est_x"][i], log["est_y"][i]), zorder=7,
                    arrowprops={"arrowstyle": "->", "color": VERMILLION, "lw": 1.2})
        if k == 0:
            ax.plot([], [], color=VERMILLION, lw=1.2,
                    label="estimated heading after a flip")
    ax.set_aspect("equal")
    xlim, ylim = _map_limits(log, world)
    ax.set_xlim(*xlim)
    ax.set_ylim(*ylim)
    ax.set_xlabel("x [m] (world, ENU)")
    ax.set_ylabel("y [m]")
    ax.grid(alpha=0.3)
    title = (f"{m.get('scenario', '')} seed {m.get('seed', '')}, config "
             f"{m.get('config_name', run.config.name)}: {m['outcome']}"
             + (f" at {m['docked_at_s']:.1f} s" if m.get("docked_at_s") is not None else ""))
    if m.get("position_error_m") is not None:
        title += (f"\nfinal pos err {m['position_error_m']:.3f} m, heading err "
                  f"{m['heading_error_deg']:.2f} deg, path efficiency "
                  f"{m['path_efficiency'] if m.get('path_efficiency') is not None else 0:.2f}")
    ax.set_title(title, fontsize=10)


def _map_limits(log, world, pad: float = 3.5, reach: float = 8.0):
    """``((x0, x1), (y0, y1))``: the path and the dock center with ``pad`` [m] around, grown
    to show the obstacles' outline points (box and polygon corners, circle centers) within
    ``reach`` [m] of that box (a long quay is cut, not followed)."""
    d = world.dock
    allx = np.concatenate([log["x"], [d.x]])
    ally = np.concatenate([log["y"], [d.y]])
    lo = np.array([allx.min() - pad, ally.min() - pad])
    hi = np.array([allx.max() + pad, ally.max() + pad])
    pts = [b.corners() for b in world.boxes[len(world.walls):]]
    pts += [p.corners() for p in world.polygons]
    pts += [np.array([[c.x - c.radius, c.y - c.radius], [c.x + c.radius, c.y + c.radius]])
            for c in world.circles]
    if pts:
        pts = np.vstack(pts)
        near = np.all((pts >= lo - reach) & (pts <= hi + reach), axis=1)
        if near.any():
            lo = np.minimum(lo, pts[near].min(axis=0) - 1.0)
            hi = np.maximum(hi, pts[near].max(axis=0) + 1.0)
    return ((lo[0], hi[0]), (lo[1], hi[1]))


def _snapshot_frames(scene, every_s: float = 15.0, count: int = 4) -> list[int]:
    """Scene frames for the map's rollouts: the first frame with rollouts at or after every
    ``every_s``, then ``count`` of those evenly spread."""
    picks, next_t = [], 0.0
    for i, t in enumerate(scene.t):
        if t + 1e-9 >= next_t and not np.all(np.isnan(scene.rollouts[i])):
            picks.append(i)
            next_t = t + every_s
    if len(picks) > count:
        picks = [picks[j] for j in np.linspace(0, len(picks) - 1, count).astype(int)]
    return picks


def _arrow_panel(ax, run, log) -> None:
    m = run.metrics
    cur = m.get("current") or [0.0, 0.0]
    wind = m.get("wind") or [0.0, 0.0]
    fx, fy = log["dist_est_fx"], log["dist_est_fy"]
    ok = np.flatnonzero(np.isfinite(fx))
    obs = (float(fx[ok[-1]]), float(fy[ok[-1]])) if len(ok) else (0.0, 0.0)
    items = [(cur[0], cur[1], SKY, f"current {cur[0]:.2g} m/s (true)"),
             (wind[0], wind[1], ORANGE, f"wind {wind[0]:.2g} N (true)"),
             (math.hypot(*obs), math.atan2(obs[1], obs[0]), PURPLE,
              f"observed force {math.hypot(*obs):.2g} N (final)")]
    if all(mag <= 0 for mag, *_ in items):
        ax.text(0.0, 0.0, "none", ha="center", va="center", fontsize=8, color="0.4")
    for mag, direction, color, label in items:
        if mag > 0:
            ax.annotate("", xy=(math.cos(direction), math.sin(direction)), xytext=(0, 0),
                        arrowprops={"arrowstyle": "-|>", "color": color, "lw": 2.0})
        ax.plot([], [], color=color, lw=2.0, label=label if mag > 0 else label + ": none")
    ax.set_xlim(-1.3, 1.3)
    ax.set_ylim(-1.3, 1.3)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_title("disturbance direction (world)", fontsize=8)
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=6.5, frameon=False)


def plot_trajectory(run, fig=None):
    """The scenario figure of a saved run: what happened and why.

    Left: the map (walls, safety zone, path with hull footprints every 5 s, the best MPPI
    rollouts at a few instants, the last scan, the dock estimate every second by status, the
    estimated heading after each flip), the disturbance directions and the shared legend.
    Right, over time, each with the hold window (hatched) and its strict last 5 s (shaded):
    speed against the cost's speed limit with the safety-zone intervals; position and
    heading error; u, v, r; thrust with its limits; the dock estimate's errors against the
    truth with status bands and heading flips; the observed disturbance against the true
    wind; the cost terms.

    Parameters
    ----------
    run : RunData
        The saved run (:func:`mppidock.logs.rundir.read_run`).
    fig : Figure, optional

    Returns
    -------
    Figure
        Its axes labelled as in :data:`PANELS`.
    """
    from mppidock.config import COST_TERM_NAMES

    log, cfg = run.log, run.config
    params = cfg.vessel
    t = log["t"]
    if fig is None:
        fig = plt.figure(figsize=(16, 14))
    gs = fig.add_gridspec(7, 2, width_ratios=[1.2, 1.0], hspace=0.62, wspace=0.16,
                          left=0.05, right=0.95, top=0.95, bottom=0.04)
    # The map keeps its aspect: give it the height its width needs (up to 3/4 of the
    # column), the disturbance directions and the legend right below it.
    width_in, height_in = fig.get_size_inches()
    col_w = 0.9 * width_in / 1.08 * 1.2 / 2.2
    col_h = 0.91 * height_in
    (x0, x1), (y0, y1) = _map_limits(log, run.world)
    map_h = min(col_h - 4.0, col_w * (y1 - y0) / max(x1 - x0, 1e-9) + 0.8)
    rest = col_h - map_h - 1.9
    left = gs[:, 0].subgridspec(3, 2, height_ratios=[map_h, 1.9, rest],
                                width_ratios=[1.0, 1.6], hspace=0.15, wspace=0.05)
    ax = fig.add_subplot(left[0, :], label="map")
    _map_panel(ax, run, log, params)
    ad = fig.add_subplot(left[1, 0], label="disturbance_arrows")
    _arrow_panel(ad, run, log)
    hold, strict = hold_windows(run.metrics, cfg.sim.hold_s)
    al = fig.add_subplot(left[2, :], label="legend")
    al.axis("off")
    h = ax.get_legend_handles_labels()[0] + _window_keys(hold)
    al.legend(h, [x.get_label() for x in h], loc="upper center", ncol=3, fontsize=7.5,
              frameon=False)
    panels = []

    a = fig.add_subplot(gs[0, 1], label="speed")
    zone = spans(t, log["position_error_m"] <= cfg.dock.safety_zone)
    for k, (t0, t1) in enumerate(zone):
        a.axvspan(t0, t1, fc=SKY, alpha=0.15, lw=0,
                  label="in the safety zone" if k == 0 else None)
    for k, (t0, t1) in enumerate(spans(t, _phase_mask(log, "search"))):
        a.axvspan(t0, t1, fc=PURPLE, alpha=0.15, lw=0,
                  label="controller searching" if k == 0 else None)
    a.plot(t, log["speed_mps"], color=BLUE, label="speed over ground")
    a.plot(t, speed_limit(log, cfg), color=BLACK, ls="--", lw=0.9,
           label=f"cost's speed limit ({cfg.cost.v_max:g} m/s near, "
                 f"{max(cfg.cost.v_max_far, cfg.cost.v_max):g} m/s far)")
    a.set_ylabel("speed [m/s]")
    panels.append((a, None))

    a = fig.add_subplot(gs[1, 1], sharex=panels[0][0], label="errors")
    a.plot(t, log["position_error_m"], color=ORANGE, label="position error [m]")
    a.axhline(DOCK_POS_M, color=ORANGE, ls=":", lw=0.8, label=f"{DOCK_POS_M:g} m criterion")
    a.set_ylabel("pos err [m]")
    b = a.twinx()
    b.plot(t, log["heading_error_deg"], color=PURPLE, label="heading error [deg] (right)")
    b.set_ylabel("heading err [deg]")
    panels.append((a, b))

    a = fig.add_subplot(gs[2, 1], sharex=panels[0][0], label="velocity")
    a.plot(t, log["u"], color=BLUE, label="u surge [m/s]")
    a.plot(t, log["v"], color=VERMILLION, label="v sway [m/s]")
    a.plot(t, log["r"], color=GREEN, label="r yaw rate [rad/s]")
    a.axhline(0.0, color="0.6", lw=0.6)
    a.set_ylabel("u, v [m/s]; r [rad/s]")
    panels.append((a, None))

    a = fig.add_subplot(gs[3, 1], sharex=panels[0][0], label="thrust")
    for i in range(4):
        a.plot(t, log[f"f{i}"], lw=0.8, color=THRUST_COLORS[i],
               label=f"f{i} {THRUSTER_NAMES[i].replace('_', ' ')}")
    lo, hi = params.thrust_min, params.thrust_max
    a.axhline(hi, color=BLACK, ls="--", lw=0.8, label=f"limits {lo:g} / {hi:g} N")
    a.axhline(lo, color=BLACK, ls="--", lw=0.8)
    a.set_ylim(lo - 0.15 * (hi - lo), hi + 0.15 * (hi - lo))
    a.set_ylabel("thrust [N]")
    panels.append((a, None))

    a = fig.add_subplot(gs[4, 1], sharex=panels[0][0], label="estimate")
    status = log["est_status"]
    for code, (color, alpha, name) in STATUS_BANDS.items():
        for k, (t0, t1) in enumerate(spans(t, status == code)):
            a.axvspan(t0, t1, fc=color, alpha=alpha, lw=0, label=name if k == 0 else None)
    pos_err, head_err = estimate_errors(log, run.dock)
    a.plot(t, pos_err, color=BLUE, label="estimate center error [m]")
    a.set_ylabel("est. center err [m]")
    b = a.twinx()
    b.plot(t, head_err, color=VERMILLION, lw=0.9, label="estimate heading error [deg] (right)")
    b.set_ylabel("est. heading err [deg]")
    b.set_ylim(-190, 190)
    b.set_yticks([-180, -90, 0, 90, 180])
    ft, jumps = heading_flips(t, log["est_theta"])
    for k, (tf, jump) in enumerate(zip(ft, jumps, strict=True)):
        a.axvline(tf, color=BLACK, ls="-.", lw=1.0,
                  label=f"heading flip (> {FLIP_DEG:g} deg)" if k == 0 else None)
        b.annotate(f"{jump:+.0f} deg", xy=(tf, 150), xytext=(3, 0),
                   textcoords="offset points", fontsize=6.5)
    panels.append((a, b))

    a = fig.add_subplot(gs[5, 1], sharex=panels[0][0], label="disturbance")
    wind = run.metrics.get("wind") or [0.0, 0.0]
    cur = run.metrics.get("current") or [0.0, 0.0]
    a.plot(t, log["dist_est_fx"], color=BLUE, label="observed Fx [N]")
    a.plot(t, log["dist_est_fy"], color=VERMILLION, label="observed Fy [N]")
    a.plot(t, log["dist_est_mz"], color=GREEN, lw=0.8, label="observed Mz [N m]")
    a.axhline(wind[0] * math.cos(wind[1]), color=BLUE, ls="--", lw=0.9,
              label=f"true wind Fx {wind[0] * math.cos(wind[1]):.2g} N")
    a.axhline(wind[0] * math.sin(wind[1]), color=VERMILLION, ls="--", lw=0.9,
              label=f"true wind Fy {wind[0] * math.sin(wind[1]):.2g} N")
    a.plot([], [], ls="none", color=SKY,
           label=f"true current {cur[0]:.2g} m/s toward {math.degrees(cur[1]):.0f} deg")
    a.set_ylabel("world force [N]")
    lo, hi = a.get_ylim()
    if hi - lo < 2.0:  # no disturbance: a readable +-1 N instead of rounding noise
        mid = 0.5 * (lo + hi)
        a.set_ylim(mid - 1.0, mid + 1.0)
    a.ticklabel_format(axis="y", useOffset=False)
    panels.append((a, None))

    a = fig.add_subplot(gs[6, 1], sharex=panels[0][0], label="costs")
    k = 0
    for name in COST_TERM_NAMES:
        col = log.get(f"cost_{name}")
        if col is not None and np.nanmax(np.abs(col), initial=0.0) > 0:
            a.plot(t, col, lw=0.8, color=OKABE_ITO[(k % 7) + 1],
                   ls=("-", "--")[k // 7], label=name)
            k += 1
    a.set_yscale("symlog", linthresh=1.0)
    # plain tick labels (0, 10, 1000): the default 10^k ones go through matplotlib's
    # mathtext, whose first parse (building its grammar) took 0.26 s of every run
    a.yaxis.set_major_formatter(FuncFormatter(lambda v, _pos: f"{v:g}"))
    a.set_ylabel("cost terms")
    a.set_xlabel("time [s]")
    panels.append((a, None))

    for i, (a, b) in enumerate(panels):
        _shade_windows(a, hold, strict)
        a.grid(alpha=0.3)
        handles = a.get_legend_handles_labels()[0]
        if b is not None:
            handles += b.get_legend_handles_labels()[0]
        _legend_above(a, handles, ncol=5)
        if i < len(panels) - 1:
            a.tick_params(labelbottom=False)
    if len(t):
        panels[0][0].set_xlim(float(t[0]), float(t[-1]))
    return fig


# --- the GIF ----------------------------------------------------------------------------

