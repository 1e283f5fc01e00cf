"""Cost terms against hand-computed values (the arithmetic is in the comments).

The kernel's stage functions are called directly on one state placed at a known dock-frame
pose; each term is read from the per-term breakdown, and the numpy specification
(:mod:`mppidock.control.evaluate`) must give the same at that state (1e-9), so every
hand-computed value holds for both. The dock sits at the paper's world pose (10, -5) with yaw
0 unless a test says otherwise, so dock-frame (x, y) is world (10 + x, -5 + y).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mppidock.config import COST_TERM_NAMES, CostConfig, DockConfig, VesselParams
from mppidock.control import kernel as K
from mppidock.control.evaluate import stage_costs, terminal_costs
from mppidock.control.field import build_field
from mppidock.control.terms import (
    TERM_INDEX,
    TERMS,
    hull_points,
    settings_vector,
    weight_vector,
)

DOCK = DockConfig()
VESSEL = VesselParams()
POSE = (10.0, -5.0, 0.0)


def paper_cost(**changes) -> CostConfig:
    """``paper_config().cost`` (the preset needs the perception package; spelled out if not)."""
    try:
        from mppidock.config import paper_config

        base = paper_config().cost
    except ImportError:
        base = CostConfig(formulation="paper", speed_penalty="paper", w_dock_goal=1.0,
                          w_max_speed=5.0, w_dock_entrance=3.0, w_collision=0.0,
                          w_arrival=0.0, w_terminal=0.0, w_hold=0.0)
    import dataclasses

    return dataclasses.replace(base, **changes)


PAPER = paper_cost()
GEO = CostConfig()


def evaluate(cost: CostConfig, x, y, heading=0.0, u=0.0, v=0.0, r=0.0, *, pose=POSE,
             entrance=True) -> dict[str, float]:
    """Every term of one stage (+ hull clearance, + terminal) at dock-frame ``(x, y, heading)``.

    Returns term name -> value, plus ``"stage"``: the stage function's returned total.
    Checks that :func:`stage_costs` / :func:`terminal_costs` agree with the kernel.
    """
    field = build_field(DOCK, cost)
    cx, cy, th = pose
    c, s = math.cos(th), math.sin(th)
    wx, wy, psi = cx + c * x - s * y, cy + s * x + c * y, th + heading
    dock = np.array([cx, cy, th, c, s])
    W = weight_vector(cost)
    Q = settings_vector(cost, DOCK, VESSEL, entrance)
    terms = np.zeros((K.N_TERMS, 1))
    cp, sp = math.cos(psi), math.sin(psi)
    if cost.formulation == "paper":
        total, _ = K.stage_paper(0, wx, wy, cp, sp, u, v, r, dock, field.data, field.meta(),
                                 W, Q, terms, K._wall_tuple(field.walls))
    else:
        total, _ = K.stage_geodesic(0, wx, wy, cp, sp, u, v, r, dock, field.data, field.meta(),
                                    W, Q, terms, K._wall_tuple(field.walls))
    K.clearance_cost(0, wx, wy, cp, sp, dock, field.walls, W, Q, hull_points(VESSEL), terms)
    K.terminal_cost(0, wx, wy, cp, sp, dock, field.data, field.meta(), W, Q, terms)
    out = {n: float(terms[i, 0]) for i, n in enumerate(COST_TERM_NAMES)}
    out["stage"] = float(total)
    state = np.array([[wx, wy, psi, u, v, r]])
    args = (pose, cost, DOCK, VESSEL, field)
    spec = (stage_costs(state, *args, entrance_active=entrance) + terminal_costs(state, *args))
    np.testing.assert_allclose(spec[0], terms[:, 0], rtol=0, atol=1e-9)
    return out


# --- the paper's formulation --------------------------------------------------------------

def test_paper_goal_is_weight_times_straight_distance():
    t = evaluate(PAPER, -3.0, 4.0)
    assert t["dock_goal"] == pytest.approx(5.0)  # w 1.0 * sqrt(3^2 + 4^2)
    t = evaluate(paper_cost(w_dock_goal=2.5), -3.0, 4.0)
    assert t["dock_goal"] == pytest.approx(12.5)  # 2.5 * 5


def test_paper_velocity_terms():
    # u = -0.3 (backing), v = 0.4, r = 0.1: speed sqrt(0.09 + 0.16) = 0.5
    t = evaluate(PAPER, -3.0, 4.0, u=-0.3, v=0.4, r=0.1)
    # back 0.08 * 0.3 + lateral 1.0 * 0.4^2 + rotation 10 * 0.1^2 + max speed 5 (0.5 - 0.3)^2
    assert t["velocity"] == pytest.approx(0.024 + 0.16 + 0.1 + 0.2)  # = 0.484
    # The paper's two-sided form also charges going slower than v_max: 5 (0.2 - 0.3)^2 = 0.05.
    assert evaluate(PAPER, -3.0, 4.0, u=0.2)["velocity"] == pytest.approx(0.05)
    # The one-sided ("excess") form is zero below v_max and w relu(|v| - v_max)^2 above.
    excess = paper_cost(speed_penalty="excess")
    assert evaluate(excess, -3.0, 4.0, u=0.2)["velocity"] == 0.0
    assert evaluate(excess, -3.0, 4.0, u=0.5)["velocity"] == pytest.approx(0.2)  # 5 * 0.2^2
    # Forward surge is free of the back term: u = +0.3 at v_max costs nothing at all.
    assert evaluate(PAPER, -3.0, 4.0, u=0.3)["velocity"] == pytest.approx(0.0, abs=1e-15)


def test_paper_heading_to_the_dock_outside_d_th():
    # At dock-frame (-3, 4) = world (7, -1) the dock center (10, -5) bears
    # atan2(-5 - (-1), 10 - 7) = atan2(-4, 3) = -0.9273 rad; heading 0.5 rad off it.
    bearing = math.atan2(-4.0, 3.0)
    t = evaluate(PAPER, -3.0, 4.0, heading=bearing + 0.5)
    assert t["dock_heading"] == pytest.approx(0.75)  # w 3.0 * 0.5^2
    assert t["goal_ori"] == 0.0
    # The error is wrapped: 0.5 rad the other way round (bearing - 0.5 + 2 pi) costs the same.
    t = evaluate(PAPER, -3.0, 4.0, heading=bearing - 0.5 + 2 * math.pi)
    assert t["dock_heading"] == pytest.approx(0.75)


def test_paper_heading_switches_to_orientation_at_d_th():
    # On the axis 0.51 m in front: the center bears 0 rad, heading 0.2 -> 3.0 * 0.2^2 = 0.12.
    far = evaluate(PAPER, -0.51, 0.0, heading=0.2)
    assert far["dock_heading"] == pytest.approx(0.12)
    assert far["goal_ori"] == 0.0
    # 0.49 m (inside d_th = 0.5): the dock orientation (0 rad) instead, 1.0 * 0.2^2 = 0.04.
    near = evaluate(PAPER, -0.49, 0.0, heading=0.2)
    assert near["dock_heading"] == 0.0
    assert near["goal_ori"] == pytest.approx(0.04)
    # Inside, the orientation error is against the dock's yaw, not the bearing: at (0.3, 0.3)
    # (0.424 m) heading 0.3 costs 1.0 * 0.3^2 = 0.09 whatever the bearing.
    assert evaluate(PAPER, 0.3, 0.3, heading=0.3)["goal_ori"] == pytest.approx(0.09)


@pytest.mark.parametrize("y, level", [(1.6, 10.0), (1.3, 5.0), (1.0, 0.0)])
def test_paper_clearance_levels(y, level):
    # Heading 0 on the berth axis x = 0: the hull's port side is at y + 0.25, the port wall's
    # inner face at 2.0 - 0.05 = 1.95 -> clearance 1.95 - (y + 0.25):
    # y = 1.6 -> 0.10 < d_crit 0.25 (level 10); 1.3 -> 0.40 < d_warn 0.5 (5); 1.0 -> 0.70 (0).
    t = evaluate(PAPER, 0.0, y)
    assert t["dock_clear"] == pytest.approx(2.0 * level, abs=1e-9)  # w 2.0 * level
    assert t["collision"] == 0.0  # the paper has no collision term (w 0)


def test_paper_entrance_on_and_off():
    # Dock-frame (-5, 0) is 3 m from the entry point (-2, 0): w 3.0 * 3 = 9 while active.
    assert evaluate(PAPER, -5.0, 0.0, entrance=True)["dock_entrance"] == pytest.approx(9.0)
    assert evaluate(PAPER, -5.0, 0.0, entrance=False)["dock_entrance"] == 0.0
    # (-2, 3): 3 m beside the entry point -> 9 again.
    assert evaluate(PAPER, -2.0, 3.0)["dock_entrance"] == pytest.approx(9.0)


def test_paper_terminal_is_straight_line_distance():
    assert evaluate(PAPER, -3.0, 4.0)["terminal"] == 0.0  # the preset's w_terminal is 0
    t = evaluate(paper_cost(w_terminal=2.0), -3.0, 4.0)
    assert t["terminal"] == pytest.approx(10.0)  # 2.0 * sqrt(9 + 16)


def test_paper_stage_total_is_the_sum_of_its_terms():
    t = evaluate(PAPER, -3.0, 4.0, heading=0.3, u=-0.3, v=0.4, r=0.1)
    stage = sum(t[n] for n in ("dock_goal", "velocity", "dock_heading", "goal_ori",
                               "dock_entrance", "arrival", "hold"))
    assert t["stage"] == pytest.approx(stage, abs=1e-12)


# --- mppidock's geodesic formulation ------------------------------------------------------

def test_geodesic_goal_far_on_the_open_side_is_the_euclidean_distance():
    # 8 m straight out from the open face: the cost-to-go is the distance (grid error < 5 cm).
    t = evaluate(GEO, -8.0, 0.0)
    assert t["dock_goal"] == pytest.approx(2.0 * 8.0, abs=2.0 * 0.05)  # w 2.0 * 8 m
    # (-6, 3): sqrt(36 + 9) = 6.708 m, the straight line enters at |y| = 1 m, clear of walls.
    t = evaluate(GEO, -6.0, 3.0)
    assert t["dock_goal"] == pytest.approx(2.0 * math.sqrt(45.0), abs=2.0 * 0.05)


def test_geodesic_goal_behind_the_back_wall_is_longer_than_straight():
    # 4 m behind the center the straight line is 4 m, but the way round is > 9.77 m.
    assert evaluate(GEO, 4.0, 0.0)["dock_goal"] > 2.0 * 9.77


@pytest.mark.parametrize("x, u, expected", [
    # far: de = 10 -> vlim = 0.3 + (0.5 - 0.3) smoothstep((10 - 3.5 - 0.5) / 2 = 3 -> 1) = 0.5
    (-10.0, 0.6, 50.0),  # 5000 * (0.6 - 0.5)^2
    (-10.0, 0.45, 0.0),  # below 0.5: nothing
    # mid: de = 5 -> smoothstep(0.5) = 0.5 -> vlim 0.4
    (-5.0, 0.5, 50.0),  # 5000 * (0.5 - 0.4)^2
    # inside the safety zone: de = 2 -> vlim = v_max = 0.3
    (-2.0, 0.4, 50.0),  # 5000 * (0.4 - 0.3)^2
    (-2.0, 0.25, 0.0),
])
def test_geodesic_speed_limit_excess_only(x, u, expected):
    assert evaluate(GEO, x, 0.0, u=u)["velocity"] == pytest.approx(expected, rel=1e-9, abs=1e-12)


def test_geodesic_velocity_other_parts():
    # Far away (no speed term below 0.5 m/s): backing 0.2 m/s, sway 0.1, yaw rate 0.2:
    # 0.08 * 0.2 + 1.0 * 0.1^2 + 10 * 0.2^2 = 0.016 + 0.01 + 0.4 = 0.426 (speed 0.224 < vlim).
    t = evaluate(GEO, -10.0, 0.0, u=-0.2, v=0.1, r=0.2)
    assert t["velocity"] == pytest.approx(0.426)


def test_geodesic_heading_follows_the_descent_direction_far_away():
    # At (-8, 0) the descent points to +x (toward the center), blend b = 0 (g = 8 > 2).
    along = evaluate(GEO, -8.0, 0.0, heading=0.0)
    across = evaluate(GEO, -8.0, 0.0, heading=math.pi / 2)
    backwards = evaluate(GEO, -8.0, 0.0, heading=math.pi)
    # 3 * 2 (1 - cos 0), less the grid's error: the descent there is 1.4 deg off +x (0.0018;
    # across the axis through the seed the first-order fast march's distance grows a little
    # faster than Euclid's, and the cell's gradient sees it)
    assert along["dock_heading"] == pytest.approx(0.0, abs=2.5e-3)
    # 3 * 2 (1 - cos 90 deg), and the 1.4 deg: 6 (1 + sin 1.4 deg) = 6.147
    assert across["dock_heading"] == pytest.approx(6.0, abs=0.2)
    assert backwards["dock_heading"] == pytest.approx(12.0, abs=1e-2)  # 3 * 2 (1 - cos 180)
    assert across["goal_ori"] == 0.0  # blended out far away


def test_geodesic_orientation_near_the_goal():
    # At the center (g = 0.029 m): b = smoothstep(1 - 0.029 / 2) = 0.9994, so the
    # orientation term dominates: heading pi -> 1.0 * b * 2 (1 - cos pi) = 4 b ~ 4.
    t = evaluate(GEO, 0.0, 0.0, heading=math.pi)
    assert t["goal_ori"] == pytest.approx(4.0, abs=0.01)
    assert t["dock_heading"] == pytest.approx(0.0, abs=0.01)


def test_geodesic_hold_bowl_and_flat_outside():
    # 1 m in front, heading 0: 15 * 1.0^2 = 15.
    assert evaluate(GEO, -1.0, 0.0)["hold"] == pytest.approx(15.0)
    # 0.6 m, heading 90 deg: nh = smoothstep(1 - 0.6 / 1.5 = 0.6) = 0.36 * (3 - 1.2) = 0.648,
    # 15 * (0.6^2 + 0.648 * 2 (1 - cos 90 deg)) = 15 * (0.36 + 1.296) = 24.84.
    assert evaluate(GEO, -0.6, 0.0, heading=math.pi / 2)["hold"] == pytest.approx(24.84)
    # Outside hold_radius = 1.5 m the bowl is flat at 15 * 1.5^2 = 33.75, heading ignored.
    for x, hd in ((-2.0, 0.0), (-3.0, 0.0), (-12.0, 2.0)):
        assert evaluate(GEO, x, 0.0, heading=hd)["hold"] == pytest.approx(33.75)


def test_geodesic_arrival_slows_down_near_the_berth():
    # 0.75 m out: near = smoothstep(1 - 0.75 / 1.5 = 0.5) = 0.5; 10 * 0.5 * (0.2^2) = 0.2.
    assert evaluate(GEO, -0.75, 0.0, u=0.2)["arrival"] == pytest.approx(0.2)
    # Outside arrival_radius nothing: at 2 m, 0.
    assert evaluate(GEO, -2.0, 0.0, u=0.2)["arrival"] == 0.0


@pytest.mark.parametrize("y, clear_cost, collision", [
    (1.2, 0.0, 0.0),  # clearance 1.95 - 1.45 = 0.50 = d_warn: level 0
    (1.325, 5.0, 0.0),  # 0.375: 5 (0.5 - 0.375) / 0.25 = 2.5, x w 2 = 5
    (1.575, 15.0, 0.0),  # 0.125: 5 + 5 * 0.125 / 0.25 = 7.5, x 2 = 15
    (1.75, 20.0, 1000.0),  # -0.05 (overlap): 5 + 5 * min(1, 0.3 / 0.25) = 10, x 2; collision
])
def test_geodesic_clearance_is_continuous_and_collision_fires_on_overlap(y, clear_cost,
                                                                          collision):
    t = evaluate(GEO, 0.0, y)
    assert t["dock_clear"] == pytest.approx(clear_cost, abs=1e-9)
    assert t["collision"] == collision


def test_geodesic_terminal_is_weighted_cost_to_go():
    assert evaluate(GEO, -8.0, 0.0)["terminal"] == pytest.approx(10.0 * 8.0, abs=10 * 0.05)


def test_entrance_is_off_by_default_in_geodesic():
    assert evaluate(GEO, -5.0, 0.0, entrance=True)["dock_entrance"] == 0.0  # w 0 by default
    t = evaluate(CostConfig(w_dock_entrance=3.0), -5.0, 0.0, entrance=True)
    assert t["dock_entrance"] == pytest.approx(9.0)  # 3 * 3 m


def test_disabled_terms_contribute_nothing():
    cfg = CostConfig(disabled_terms=("dock_goal", "hold"))
    t = evaluate(cfg, -8.0, 0.0)
    assert t["dock_goal"] == 0.0 and t["hold"] == 0.0
    assert t["terminal"] > 0.0  # the others stay


def test_terms_do_not_depend_on_where_the_dock_is():
    rng = np.random.default_rng(2)
    # (No state on a grid line: across a cell edge the descent direction jumps, and a move
    # of the dock shifts the dock-frame point by rounding, which may pick the other cell.)
    states = [(-3.013, 4.027, 0.4, 0.2, 0.1, 0.05), (0.017, 1.623, -0.2, 0.0, 0.3, 0.0),
              (0.314, 0.121, 2.5, -0.1, 0.0, 0.2), (4.021, 0.538, 3.0, 0.4, 0.0, 0.0)]
    for cost in (PAPER, GEO):
        for st in states:
            base = evaluate(cost, *st)
            for _ in range(3):
                pose = (rng.uniform(-50, 50), rng.uniform(-50, 50), rng.uniform(-4, 4))
                moved = evaluate(cost, *st, pose=pose)
                for n in COST_TERM_NAMES:
                    assert moved[n] == pytest.approx(base[n], abs=1e-8), (n, st, pose)


# --- packing for the kernel ---------------------------------------------------------------

def test_weights_come_from_the_table_and_disabled_terms_weigh_nothing():
    cfg = CostConfig(disabled_terms=("arrival",))
    w = weight_vector(cfg)
    assert w.shape == (K.N_TERMS,) == (len(TERMS),)
    assert w[K.T_ARRIVAL] == 0.0 and w[K.T_GOAL] == 2.0 and w[K.T_COLLISION] == 1000.0
    # velocity has no weight field of its own: a fixed 1.0, its sub-weights inside
    assert w[K.T_VELOCITY] == 1.0
    assert weight_vector(CostConfig(disabled_terms=("velocity",)))[K.T_VELOCITY] == 0.0
    byname = {t.name: t for t in TERMS}
    assert byname["velocity"].sub_weights == ("w_back", "w_lat", "w_rot", "w_max_speed")
    assert byname["dock_goal"].source == "paper" and byname["hold"].source == "mppidock"
    assert TERM_INDEX["dock_goal"] == K.T_GOAL and TERM_INDEX["terminal"] == K.T_TERMINAL


def test_settings_vector_entries():
    q = settings_vector(CostConfig(v_max_far=0.1), DOCK, VESSEL, True)
    assert q.shape == (K.N_Q,)
    assert q[K.Q_VFAR] == 0.3  # never below v_max
    assert q[K.Q_ENTX] == -2.0 and q[K.Q_ENTY] == 0.0  # entry point 2 m out, dock frame
    assert q[K.Q_ENT_ACTIVE] == 1.0
    assert q[K.Q_PAPER] == 0.0 and q[K.Q_PAPER_SPEED] == 0.0
    assert q[K.Q_RAMP_OFFSET] == 0.5 and q[K.Q_RAMP_LENGTH] == 2.0
    assert q[K.Q_LEVEL_WARN] == 5.0 and q[K.Q_LEVEL_STEP] == 5.0  # 10 - 5
    q = settings_vector(PAPER, DOCK, VESSEL, False)
    assert q[K.Q_ENT_ACTIVE] == 0.0 and q[K.Q_PAPER] == 1.0 and q[K.Q_PAPER_SPEED] == 1.0
    assert q[K.Q_ZONE] == 3.5 and q[K.Q_DCRIT] == 0.25 and q[K.Q_DWARN] == 0.5


def test_hull_points_are_the_corners_and_side_midpoints():
    h = hull_points(VESSEL)
    assert h.shape == (6, 2)
    assert {tuple(p) for p in h} == {(0.5, 0.25), (-0.5, 0.25), (-0.5, -0.25), (0.5, -0.25),
                                     (0.0, 0.25), (0.0, -0.25)}


# --- the kernel's former literals, now fields ----------------------------------------------

@pytest.mark.parametrize("x, offset, length, u, expected", [
    # de = 5: ramp (5 - 3.5 - 1.0) / 1.0 = 0.5 -> smoothstep 0.5 -> vlim 0.4: 5000 * 0.1^2
    (-5.0, 1.0, 1.0, 0.5, 50.0),
    # de = 5, offset 1.5: ramp 0 -> vlim = v_max 0.3: 5000 * (0.4 - 0.3)^2
    (-5.0, 1.5, 2.0, 0.4, 50.0),
    # de = 5, offset 0, length 1: ramp 1.5 -> 1 -> vlim 0.5: nothing at 0.45
    (-5.0, 0.0, 1.0, 0.45, 0.0),
])
def test_speed_ramp_fields_move_the_geodesic_speed_limit(x, offset, length, u, expected):
    cost = CostConfig(speed_ramp_offset=offset, speed_ramp_length=length)
    assert evaluate(cost, x, 0.0, u=u)["velocity"] == pytest.approx(expected, rel=1e-9,
                                                                     abs=1e-12)


@pytest.mark.parametrize("y, paper_level, smooth_level", [
    # as test_paper_clearance_levels / the geodesic ramp, with levels 3 (warn) and 7 (crit)
    (1.6, 7.0, 3.0 + 4.0 * 0.15 / 0.25),  # clearance 0.10 < d_crit
    (1.3, 3.0, 3.0 * 0.1 / 0.25),  # 0.40 < d_warn
    (1.0, 0.0, 0.0),  # 0.70
])
def test_clearance_level_fields_set_the_levels(y, paper_level, smooth_level):
    levels = {"clear_level_warn": 3.0, "clear_level_crit": 7.0}
    assert evaluate(paper_cost(**levels), 0.0, y)["dock_clear"] == pytest.approx(
        2.0 * paper_level, abs=1e-9)
    assert evaluate(CostConfig(**levels), 0.0, y)["dock_clear"] == pytest.approx(
        2.0 * smooth_level, abs=1e-9)


@pytest.mark.parametrize("kwargs, field", [
    ({"speed_ramp_length": 0.0}, "speed_ramp_length"),
    ({"speed_ramp_offset": -1.0}, "speed_ramp_offset"),
    ({"clear_level_warn": 11.0}, "clear_level_warn"),
    ({"clear_level_crit": -1.0}, "clear_level_crit"),
    ({"d_crit": 0.0}, "d_crit"),
])
def test_cost_config_validation_names_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        CostConfig(**kwargs)
