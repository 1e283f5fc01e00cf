"""The docking cost terms and the kernel's scalar settings, each declared once.

A cost term is one :class:`CostTerm` entry of :data:`TERMS`: its name, the ``CostConfig``
field that weights it, its sub-weights, the settings its formula reads, its source, a doc
line and its formula in numpy. The formulas here are the readable specification:
:func:`mppidock.control.evaluate.stage_costs` evaluates them on states, and the compiled
kernel (:mod:`mppidock.control.kernel`) must add the same per rollout step (the tests hold
the two together to 1e-9). Derived from the table: :data:`COST_TERM_NAMES` (the order of the
per-term breakdown and of the ``cost_<name>`` log columns), :data:`TERM_INDEX` (the kernel's
``T_*`` indices), :data:`N_TERMS` and :func:`weight_vector`. The kernel's scalar settings are
declared the same way in :data:`SETTINGS` (the ``Q_*`` indices, :data:`N_Q`,
:func:`settings_vector`).

Adding a term touches its entry here (with its numpy formula), its weight field in
``CostConfig`` and its formula in the kernel (a ``T_*`` index from :data:`TERM_INDEX` and the
code that adds into ``terms``). docs/costs.md describes every term.

This module imports nothing from mppidock at run time: ``mppidock.config`` takes the term
names from it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # annotations only: config imports this module
    from mppidock.config import CostConfig, DockConfig, VesselParams


@dataclass(frozen=True)
class StageInputs:
    """What the terms' formulas read at ``N`` states (built by
    :func:`mppidock.control.evaluate.stage_inputs`); every array is ``(N,)``.

    ``px, py`` [m], ``hd`` [rad]: position and heading in the dock frame (``hd`` wrapped);
    ``de`` [m]: straight-line distance to the dock center; ``bearing_error`` [rad]: heading
    minus the bearing to the center, wrapped; ``u, v`` [m/s], ``r`` [rad/s]: body velocities;
    ``ctg`` [m], ``dirx, diry``: the field's cost-to-go and unit descent direction at the
    center (``ctg`` off the grid: plus the distance to it); ``dmin`` [m]: the hull points'
    least signed distance to the perceived wall boxes; ``entrance_active``: 1.0 where the
    entrance term applies; ``thrust``, ``prev_thrust`` ``(N, 4)`` [N] or None: the command
    applied during the step that ended in each state and the one before it; ``dobs`` [m] or
    None (no obstacle map): the hull points' least distance in the obstacle map's distance
    field (:mod:`mppidock.control.obstacles`).
    """

    cost: CostConfig
    dock: DockConfig
    px: np.ndarray
    py: np.ndarray
    hd: np.ndarray
    de: np.ndarray
    bearing_error: np.ndarray
    u: np.ndarray
    v: np.ndarray
    r: np.ndarray
    ctg: np.ndarray
    dirx: np.ndarray
    diry: np.ndarray
    dmin: np.ndarray
    entrance_active: np.ndarray
    thrust: np.ndarray | None = None
    prev_thrust: np.ndarray | None = None
    dobs: np.ndarray | None = None


@dataclass(frozen=True)
class CostTerm:
    """One cost term of the docking cost.

    Attributes
    ----------
    name : str
        The term's name (``disabled_terms``, the ``cost_<name>`` log column).
    weight : str or None
        The ``CostConfig`` field that multiplies the formula; ``None``: a fixed 1.0 (the
        formula carries its own ``sub_weights``).
    unit : str
        Unit of the unweighted formula (the weight's unit is its inverse).
    source : str
        ``"paper"`` (its Table I) or ``"mppidock"`` (an addition, docs/costs.md).
    doc : str
        One line: what the term penalises, per rollout step.
    formula : callable
        ``formula(inputs: StageInputs) -> (N,)``: the unweighted value at ``N`` states.
    sub_weights : tuple of str
        ``CostConfig`` weight fields inside the formula.
    settings : tuple of str
        Every other configuration field the formula reads: ``CostConfig`` fields by name,
        ``DockConfig`` fields as ``"dock.<name>"`` (the tests check that a formula reads
        nothing else).
    terminal : bool
        Added once, at the end of the horizon, instead of at every step.
    """

    name: str
    weight: str | None
    unit: str
    source: str
    doc: str
    formula: Callable[[StageInputs], np.ndarray]
    sub_weights: tuple[str, ...] = ()
    settings: tuple[str, ...] = ()
    terminal: bool = False


def smoothstep(s):
    """0 for ``s <= 0``, 1 for ``s >= 1``, ``3 s^2 - 2 s^3`` (C1-smooth) in between."""
    s = np.clip(s, 0.0, 1.0)
    return s * s * (3.0 - 2.0 * s)


def _paper(s: StageInputs) -> bool:
    return s.cost.formulation == "paper"


# --- the formulas (unweighted; each (N,) at the N states of ``s``) -------------------------

def goal_distance(s: StageInputs) -> np.ndarray:
    """Distance [m] to the dock center: straight line (``paper``) or the geodesic
    cost-to-go around the perceived walls (off the grid: plus the distance to it)."""
    return s.de if _paper(s) else s.ctg


def speed_limit_at(de, cost: CostConfig, dock: DockConfig) -> np.ndarray:
    """The speed limit [m/s] of the ``excess`` speed penalty at distances ``de`` ``(N,)`` [m]
    from the dock center: ``v_max`` under ``paper``; geodesic: ``v_max`` within
    ``safety_zone + speed_ramp_offset`` of the center, rising smoothly to
    ``max(v_max_far, v_max)`` over the next ``speed_ramp_length``. NaN where ``de`` is NaN."""
    de = np.asarray(de, dtype=float)
    if cost.formulation == "paper":
        return np.where(np.isnan(de), np.nan, cost.v_max)
    vfar = max(cost.v_max_far, cost.v_max)
    ramp = (de - dock.safety_zone - cost.speed_ramp_offset) / cost.speed_ramp_length
    return cost.v_max + (vfar - cost.v_max) * smoothstep(ramp)


def speed_limit(s: StageInputs) -> np.ndarray:
    """:func:`speed_limit_at` of the states' distances to the dock center."""
    return speed_limit_at(s.de, s.cost, s.dock)


def velocity(s: StageInputs) -> np.ndarray:
    c = s.cost
    speed = np.hypot(s.u, s.v)
    if c.speed_penalty == "paper":  # two-sided: also charges going slower than v_max
        spd = (speed - c.v_max) ** 2
    else:
        spd = np.maximum(0.0, speed - speed_limit(s)) ** 2
    return (c.w_back * np.maximum(0.0, -s.u) + c.w_lat * s.v * s.v + c.w_rot * s.r * s.r
            + c.w_max_speed * spd)


def _blend(s: StageInputs) -> np.ndarray:
    """Geodesic heading -> dock orientation blend: 0 far, 1 at the berth."""
    return smoothstep(1.0 - s.ctg / s.cost.blend_radius)


def dock_heading(s: StageInputs) -> np.ndarray:
    if _paper(s):
        return np.where(s.de > s.cost.d_th, s.bearing_error ** 2, 0.0)
    # 2 (1 - cos) of the angle between the heading and the cost-to-go's descent (~ angle^2)
    return (1.0 - _blend(s)) * 2.0 * (1.0 - (np.cos(s.hd) * s.dirx + np.sin(s.hd) * s.diry))


def goal_ori(s: StageInputs) -> np.ndarray:
    if _paper(s):
        return np.where(s.de > s.cost.d_th, 0.0, s.hd ** 2)
    return _blend(s) * 2.0 * (1.0 - np.cos(s.hd))


def clearance_level(cost: CostConfig, dmin) -> np.ndarray:
    """The clearance term's level at the hull's least clearance ``dmin`` [m]: under
    ``paper`` ``clear_level_crit`` below ``d_crit``, ``clear_level_warn`` below ``d_warn``,
    else 0; geodesic: continuous through them (0 at ``d_warn``, ``clear_level_warn`` at
    ``d_crit``, ``clear_level_crit`` at contact and inside a wall)."""
    dmin = np.asarray(dmin, dtype=float)
    dc, dw = cost.d_crit, cost.d_warn
    lw, lc = cost.clear_level_warn, cost.clear_level_crit
    if cost.formulation == "paper":
        return np.where(dmin < dc, lc, np.where(dmin < dw, lw, 0.0))
    return (lw * np.clip((dw - dmin) / (dw - dc), 0.0, 1.0)
            + (lc - lw) * np.clip((dc - dmin) / dc, 0.0, 1.0))


def dock_clear(s: StageInputs) -> np.ndarray:
    return clearance_level(s.cost, s.dmin)


def dock_entrance(s: StageInputs) -> np.ndarray:
    # the entry point sits entry_offset out through the open face: (-entry_offset, 0)
    return s.entrance_active * np.hypot(s.px + s.dock.entry_offset, s.py)


def collision(s: StageInputs) -> np.ndarray:
    return (s.dmin <= 0.0).astype(float)


def arrival(s: StageInputs) -> np.ndarray:
    near = smoothstep(1.0 - s.de / s.cost.arrival_radius)
    return near * (s.u * s.u + s.v * s.v + s.r * s.r)


def hold(s: StageInputs) -> np.ndarray:
    # flat (R^2) outside hold_radius, so the bowl never forms a barrier at its edge
    rh = s.cost.hold_radius
    return np.minimum(s.de, rh) ** 2 + smoothstep(1.0 - s.de / rh) * 2.0 * (1.0 - np.cos(s.hd))


def obstacle_clear(s: StageInputs) -> np.ndarray:
    # no map: every distance is infinite, level 0
    d = np.full_like(s.px, np.inf) if s.dobs is None else s.dobs
    return clearance_level(s.cost, d)


def thrust_rate(s: StageInputs) -> np.ndarray:
    if s.thrust is None or s.prev_thrust is None:
        raise ValueError("thrust_rate (w_thrust_rate > 0) needs thrust and prev_thrust")
    return np.sum((s.thrust - s.prev_thrust) ** 2, axis=1)


TERMS: tuple[CostTerm, ...] = (
    CostTerm("dock_goal", "w_dock_goal", "m", "paper",
             "distance to the dock center: straight line (paper) or geodesic cost-to-go",
             goal_distance, settings=("formulation",)),
    CostTerm("velocity", None, "1", "paper",
             "backing, sway, yaw rate and speed over the limit (weighted by its sub-weights)",
             velocity, sub_weights=("w_back", "w_lat", "w_rot", "w_max_speed"),
             settings=("formulation", "speed_penalty", "v_max", "v_max_far",
                       "speed_ramp_offset", "speed_ramp_length", "dock.safety_zone")),
    CostTerm("dock_heading", "w_dock_heading", "rad^2", "paper",
             "heading away from the bearing to the dock (paper, beyond d_th) or from the "
             "cost-to-go's descent (geodesic, faded out near the berth)",
             dock_heading, settings=("formulation", "d_th", "blend_radius")),
    CostTerm("goal_ori", "w_goal_ori", "rad^2", "paper",
             "heading away from the dock orientation (paper: within d_th; geodesic: faded in)",
             goal_ori, settings=("formulation", "d_th", "blend_radius")),
    CostTerm("dock_clear", "w_dock_clear", "1", "paper",
             "hull points near a perceived wall: the clearance levels below d_warn / d_crit",
             dock_clear, settings=("formulation", "d_crit", "d_warn", "clear_level_warn",
                                   "clear_level_crit")),
    CostTerm("dock_entrance", "w_dock_entrance", "m", "paper",
             "distance to the entry point while the controller's state is away from it",
             dock_entrance, settings=("dock.entry_offset",)),
    CostTerm("collision", "w_collision", "1", "mppidock",
             "a hull point inside a perceived wall (1 per step)", collision),
    CostTerm("arrival", "w_arrival", "(m/s)^2", "mppidock",
             "speed and yaw rate, faded in within arrival_radius of the center",
             arrival, settings=("arrival_radius",)),
    CostTerm("hold", "w_hold", "m^2", "mppidock",
             "pose error at the berth: min(d, hold_radius)^2 plus the heading, faded in",
             hold, settings=("hold_radius",)),
    CostTerm("terminal", "w_terminal", "m", "mppidock",
             "distance to the dock center (as dock_goal) at the end of the horizon",
             goal_distance, settings=("formulation",), terminal=True),
    CostTerm("thrust_rate", "w_thrust_rate", "N^2", "mppidock",
             "change of the thrust command from the previous step, squared, summed over the "
             "thrusters", thrust_rate),
    CostTerm("obstacle_clear", "w_obstacle_clear", "1", "mppidock",
             "hull points near an obstacle the LiDAR sees (the map's distance field): the "
             "clearance levels below d_warn / d_crit", obstacle_clear,
             settings=("formulation", "d_crit", "d_warn", "clear_level_warn",
                       "clear_level_crit")),
)

COST_TERM_NAMES: tuple[str, ...] = tuple(t.name for t in TERMS)
TERM_INDEX: dict[str, int] = {name: i for i, name in enumerate(COST_TERM_NAMES)}
N_TERMS = len(TERMS)


def term_weight(cost: CostConfig, term: CostTerm) -> float:
    """``term``'s weight under ``cost``: 0 when disabled, 1.0 when it has no weight field."""
    if term.name in cost.disabled_terms:
        return 0.0
    return 1.0 if term.weight is None else float(getattr(cost, term.weight))


def weight_vector(cost: CostConfig) -> np.ndarray:
    """``(N_TERMS,)`` effective weights, indexed by :data:`TERM_INDEX` (the kernel's ``W``)."""
    return np.array([term_weight(cost, t) for t in TERMS], dtype=np.float64)


# --- the kernel's scalar settings vector Q -------------------------------------------------

@dataclass(frozen=True)
class Setting:
    """One entry of the kernel's settings vector ``Q``: its name (the kernel's ``Q_*``
    index is ``Q_INDEX[name]``), what it is, and how a controller call computes it from
    ``(cost, dock, vessel, entrance_active)``."""

    name: str
    doc: str
    value: Callable[[Any, Any, Any, bool], float]


def _cost_field(name: str, doc: str) -> Setting:
    """A setting that is the ``CostConfig`` field of the same name."""
    return Setting(name, doc, lambda cost, dock, vessel, entrance: float(getattr(cost, name)))


SETTINGS: tuple[Setting, ...] = (
    _cost_field("w_back", "velocity: per m/s of backward surge"),
    _cost_field("w_lat", "velocity: per (m/s)^2 of sway"),
    _cost_field("w_rot", "velocity: per (rad/s)^2 of yaw rate"),
    _cost_field("w_max_speed", "velocity: per (m/s)^2 of speed beyond the limit"),
    _cost_field("v_max", "m/s, the speed limit near the dock"),
    Setting("v_far", "m/s, the speed limit far out: max(v_max_far, v_max)",
            lambda cost, dock, vessel, entrance: max(cost.v_max_far, cost.v_max)),
    Setting("safety_zone", "m, DockConfig.safety_zone",
            lambda cost, dock, vessel, entrance: dock.safety_zone),
    _cost_field("speed_ramp_offset", "m, v_max holds this far beyond the safety zone"),
    _cost_field("speed_ramp_length", "m, the ramp from v_max to v_far"),
    _cost_field("d_crit", "m, clearance levels"),
    _cost_field("d_warn", "m, clearance levels"),
    _cost_field("clear_level_warn", "clearance level below d_warn"),
    Setting("clear_level_step", "clear_level_crit - clear_level_warn",
            lambda cost, dock, vessel, entrance: cost.clear_level_crit - cost.clear_level_warn),
    _cost_field("d_th", "m, the paper's heading / orientation switch"),
    Setting("entry_x", "m, entry point x in the dock frame: -DockConfig.entry_offset",
            lambda cost, dock, vessel, entrance: -dock.entry_offset),
    Setting("entry_y", "m, entry point y in the dock frame", lambda *args: 0.0),
    Setting("entrance_active", "1 while the call's state is beyond entrance_radius",
            lambda cost, dock, vessel, entrance: 1.0 if entrance else 0.0),
    _cost_field("blend_radius", "m, geodesic heading blend"),
    _cost_field("arrival_radius", "m"),
    _cost_field("hold_radius", "m"),
    Setting("paper", "1 under formulation = 'paper'",
            lambda cost, dock, vessel, entrance: 1.0 if cost.formulation == "paper" else 0.0),
    Setting("paper_speed", "1 under speed_penalty = 'paper'",
            lambda cost, dock, vessel, entrance: 1.0 if cost.speed_penalty == "paper" else 0.0),
)

Q_INDEX: dict[str, int] = {s.name: i for i, s in enumerate(SETTINGS)}
N_Q = len(SETTINGS)


def settings_vector(cost: CostConfig, dock: DockConfig, vessel: VesselParams,
                    entrance_active: bool) -> np.ndarray:
    """``(N_Q,)`` the kernel's settings for one controller call, indexed by :data:`Q_INDEX`."""
    return np.array([s.value(cost, dock, vessel, entrance_active) for s in SETTINGS],
                    dtype=np.float64)


def hull_points(vessel: VesselParams) -> np.ndarray:
    """``(6, 2)`` body-frame hull sample points [m]: four corners and the two side midpoints
    (the clearance and collision terms' points)."""
    hl, hw = vessel.length / 2, vessel.beam / 2
    return np.array([[hl, hw], [-hl, hw], [-hl, -hw], [hl, -hw], [0.0, hw], [0.0, -hw]])
