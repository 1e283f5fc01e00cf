"""Figures. Every function takes its data and ``ax=None`` (or ``fig=None``), returns the
figure, never shows.

Colours are Okabe & Ito's colour-blind-safe palette (:data:`OKABE_ITO`). The run figures
(:func:`plot_trajectory`, :func:`animate_run`) take a :class:`~mppidock.logs.rundir.RunData`,
what a run directory or an MCAP recording holds, so that a saved run redraws exactly
(``mppidock replay``). Each panel of :func:`plot_trajectory` carries a label
(``Axes.get_label()``, :data:`PANELS`) to find it by.

The package is split by figure: :mod:`~mppidock.plots.common` (palette, world, hull, scan,
shared helpers), :mod:`~mppidock.plots.trajectory` (``trajectory.png``) and
:mod:`~mppidock.plots.animation` (``trajectory.gif``). Everything is importable from
``mppidock.plots``.
"""

from mppidock.plots.animation import (
    GIF_MIN_FRAME_S,
    animate_run,
    draw_gif_frame,
    gif_timing,
)
from mppidock.plots.common import (
    BLACK,
    BLUE,
    FLIP_DEG,
    GREEN,
    OBSTACLE_COLOR,
    OKABE_ITO,
    ORANGE,
    PANELS,
    PURPLE,
    SKY,
    STATUS_BANDS,
    THRUST_COLORS,
    VERMILLION,
    YELLOW,
    draw_hull,
    draw_world,
    estimate_errors,
    heading_flips,
    hold_windows,
    plot_scan,
    plt,
    spans,
    speed_limit,
)
from mppidock.plots.trajectory import plot_trajectory

__all__ = [
    "BLACK", "BLUE", "FLIP_DEG", "GIF_MIN_FRAME_S", "GREEN", "OBSTACLE_COLOR", "OKABE_ITO",
    "ORANGE", "PANELS", "PURPLE", "SKY", "STATUS_BANDS", "THRUST_COLORS", "VERMILLION", "YELLOW",
    "animate_run", "draw_gif_frame", "draw_hull", "draw_world", "estimate_errors", "gif_timing",
    "heading_flips", "hold_windows", "plot_scan", "plot_trajectory", "plt", "spans", "speed_limit",
]
