"""The compiled MPPI kernel: sample, roll out through the shared vessel model, cost.

Two numba functions do a controller call's heavy work: :func:`perturb` (noise -> applied
thrust) and :func:`rollout_costs` (rollouts and costs). Arrays are planar, sample index last
(``(4, T, K)`` thrust, ``(N_TERMS, K)`` terms). The samples go through the horizon in blocks
of :data:`BLOCK`, one ``prange`` loop over the blocks; within a block time is the outer
loop, with the loops over the block's samples inside. numba outlines the ``prange`` body
into a function whose array arguments do not alias, which is what lets LLVM vectorise the
field's bilinear gathers (a plain loop storing next to a gather is never vectorised); it
runs on ``numba.set_num_threads`` threads (the controller: 1 by default). Headings are
carried as ``(cos, sin)`` by exact incremental rotation, without trigonometric calls. Its
structure stays visible in its arguments: the cost-term weights are one vector ``W`` indexed
by the ``T_*`` term constants, scalar settings one vector ``Q`` indexed by ``Q_*``, both
taken from the declarations in :mod:`mppidock.control.terms` (whose numpy formulas the cost
code here must match); the dynamics are :data:`mppidock.vessel.model.fossen_rhs_jit`, the
same function the simulator's plant runs.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numba.np.unsafe.ndarray import to_fixed_tuple

from mppidock.control.field import FLAT_GRADIENT
from mppidock.control.terms import N_Q, N_TERMS, Q_INDEX, TERM_INDEX
from mppidock.vessel.model import fossen_rhs_jit

# Cost terms: rows of the per-term breakdown, entries of W (mppidock.control.terms.TERMS).
T_GOAL = TERM_INDEX["dock_goal"]
T_VELOCITY = TERM_INDEX["velocity"]
T_HEADING = TERM_INDEX["dock_heading"]
T_ORIENT = TERM_INDEX["goal_ori"]
T_CLEARANCE = TERM_INDEX["dock_clear"]
T_ENTRANCE = TERM_INDEX["dock_entrance"]
T_COLLISION = TERM_INDEX["collision"]
T_ARRIVAL = TERM_INDEX["arrival"]
T_HOLD = TERM_INDEX["hold"]
T_TERMINAL = TERM_INDEX["terminal"]
T_THRUST_RATE = TERM_INDEX["thrust_rate"]
T_OBSTACLE = TERM_INDEX["obstacle_clear"]

# Scalar settings, entries of Q (mppidock.control.terms.SETTINGS).
Q_WBACK = Q_INDEX["w_back"]
Q_WLAT = Q_INDEX["w_lat"]
Q_WROT = Q_INDEX["w_rot"]
Q_WMAXSPD = Q_INDEX["w_max_speed"]
Q_VMAX = Q_INDEX["v_max"]
Q_VFAR = Q_INDEX["v_far"]
Q_ZONE = Q_INDEX["safety_zone"]
Q_RAMP_OFFSET = Q_INDEX["speed_ramp_offset"]
Q_RAMP_LENGTH = Q_INDEX["speed_ramp_length"]
Q_DCRIT = Q_INDEX["d_crit"]
Q_DWARN = Q_INDEX["d_warn"]
Q_LEVEL_WARN = Q_INDEX["clear_level_warn"]
Q_LEVEL_STEP = Q_INDEX["clear_level_step"]
Q_DTH = Q_INDEX["d_th"]
Q_ENTX = Q_INDEX["entry_x"]
Q_ENTY = Q_INDEX["entry_y"]
Q_ENT_ACTIVE = Q_INDEX["entrance_active"]
Q_BLEND = Q_INDEX["blend_radius"]
Q_ARRIVAL_R = Q_INDEX["arrival_radius"]
Q_HOLD_R = Q_INDEX["hold_radius"]
Q_PAPER = Q_INDEX["paper"]
Q_PAPER_SPEED = Q_INDEX["paper_speed"]

INTEG_EULER = 0
INTEG_RK4 = 1


# The rollouts' flags: fastmath without "reassoc". With reassociation allowed, the prange
# loops compiled in the running process and the same loops loaded from numba's cache gave
# results that differ in the last bits (measured: one seed's rollouts, a fresh process
# against a cached one), so a seeded run depended on whether the cache was warm. (``x ** 2``
# did the same in the stage costs: the kernel spells squares as products.) The serial
# functions below keep every fastmath flag: they agree fresh or cached.
JIT = {"cache": True, "error_model": "numpy",
       "fastmath": {"nnan", "ninf", "nsz", "arcp", "contract", "afn"}}
JIT_SERIAL = {"cache": True, "error_model": "numpy", "fastmath": True}


@numba.njit(inline="always", **JIT)
def smoothstep(s: float) -> float:
    """0 for s <= 0, 1 for s >= 1, C1-smooth in between (branch-free)."""
    s = min(1.0, max(0.0, s))
    return s * s * (3.0 - 2.0 * s)


@numba.njit(inline="always", **JIT)
def rotate(c: float, s: float, dpsi: float):
    """``(cos, sin)`` of ``psi + dpsi`` from those of ``psi`` by the Taylor series of
    ``cos dpsi``, ``sin dpsi`` to order 13: error below 1.2e-11 (``1 / 14!``) for
    ``|dpsi| <= 1`` rad, branch-free so it vectorises. A sane rollout step turns at most
    ``dt r_max`` ~ 0.6 rad; :func:`rollout_costs` clamps the step to 1 rad for the rest."""
    x2 = dpsi * dpsi
    cd = 1.0 - x2 / 2.0 * (1.0 - x2 / 12.0 * (1.0 - x2 / 30.0 * (1.0 - x2 / 56.0 * (
        1.0 - x2 / 90.0 * (1.0 - x2 / 132.0)))))
    sd = dpsi * (1.0 - x2 / 6.0 * (1.0 - x2 / 20.0 * (1.0 - x2 / 42.0 * (1.0 - x2 / 72.0 * (
        1.0 - x2 / 110.0 * (1.0 - x2 / 156.0))))))
    return c * cd - s * sd, s * cd + c * sd


# Cephes' atan (S. L. Moshier, Cephes Math Library 2.8, atan.c): the rational approximation
# atan(t) = t + t z P(z) / Q(z), z = t^2, on 0 <= t <= 0.66, and atan(t) = pi/4 +
# atan((t - 1) / (t + 1)) above; peak relative error 1.8e-16 on its range (its notes).
_ATAN_P = (-8.750608600031904122785e-1, -1.615753718733365076637e1,
           -7.500855792314704667340e1, -1.228866684490136173410e2,
           -6.485021904942025371773e1)
_ATAN_Q = (2.485846490142306297962e1, 1.650270098316988542046e2, 4.328810604912902668951e2,
           4.853903996359136964868e2, 1.945506571482613964425e2)
_PIO2_LO = 6.123233995736765886130e-17  # pi / 2 - float(pi / 2) (Cephes' MOREBITS)


@numba.njit(inline="always", **JIT)
def atan2_vec(y: float, x: float) -> float:
    """``math.atan2(y, x)`` [rad] in ``[-pi, pi]`` to a few ulp, branch-free so that a loop
    over samples vectorises (``math.atan2`` is a libm call, one sample at a time): Cephes'
    ``atan`` of ``min(|x|, |y|) / max(|x|, |y|)``, then the octant. 0 at ``(0, 0)``; at
    ``y = -0``, ``x < 0`` it gives ``pi`` (``math.atan2``: ``-pi``, the same angle)."""
    ax = abs(x)
    ay = abs(y)
    t = min(ax, ay) / max(max(ax, ay), 1e-300)
    big = t > 0.66
    r = (t - 1.0) / (t + 1.0) if big else t
    z = r * r
    p = (((_ATAN_P[0] * z + _ATAN_P[1]) * z + _ATAN_P[2]) * z + _ATAN_P[3]) * z + _ATAN_P[4]
    q = ((((z + _ATAN_Q[0]) * z + _ATAN_Q[1]) * z + _ATAN_Q[2]) * z + _ATAN_Q[3]) * z + (
        _ATAN_Q[4])
    a = r + r * (z * p / q)
    a = (math.pi / 4 + (a + 0.5 * _PIO2_LO)) if big else a
    a = ((math.pi / 2 - a) + _PIO2_LO) if ay > ax else a
    a = ((math.pi - a) + 2.0 * _PIO2_LO) if x < 0.0 else a
    return -a if y < 0.0 else a


@numba.njit(inline="always", **JIT)
def ctg_descent(data: np.ndarray, x0: float, y0: float, h: float, px: float, py: float):
    """The cost-to-go at ``(px, py)`` (bilinear; clamped onto the grid, plus the distance
    outside it) and its unit descent direction ``(dirx, diry)``: minus the gradient of the
    bilinear reading over its norm, from the same four nodes (``(0, 0)`` below
    ``FLAT_GRADIENT``). :meth:`mppidock.control.field.CostField.lookup`, operation for
    operation (four grid reads: the direction is not a grid of its own)."""
    nx = data.shape[0]
    ny = data.shape[1]
    fx = (px - x0) / h
    fy = (py - y0) / h
    # (the int -> float conversions spelled out: kernel32 makes them float32 ones)
    cx = min(max(fx, 0.0), np.float64(nx) - 1.000001)
    cy = min(max(fy, 0.0), np.float64(ny) - 1.000001)
    ox = (fx - cx) * h
    oy = (fy - cy) * h
    extra = math.sqrt(ox * ox + oy * oy)
    # Integer clamp too: a diverged rollout (NaN / inf position) must not read outside the
    # grid (the float clamp above does not catch NaN); its cost comes out non-finite.
    i = min(max(int(cx), 0), nx - 2)
    j = min(max(int(cy), 0), ny - 2)
    tx = cx - np.float64(i)
    ty = cy - np.float64(j)
    c00 = data[i, j]
    c10 = data[i + 1, j]
    c01 = data[i, j + 1]
    c11 = data[i + 1, j + 1]
    g = ((1.0 - tx) * (1.0 - ty) * c00 + tx * (1.0 - ty) * c10
         + (1.0 - tx) * ty * c01 + tx * ty * c11) + extra
    gx = (1.0 - ty) * (c10 - c00) + ty * (c11 - c01)
    gy = (1.0 - tx) * (c01 - c00) + tx * (c11 - c10)
    norm = math.sqrt(gx * gx + gy * gy)
    inv = -1.0 / norm if norm > FLAT_GRADIENT * h else 0.0
    return g, gx * inv, gy * inv


@numba.njit(inline="always", **JIT)
def _common_terms(k: int, de: float, px: float, py: float, cph: float, u: float, v: float,
                  r: float, vlim: float, W: np.ndarray, Q: np.ndarray,
                  terms: np.ndarray) -> float:
    """Velocity, entrance, arrival and hold terms (shared by both formulations)."""
    speed = math.sqrt(u * u + v * v)
    # "paper": w (|v| - v_max)^2 (also rewards speed below v_max); "excess": w relu^2.
    fp = Q[Q_PAPER_SPEED]
    dv = speed - Q[Q_VMAX]
    over = max(0.0, speed - vlim)
    spd = fp * dv * dv + (1.0 - fp) * over * over
    c = W[T_VELOCITY] * (Q[Q_WBACK] * max(0.0, -u) + Q[Q_WLAT] * v * v + Q[Q_WROT] * r * r
                         + Q[Q_WMAXSPD] * spd)
    terms[T_VELOCITY, k] += c
    total = c
    # Entrance: distance to the entry point while the vessel is still away from it. Skipped
    # at weight 0 (the default) or while inactive: it adds exactly 0 then (for a finite
    # state; a non-finite one costs non-finite through the other terms all the same).
    we = Q[Q_ENT_ACTIVE] * W[T_ENTRANCE]
    if we != 0.0:
        ex = px - Q[Q_ENTX]
        ey = py - Q[Q_ENTY]
        c = we * math.sqrt(ex * ex + ey * ey)
        terms[T_ENTRANCE, k] += c
        total += c
    # Arrival: slow down near the berth (no reward for motion there).
    near = smoothstep(1.0 - de / Q[Q_ARRIVAL_R])
    c = W[T_ARRIVAL] * near * (u * u + v * v + r * r)
    terms[T_ARRIVAL, k] += c
    total += c
    # Hold: a quadratic bowl around the berth, flat (R^2) outside hold_radius so it never
    # forms a barrier; the heading part fades in with the same proximity.
    rh = Q[Q_HOLD_R]
    nh = smoothstep(1.0 - de / rh)
    dh = min(de, rh)
    c = W[T_HOLD] * (dh * dh + nh * 2.0 * (1.0 - cph))
    terms[T_HOLD, k] += c
    total += c
    return total


@numba.njit(inline="always", **JIT)
def _dock_frame(x: float, y: float, cp: float, sp: float, dock: np.ndarray):
    """Position and ``cos, sin`` of the heading in the estimated dock frame."""
    ct = dock[3]
    st = dock[4]
    dxw = x - dock[0]
    dyw = y - dock[1]
    return (ct * dxw + st * dyw, -st * dxw + ct * dyw, cp * ct + sp * st, sp * ct - cp * st)


@numba.njit(inline="always", **JIT)
def stage_geodesic(k: int, x: float, y: float, cp: float, sp: float, u: float, v: float,
                   r: float, dock: np.ndarray, data: np.ndarray, meta: np.ndarray,
                   W: np.ndarray, Q: np.ndarray, terms: np.ndarray, B):
    """mppidock's stage cost of sample ``k``'s state; adds into ``terms[:, k]``.

    ``cp, sp`` are ``cos(psi), sin(psi)``; ``dock = [cx, cy, theta, cos theta, sin theta]``
    (estimated, world frame); ``B`` the wall boxes (:func:`_wall_tuple`). Returns ``(cost,
    g)``, ``g`` the hull center's :func:`_walls_g` (``d |d|`` of its signed distance to the
    nearest wall box), which :func:`rollout_costs` gates the hull-point clearance terms on.
    """
    px, py, cph, sph = _dock_frame(x, y, cp, sp, dock)
    g, dirx, diry = ctg_descent(data, meta[0], meta[1], meta[2], px, py)
    gw = _walls_g(px, py, B)
    de = math.sqrt(px * px + py * py)
    # Dock goal: geodesic cost-to-go around the perceived walls.
    c = W[T_GOAL] * g
    terms[T_GOAL, k] += c
    total = c
    # Heading along the cost-to-go's descent far away, blended into the dock orientation.
    b = smoothstep(1.0 - g / Q[Q_BLEND])
    c = W[T_HEADING] * (1.0 - b) * 2.0 * (1.0 - (cph * dirx + sph * diry))
    terms[T_HEADING, k] += c
    total += c
    c = W[T_ORIENT] * b * 2.0 * (1.0 - cph)
    terms[T_ORIENT, k] += c
    total += c
    # Speed limit: v_max inside the safety zone and speed_ramp_offset beyond it (so the
    # vessel has slowed down on arrival), rising smoothly to v_far over speed_ramp_length.
    vlim = Q[Q_VMAX] + (Q[Q_VFAR] - Q[Q_VMAX]) * smoothstep(
        (de - Q[Q_ZONE] - Q[Q_RAMP_OFFSET]) / Q[Q_RAMP_LENGTH])
    total += _common_terms(k, de, px, py, cph, u, v, r, vlim, W, Q, terms)
    return total, gw


@numba.njit(inline="always", **JIT)
def stage_paper(k: int, x: float, y: float, cp: float, sp: float, u: float, v: float,
                r: float, dock: np.ndarray, data: np.ndarray, meta: np.ndarray, W: np.ndarray,
                Q: np.ndarray, terms: np.ndarray, B):
    """The paper's stage cost as printed (straight-line distances, hard switch at d_th).

    The heading error, the heading ``psi`` less the bearing ``b`` to the dock center
    beyond ``d_th`` (less the dock's heading within), wrapped into ``[-pi, pi]``, is the
    angle ``atan2(sin(psi - b), cos(psi - b))``, whose two arguments are the cross and dot
    products of the heading ``(cp, sp)`` with the bearing (with the dock's heading: ``sph,
    cph``): one :func:`atan2_vec`, no wrap, no branch, so the loop over samples vectorises.
    Returns ``(cost, g)`` as :func:`stage_geodesic` (it reads no grid: ``data``, ``meta``
    are there for the common signature)."""
    px, py, cph, sph = _dock_frame(x, y, cp, sp, dock)
    gw = _walls_g(px, py, B)
    de = math.sqrt(px * px + py * py)
    c = W[T_GOAL] * de
    terms[T_GOAL, k] += c
    total = c
    far = de > Q[Q_DTH]
    bx = dock[0] - x
    by = dock[1] - y
    err = atan2_vec(sp * bx - cp * by if far else sph, cp * bx + sp * by if far else cph)
    e2 = err * err
    ch = W[T_HEADING] * e2 if far else 0.0
    co = 0.0 if far else W[T_ORIENT] * e2
    terms[T_HEADING, k] += ch
    terms[T_ORIENT, k] += co
    total += ch + co
    total += _common_terms(k, de, px, py, cph, u, v, r, Q[Q_VMAX], W, Q, terms)
    return total, gw


@numba.njit(inline="always", **JIT)
def terminal_cost(k: int, x: float, y: float, cp: float, sp: float, dock: np.ndarray,
                  data: np.ndarray, meta: np.ndarray, W: np.ndarray, Q: np.ndarray,
                  terms: np.ndarray) -> float:
    """Cost-to-go (straight-line under ``paper``) at the end of the horizon."""
    px, py, cph, sph = _dock_frame(x, y, cp, sp, dock)
    if Q[Q_PAPER] > 0.5:
        g = math.sqrt(px * px + py * py)
    else:
        g, _, _ = ctg_descent(data, meta[0], meta[1], meta[2], px, py)
    c = W[T_TERMINAL] * g
    terms[T_TERMINAL, k] += c
    return c


@numba.njit(inline="always", **JIT)
def _box_g(px: float, py: float, mx: float, my: float, hx: float, hy: float) -> float:
    """``d |d|`` for the signed distance ``d`` [m] from ``(px, py)`` to the axis-aligned box
    of half sizes ``(hx, hy)`` about ``(mx, my)`` (negative inside). ``d |d|`` rises with
    ``d``, so a least distance is one square root of the least of these (no root per box);
    branch-free."""
    qx = abs(px - mx) - hx
    qy = abs(py - my) - hy
    ox = max(qx, 0.0)
    oy = max(qy, 0.0)
    inside = min(max(qx, qy), 0.0)  # 0 outside, where ox or oy > 0
    return ox * ox + oy * oy - inside * inside


@numba.njit(inline="always", **JIT)
def _walls_g(px: float, py: float, B) -> float:
    """:func:`_box_g` to the nearest of the three wall boxes ``B`` (12 numbers:
    :func:`mppidock.control.field.wall_boxes` row by row)."""
    g = min(_box_g(px, py, B[0], B[1], B[2], B[3]), _box_g(px, py, B[4], B[5], B[6], B[7]))
    return min(g, _box_g(px, py, B[8], B[9], B[10], B[11]))


@numba.njit(inline="always", **JIT)
def _signed_sqrt(g: float) -> float:
    """The distance ``d`` back from ``g = d |d|``."""
    return math.copysign(math.sqrt(abs(g)), g)


@numba.njit(inline="always", **JIT)
def walls_clearance(px: float, py: float, B) -> float:
    """Signed distance [m] from dock-frame ``(px, py)`` to the nearest wall box ``B``, as
    :func:`mppidock.control.field.wall_clearance` computes it."""
    return _signed_sqrt(_walls_g(px, py, B))


@numba.njit(inline="always", **JIT)
def _wall_tuple(walls: np.ndarray):
    """The wall boxes ``(3, 4)`` as the 12 numbers the clearance functions take (a tuple: SSA
    values kept in registers)."""
    return (walls[0, 0], walls[0, 1], walls[0, 2], walls[0, 3], walls[1, 0], walls[1, 1],
            walls[1, 2], walls[1, 3], walls[2, 0], walls[2, 1], walls[2, 2], walls[2, 3])


@numba.njit(inline="always", **JIT)
def _hull_clearance(px: float, py: float, cph: float, sph: float, hull: np.ndarray,
                    B) -> float:
    """Least signed distance [m] from the hull points ``hull`` ``(H, 2)`` (body frame) of a
    vessel at dock-frame ``(px, py)``, heading ``(cph, sph)``, to the wall boxes ``B``."""
    g = 1e18
    for hp in range(hull.shape[0]):
        hx = px + cph * hull[hp, 0] - sph * hull[hp, 1]
        hy = py + sph * hull[hp, 0] + cph * hull[hp, 1]
        g = min(g, _walls_g(hx, hy, B))
    return _signed_sqrt(g)


@numba.njit(inline="always", **JIT)
def _hull_clearance_near(px: float, py: float, cph: float, sph: float, hull: np.ndarray, B,
                         thr: float) -> float:
    """:func:`_hull_clearance` to the wall boxes whose :func:`_box_g` at the center
    ``(px, py)`` is below ``thr`` (``(hull reach + d_warn + margin)^2``, see
    :func:`rollout_costs`); the others are skipped: none of their points is within
    ``d_warn``, so the result differs from :func:`_hull_clearance` only where both are
    beyond ``d_warn`` (clearance level 0, no collision)."""
    r0 = _box_g(px, py, B[0], B[1], B[2], B[3]) < thr
    r1 = _box_g(px, py, B[4], B[5], B[6], B[7]) < thr
    r2 = _box_g(px, py, B[8], B[9], B[10], B[11]) < thr
    g = 1e18
    for hp in range(hull.shape[0]):
        hx = px + cph * hull[hp, 0] - sph * hull[hp, 1]
        hy = py + sph * hull[hp, 0] + cph * hull[hp, 1]
        if r0:
            g = min(g, _box_g(hx, hy, B[0], B[1], B[2], B[3]))
        if r1:
            g = min(g, _box_g(hx, hy, B[4], B[5], B[6], B[7]))
        if r2:
            g = min(g, _box_g(hx, hy, B[8], B[9], B[10], B[11]))
    return _signed_sqrt(g)


@numba.njit(inline="always", **JIT)
def _box_min_rows(G, NPX, NPY, NC, NS, hull: np.ndarray, k0, k1, mx: float, my: float,
                  hx: float, hy: float) -> None:
    """``G[k] = min(G[k], _box_g)`` of the hull points of samples ``k0 .. k1 - 1`` (dock-frame
    poses ``NPX .. NS``) against one wall box: one loop over the samples per hull point, so
    that they vectorise."""
    for hp in range(hull.shape[0]):
        bx = hull[hp, 0]
        by = hull[hp, 1]
        for k in range(k0, k1):
            px = NPX[k] + NC[k] * bx - NS[k] * by
            py = NPY[k] + NS[k] * bx + NC[k] * by
            G[k] = min(G[k], _box_g(px, py, mx, my, hx, hy))


@numba.njit(inline="always", **JIT)
def near_wall_gate(hull: np.ndarray, d_warn: float):
    """``(reach, thr)``: the hull's reach (its farthest point ``hull`` ``(H, 2)`` from the
    center [m]) and the threshold on a center's :func:`_walls_g` below which a wall box is
    within reach, ``(reach + d_warn + 1 um)^2``. A box at or beyond it has every hull point
    beyond ``d_warn`` (the distance is 1-Lipschitz; the micrometre covers rounding), where
    the clearance level is 0: :func:`rollout_costs` costs a sample's hull points against the
    boxes within reach only, and skips a sample with none."""
    reach = 0.0
    for hp in range(hull.shape[0]):
        reach = max(reach, math.sqrt(hull[hp, 0] * hull[hp, 0] + hull[hp, 1] * hull[hp, 1]))
    thr = reach + d_warn + 1e-6
    return reach, thr * thr


@numba.njit(inline="always", **JIT)
def _clearance_level(dmin: float, Q) -> float:
    """The clearance term's level for the hull's least clearance ``dmin`` [m] to the
    perceived walls: the paper's piecewise levels or their continuous version."""
    dw = Q[Q_DWARN]
    dc = Q[Q_DCRIT]
    # Branch-free, so the loop over near-wall samples vectorises.
    paper = Q[Q_PAPER]
    lw = Q[Q_LEVEL_WARN]
    ls = Q[Q_LEVEL_STEP]
    # The paper's levels: lw below d_warn, lw + ls (= clear_level_crit) below d_crit, else 0.
    level_paper = lw * (dmin < dw) + ls * (dmin < dc)
    # Continuous through the paper's levels: 0 at d_warn, lw at d_crit, lw + ls at contact.
    level_smooth = (lw * min(1.0, max(0.0, (dw - dmin) / (dw - dc)))
                    + ls * min(1.0, max(0.0, (dc - dmin) / dc)))
    return paper * level_paper + (1.0 - paper) * level_smooth


@numba.njit(inline="always", **JIT)
def _add_clearance_terms(k: int, dmin: float, W, Q, terms: np.ndarray) -> float:
    """Clearance and collision terms of sample ``k`` from its hull's least clearance
    ``dmin`` [m]; adds them into ``terms[:, k]`` and returns their sum."""
    c = W[T_CLEARANCE] * _clearance_level(dmin, Q)
    terms[T_CLEARANCE, k] += c
    hit = W[T_COLLISION] * (dmin <= 0.0)
    terms[T_COLLISION, k] += hit
    return c + hit


@numba.njit(inline="always", **JIT)
def _state_clearance_cost(k: int, x: float, y: float, cp: float, sp: float, dock,
                          hull: np.ndarray, B, W, Q, terms: np.ndarray) -> float:
    """Clearance and collision terms of sample ``k`` at world ``(x, y)``, heading
    ``(cp, sp)``: its hull points against the wall boxes ``B``."""
    px, py, cph, sph = _dock_frame(x, y, cp, sp, dock)
    return _add_clearance_terms(k, _hull_clearance(px, py, cph, sph, hull, B), W, Q, terms)


@numba.njit(**JIT)
def clearance_cost(k: int, x: float, y: float, cp: float, sp: float, dock: np.ndarray,
                   walls: np.ndarray, W: np.ndarray, Q: np.ndarray, hull: np.ndarray,
                   terms: np.ndarray) -> float:
    """One state's clearance and collision terms, as :func:`rollout_costs` costs them at a
    near-wall step: hull points ``hull`` ``(H, 2)`` (body frame) against the wall boxes
    ``walls`` ``(3, 4)`` (dock frame); adds into ``terms[:, k]``, returns the sum."""
    return _state_clearance_cost(k, x, y, cp, sp, dock, hull, _wall_tuple(walls), W, Q,
                                 terms)


@numba.njit(inline="always", **JIT)
def _obs_cell(nx: int, ny: int, x0: float, y0: float, h: float, px: float, py: float):
    """The cell of the obstacle field (``nx`` x ``ny`` points, origin ``(x0, y0)``, cell
    ``h``) that world ``(px, py)`` is read in: ``(inside, i, j, tx, ty)``, the point's lower
    left grid point ``(i, j)`` and its place in the cell (clamped onto the grid; ``inside``
    0 off it, else 1; also for a NaN point). Branch-free (the int32 conversions are packed on
    AVX2, where float64 -> int64 is not), so the loops over samples vectorise."""
    fx = (px - x0) / h
    fy = (py - y0) / h
    # an int, not a bool: numba's alias analysis takes a bool passed out of an inlined
    # function as a possible array alias, and one alias drops the prange body's no-alias
    # marking (rollout_costs)
    inside = np.int32((fx >= 0.0) & (fx <= np.float64(nx - 1)) & (fy >= 0.0)
                      & (fy <= np.float64(ny - 1)))
    cx = min(max(fx, 0.0), np.float64(nx) - 1.0)
    cy = min(max(fy, 0.0), np.float64(ny) - 1.0)
    i = min(max(np.int32(cx), np.int32(0)), np.int32(nx - 2))
    j = min(max(np.int32(cy), np.int32(0)), np.int32(ny - 2))
    return inside, i, j, cx - np.float64(i), cy - np.float64(j)


@numba.njit(inline="always", **JIT)
def _obs_read(obs: np.ndarray, x0: float, y0: float, h: float, px: float, py: float):
    """``(g, inside)``: the obstacle distance field ``obs`` ``(nx, ny)`` (world frame, origin
    ``(x0, y0)``, cell ``h``) read bilinearly at world ``(px, py)`` clamped onto the grid,
    and 1 when the point lies on the grid (else 0, also for a NaN point). Branch-free."""
    inside, i, j, tx, ty = _obs_cell(obs.shape[0], obs.shape[1], x0, y0, h, px, py)
    val = ((1.0 - tx) * (1.0 - ty) * obs[i, j] + tx * (1.0 - ty) * obs[i + 1, j]
           + (1.0 - tx) * ty * obs[i, j + 1] + tx * ty * obs[i + 1, j + 1])
    return val, inside


@numba.njit(inline="always", **JIT)
def _obs_lookup(obs: np.ndarray, x0: float, y0: float, h: float, cap: float, px: float,
                py: float) -> float:
    """The obstacle distance field read at world ``(px, py)`` (:func:`_obs_read`); ``cap``
    off the grid, as :meth:`mppidock.control.obstacles.ObstacleField.lookup` reads it."""
    val, inside = _obs_read(obs, x0, y0, h, px, py)
    return val if inside != 0 else cap


@numba.njit(inline="always", **JIT)
def _hull_point(x: float, y: float, c: float, s: float, bx: float, by: float):
    """World position of the body-frame hull point ``(bx, by)`` of a vessel at world
    ``(x, y)``, heading ``(c, s)`` (cos, sin)."""
    return x + c * bx - s * by, y + s * bx + c * by


@numba.njit(inline="always", **JIT)
def _read_rows(obs, x0, y0, h, PX, PY, q0, q1, VAL, INS, RI, RJ, TX, TY, V00, V10, V01,
               V11) -> None:
    """:func:`_obs_read` at the world points ``(PX[q], PY[q])``, ``q0 <= q < q1``: the
    clamped reads into ``VAL``, ``inside`` into ``INS``, in three loops over the points
    (``RI .. V11`` scratch): the cells and weights, the four corner values, the sums. The
    first and last vectorise; only the corner loads, which LLVM does not gather on every
    CPU, stay scalar, without the arithmetic around them (the same operations on the same
    numbers as :func:`_obs_read`). No array views here: one alias in the ``prange`` body
    would drop its no-alias marking."""
    nx = obs.shape[0]
    ny = obs.shape[1]
    for q in range(q0, q1):
        inside, i, j, tx, ty = _obs_cell(nx, ny, x0, y0, h, PX[q], PY[q])
        RI[q] = i
        RJ[q] = j
        TX[q] = tx
        TY[q] = ty
        INS[q] = inside
    for q in range(q0, q1):
        i = np.uint64(RI[q])
        j = np.uint64(RJ[q])
        V00[q] = obs[i, j]
        V10[q] = obs[i + np.uint64(1), j]
        V01[q] = obs[i, j + np.uint64(1)]
        V11[q] = obs[i + np.uint64(1), j + np.uint64(1)]
    for q in range(q0, q1):
        tx = TX[q]
        ty = TY[q]
        VAL[q] = ((1.0 - tx) * (1.0 - ty) * V00[q] + tx * (1.0 - ty) * V10[q]
                  + (1.0 - tx) * ty * V01[q] + tx * ty * V11[q])


@numba.njit(inline="always", **JIT)
def _hull_rows_min(OD, OG, obs, x0, y0, h, cap, OX, OY, OC, OS, hull, q0, q1, PX, PY, VAL,
                   INS, RI, RJ, TX, TY, V00, V10, V01, V11) -> None:
    """``OD[q]`` the least obstacle field value (:func:`_obs_lookup`) at the hull points of
    the vessel at world ``(OX, OY)``, heading ``(OC, OS)``, ``q0 <= q < q1``, and ``OG[q]``
    the least of the same reads clamped onto the grid (``g`` of :func:`_obs_read`): the
    points one hull point at a time (:func:`_read_rows`; ``PX .. V11`` scratch); the
    least of the same reads in any order is the same number."""
    for q in range(q0, q1):
        OD[q] = 1e18
        OG[q] = 1e18
    for hp in range(hull.shape[0]):
        bx = hull[hp, 0]
        by = hull[hp, 1]
        for q in range(q0, q1):
            PX[q], PY[q] = _hull_point(OX[q], OY[q], OC[q], OS[q], bx, by)
        _read_rows(obs, x0, y0, h, PX, PY, q0, q1, VAL, INS, RI, RJ, TX, TY, V00, V10, V01,
                   V11)
        for q in range(q0, q1):
            val = VAL[q]
            OD[q] = min(OD[q], val if INS[q] != 0 else cap)
            OG[q] = min(OG[q], val)


# The obstacle_clear step's Lipschitz factor for the field read clamped onto the grid: a
# bilinear interpolation of node values that differ by at most the node spacing (a
# distance field) changes by at most sqrt(2) m per m; 1.5 leaves 6 % for rounding (and the
# float32 grid), so the bounds built with it stay bounds.
OBS_LIPSCHITZ = 1.5
# [m] added to d_warn in the step's skip test: room for the rounding of the reads (~1e-15).
OBS_MARGIN = 1e-9


@numba.njit(inline="always", **JIT)
def _add_thrust_rate(applied: np.ndarray, f_prev: np.ndarray, w: float, costs: np.ndarray,
                     terms: np.ndarray) -> None:
    """Thrust-rate term of every sample: ``w sum_t sum_i (f_t,i - f_t-1,i)^2`` with
    ``f_-1 = f_prev`` ``(4,)``, the command applied before the call; adds into ``costs``
    and ``terms[T_THRUST_RATE]``."""
    T = applied.shape[1]
    K = applied.shape[2]
    acc = np.zeros(K)
    for i in range(4):
        for t in range(T):
            row = applied[i, t]
            if t == 0:
                b = f_prev[i]
                for k in range(K):
                    d = row[k] - b
                    acc[k] += d * d
            else:
                prev = applied[i, t - 1]
                for k in range(K):
                    d = row[k] - prev[k]
                    acc[k] += d * d
    for k in range(K):
        c = w * acc[k]
        terms[T_THRUST_RATE, k] += c
        costs[k] += c


@numba.njit(**JIT_SERIAL)
def _perturb_row(ut: float, ea: np.ndarray, eb: np.ndarray, f: float, sigma: float,
                 umin: float, umax: float, out: np.ndarray, ctrl: np.ndarray) -> None:
    """One thruster's step of :func:`perturb` for every sample: ``out`` ``(K,)`` the applied
    thrust from the knot noise ``ea``, ``eb`` (weights ``1 - f``, ``f``), ``ctrl`` ``(K,)``
    its control-cost sum. A function of its own (not inlined by numba): written inside
    :func:`perturb`'s loops, LLVM's run-time overlap check of these four arrays sent every
    row down the scalar loop (1.2 ns per value, at any K); here the row is vectorised
    (0.35 ns), with the same operations per value, so the same results bit for bit."""
    for k in range(out.shape[0]):
        val = min(umax, max(umin, ut + sigma * ((1.0 - f) * ea[k] + f * eb[k])))
        out[k] = val
        ctrl[k] += ut * (val - ut)


@numba.njit(**JIT_SERIAL)
def _rate_limit_row(prev: np.ndarray, first: bool, b0: float, max_step: float, ut: float,
                    out: np.ndarray, ctrl: np.ndarray) -> None:
    """:func:`perturb`'s thrust-rate limit of one thruster's step: ``out`` clamped to within
    ``max_step`` of ``prev`` (of ``b0`` at the first step), ``ctrl`` corrected. Its own
    function for the same reason as :func:`_perturb_row` (written in :func:`perturb`'s loop,
    it alone turned that row's vectorised loop back into the scalar one)."""
    for k in range(out.shape[0]):
        b = b0 if first else prev[k]
        val = min(b + max_step, max(b - max_step, out[k]))
        ctrl[k] += ut * (val - out[k])
        out[k] = val


def perturb(U: np.ndarray, eps: np.ndarray, sigma: float, umin: float, umax: float,
            null_sample: bool, zero_sample: bool, applied: np.ndarray,
            ctrl: np.ndarray, f_prev: np.ndarray, max_step: float) -> None:
    """Sampled thrust as applied: ``applied[:, :, k] = clip(U + sigma * interp(eps_k))``.

    ``U`` is ``(T, 4)``; ``eps`` ``(4, knots, K)`` standard normal noise at ``knots``
    instants spread evenly over the horizon, linearly interpolated in between
    (``knots == T``: white noise per step); ``applied`` ``(4, T, K)`` out. Sample 0 is the
    nominal itself when ``null_sample``, sample 1 all-zero thrust when ``zero_sample``.
    With a finite ``max_step`` [N] (``math.inf``: off) (the thrust-rate limit times dt,
    ``MPPIConfig.thrust_rate_limit``) each step's thrust is then clamped to within
    ``max_step`` of the step before (of ``f_prev`` ``(4,)``, the command applied before
    the call, at the first step), as a rate-limited thruster would apply it; the special
    samples too. ``ctrl[k] = sum_t U_t . (applied_t - U_t)`` (``K``,) out: the
    importance-sampling control-cost sum (the caller scales it by ``lambda gamma /
    sigma^2``).
    """
    # Two compiled loops, with and without the limit, chosen here in Python: with the
    # limit's row in the same loop nest, or both loops inlined into one compiled function,
    # LLVM sent the noise rows down their scalar loop again (see _perturb_row).
    if max_step < math.inf:
        _perturb_limited(U, eps, sigma, umin, umax, null_sample, zero_sample, applied, ctrl,
                         f_prev, max_step)
    else:
        _perturb_free(U, eps, sigma, umin, umax, null_sample, zero_sample, applied, ctrl)


@numba.njit(inline="always", **JIT_SERIAL)
def _thruster_step(U, eps, t, i, sigma, umin, umax, null_sample, zero_sample, applied, ctrl):
    """Thruster ``i``'s thrust at step ``t`` for every sample (noise between the step's two
    knots, :func:`_perturb_row`), then the special samples: 0 the nominal
    (``null_sample``), 1 zero thrust (``zero_sample``). Returns the nominal ``U[t, i]``."""
    nk = eps.shape[1]
    T = U.shape[0]
    if nk > 1 and T > 1:
        st = t * (nk - 1) / (T - 1)
        ja = min(int(st), nk - 2)
        f = np.float64(st - ja)  # (kernel32: a float32 weight)
    else:
        ja = 0
        f = 0.0
    jb = min(ja + 1, nk - 1)
    ut = U[t, i]
    out = applied[i, t]
    _perturb_row(ut, eps[i, ja], eps[i, jb], f, sigma, umin, umax, out, ctrl)
    if null_sample:
        val = min(umax, max(umin, ut))
        ctrl[0] += ut * (val - ut) - ut * (out[0] - ut)
        out[0] = val
    if zero_sample and out.shape[0] > 1:
        val = min(umax, max(umin, 0.0))
        ctrl[1] += ut * (val - ut) - ut * (out[1] - ut)
        out[1] = val
    return ut


@numba.njit(**JIT_SERIAL)
def _perturb_free(U, eps, sigma, umin, umax, null_sample, zero_sample, applied, ctrl):
    """:func:`perturb` without a thrust-rate limit."""
    ctrl[:] = 0.0
    for t in range(U.shape[0]):
        for i in range(4):
            _thruster_step(U, eps, t, i, sigma, umin, umax, null_sample, zero_sample, applied,
                           ctrl)


@numba.njit(**JIT_SERIAL)
def _perturb_limited(U, eps, sigma, umin, umax, null_sample, zero_sample, applied, ctrl,
                     f_prev, max_step):
    """:func:`perturb` with the thrust-rate limit ``max_step`` [N per step]."""
    ctrl[:] = 0.0
    for t in range(U.shape[0]):
        for i in range(4):
            ut = _thruster_step(U, eps, t, i, sigma, umin, umax, null_sample, zero_sample,
                                applied, ctrl)
            prev = applied[i, t - 1] if t > 0 else applied[i, t]
            _rate_limit_row(prev, t == 0, f_prev[i], max_step, ut, applied[i, t], ctrl)


@numba.njit(inline="always", **JIT)
def _increment(c: float, sn: float, u: float, v: float, r: float, a0: float, a1: float,
               a2: float, a3: float, p: np.ndarray, w: np.ndarray, dt: float, h2: float,
               s6: float, integrator: int):
    """One rollout step's state increment ``(dx, dy, dpsi, du, dv, dr)`` from heading
    ``(c, sn)`` (cos, sin) and velocities ``u, v, r`` under thrust ``a0..a3``: forward Euler
    or RK4 (``h2 = dt / 2``, ``s6 = dt / 6``) through :data:`fossen_rhs_jit`."""
    # One return statement: numba's alias analysis takes the variable that two inlined
    # returns assign as a possible array alias, and a parallel loop with any alias loses
    # the no-alias marking its vectorised field reads need (rollout_costs).
    if integrator == INTEG_EULER:
        d0, d1, d2, d3, d4, d5 = fossen_rhs_jit(c, sn, u, v, r, a0, a1, a2, a3, p, w)
        e0 = dt * d0
        e1 = dt * d1
        e2 = dt * d2
        e3 = dt * d3
        e4 = dt * d4
        e5 = dt * d5
    else:
        k1 = fossen_rhs_jit(c, sn, u, v, r, a0, a1, a2, a3, p, w)
        c2, s2 = rotate(c, sn, h2 * k1[2])
        k2 = fossen_rhs_jit(c2, s2, u + h2 * k1[3], v + h2 * k1[4], r + h2 * k1[5],
                            a0, a1, a2, a3, p, w)
        c3, s3 = rotate(c, sn, h2 * k2[2])
        k3 = fossen_rhs_jit(c3, s3, u + h2 * k2[3], v + h2 * k2[4], r + h2 * k2[5],
                            a0, a1, a2, a3, p, w)
        c4, s4 = rotate(c, sn, dt * k3[2])
        k4 = fossen_rhs_jit(c4, s4, u + dt * k3[3], v + dt * k3[4], r + dt * k3[5],
                            a0, a1, a2, a3, p, w)
        e0 = s6 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
        e1 = s6 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
        e2 = s6 * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2])
        e3 = s6 * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3])
        e4 = s6 * (k1[4] + 2.0 * k2[4] + 2.0 * k3[4] + k4[4])
        e5 = s6 * (k1[5] + 2.0 * k2[5] + 2.0 * k3[5] + k4[5])
    return e0, e1, e2, e3, e4, e5


@numba.njit(inline="always", **JIT)
def _advance(k: int, X, Y, P, C, S, Uu, Vv, R, a0: float, a1: float, a2: float, a3: float,
             p: np.ndarray, w: np.ndarray, dt: float, h2: float, s6: float, integrator: int):
    """Sample ``k``'s state (the arrays ``X .. R``) one rollout step on under thrust
    ``a0 .. a3`` [N]; returns its new position."""
    c = C[k]
    sn = S[k]
    u = Uu[k]
    v = Vv[k]
    r = R[k]
    dx, dy, dpsi, du, dv, dr = _increment(c, sn, u, v, r, a0, a1, a2, a3, p, w,
                                          dt, h2, s6, integrator)
    x = X[k] + dx
    y = Y[k] + dy
    # The series is valid for |dpsi| <= 1 (a no-op clamp for any sane step); a sample
    # spinning faster (forward Euler can drive r to tens of rad/s) would otherwise grow
    # (cos, sin) without bound and turn the heading terms (1 - cos) hugely negative, so
    # that a diverged rollout won the weighting.
    c, sn = rotate(c, sn, min(1.0, max(-1.0, dpsi)))
    X[k] = x
    Y[k] = y
    P[k] = P[k] + dpsi
    C[k] = c
    S[k] = sn
    Uu[k] = u + du
    Vv[k] = v + dv
    R[k] = r + dr
    return x, y


# Samples per block of rollout_costs: a block's state and per-term sums stay in the
# first-level cache for the whole horizon. 128 rather than 64: the obstacle_clear step's
# dozen short loops a step cost less per sample over longer lists (a call with the obstacle
# map ~8 % faster, at a wall end ~4 %, the same results: docs/costs.md "Speed round 11");
# 1024 / 128 = 8 blocks still share out over MPPIConfig.threads.
BLOCK = 128


@numba.njit(parallel=True, **JIT)
def rollout_costs(x0: np.ndarray, applied: np.ndarray, f_prev: np.ndarray, p: np.ndarray,
                  w: np.ndarray, dt: float, integrator: int, dock: np.ndarray,
                  data: np.ndarray, meta: np.ndarray, W: np.ndarray, Q: np.ndarray,
                  hull: np.ndarray, walls: np.ndarray, costs: np.ndarray, terms: np.ndarray,
                  traj: np.ndarray, store_traj: bool, obs: np.ndarray, obs_meta: np.ndarray,
                  has_obs: bool) -> None:
    """Roll out the ``K`` applied thrust sequences from ``x0`` and cost them.

    Parameters
    ----------
    x0 : (6,) start state.  applied : (4, T, K) thrust [N] (from :func:`perturb`).
    f_prev : (4,) the command [N] applied before this call (the thrust-rate term's start).
    p, w : model parameter and disturbance vectors (:mod:`mppidock.vessel.model`).
    data, meta : the cost field's cost-to-go ``(nx, ny)`` [m] and ``[x0, y0, h]``
    (:class:`mppidock.control.field.CostField`), read through :func:`ctg_descent`.
    hull : (H, 2) body-frame hull points.  walls : (3, 4) the perceived wall boxes in the
    dock frame (:func:`mppidock.control.field.wall_boxes`).
    costs : (K,) out, state costs (stage + terminal).  terms : (N_TERMS, K) out.
    traj : (3, T + 1, K) out, rollout poses when ``store_traj``.
    obs, obs_meta : the obstacle map's distance field ``(nx, ny)`` and ``[x0, y0, h, cap,
    gate]`` (the ``obstacle_clear`` step in the code), read only when ``has_obs``.
    The samples are independent: they are rolled out in blocks of :data:`BLOCK`, each
    through the whole horizon (one ``prange`` loop over the blocks, run on as many threads as
    ``numba.set_num_threads`` last set in the calling thread: the controller sets
    ``MPPIConfig.threads``); within a block, time is the outer loop and the loops over the
    block's samples inside vectorise.
    """
    T = applied.shape[1]
    K = applied.shape[2]
    if W.shape[0] != N_TERMS or Q.shape[0] != N_Q:
        raise ValueError("rollout_costs: W must have N_TERMS entries and Q N_Q")
    H = hull.shape[0]
    if H != 6:
        raise ValueError("rollout_costs: hull must be the six points of terms.hull_points")
    X = np.empty(K)
    Y = np.empty(K)
    P = np.empty(K)
    C = np.empty(K)
    S = np.empty(K)
    Uu = np.empty(K)
    Vv = np.empty(K)
    R = np.empty(K)
    GW = np.empty(K)  # the centers' _walls_g (the stage costs'), for the near-wall gate
    c0 = math.cos(x0[2])
    s0 = math.sin(x0[2])
    # Weights and settings as tuples: SSA values the compiler keeps in registers, instead
    # of memory it must reload after every store into ``terms`` (possible aliasing).
    W = to_fixed_tuple(W, N_TERMS)
    Q = to_fixed_tuple(Q, N_Q)
    dock = (dock[0], dock[1], dock[2], dock[3], dock[4])
    meta = (meta[0], meta[1], meta[2])
    B = _wall_tuple(walls)
    # Near-wall samples; dock-frame poses and least hull clearance (as d |d|) of all samples.
    NEAR = np.empty(K, dtype=np.int64)
    NPX = np.empty(K)
    NPY = np.empty(K)
    NC = np.empty(K)
    NS = np.empty(K)
    G = np.empty(K)
    # The obstacle map's field: [x0, y0, h, cap, gate] (see the obstacle_clear step below).
    ox0 = obs_meta[0]
    oy0 = obs_meta[1]
    oh = obs_meta[2]
    ocap = obs_meta[3]
    ogate = obs_meta[4]
    w_obs = W[T_OBSTACLE]
    D0 = np.empty(K)
    # the field reads' scratch (_read_rows): points, reads, weights, corner values, cells
    RX, RY, RV, RTX, RTY = np.empty(K), np.empty(K), np.empty(K), np.empty(K), np.empty(K)
    V00, V10, V01, V11 = np.empty(K), np.empty(K), np.empty(K), np.empty(K)
    RIN, RI, RJ = (np.empty(K, dtype=np.int32), np.empty(K, dtype=np.int32),
                   np.empty(K, dtype=np.int32))
    # The obstacle_clear step's refreshed samples' states, packed, their costs and least
    # reads (OD as read, OG clamped onto the grid); LB, a lower bound of each sample's OG,
    # and the pose where it was last lowered.
    OX, OY, OC, OS = np.empty(K), np.empty(K), np.empty(K), np.empty(K)
    OCOST, OD, OG, LB = np.empty(K), np.empty(K), np.empty(K), np.empty(K)
    LX, LY, LC, LS = np.empty(K), np.empty(K), np.empty(K), np.empty(K)
    # LB needs cap >= d_warn (off the grid a point reads cap): else it is never trusted.
    lb_skip = Q[Q_DWARN] + OBS_MARGIN if ocap >= Q[Q_DWARN] + OBS_MARGIN else math.inf
    # A sample's hull points are costed against the wall boxes within reach of them only:
    # a box whose distance from the center is at least the hull's reach (its farthest point
    # from the center) + d_warn has every point beyond d_warn (the distance is
    # 1-Lipschitz), so it cannot change a clearance below d_warn, and beyond d_warn the
    # level is 0 whichever box is nearest. (A micrometre of margin covers the rounding of
    # the distances and of the carried (cos, sin), whose norm stays within 1e-9 of 1.) A
    # sample with no box within reach (its center's exact _walls_g, from the stage cost, at
    # least thr) has every hull point beyond d_warn, level 0: the step skips it (the gate).
    reach, thr = near_wall_gate(hull, Q[Q_DWARN])
    lip_reach = OBS_LIPSCHITZ * reach  # the obstacle_clear step's bound
    paper = Q[Q_PAPER] > 0.5
    costs[:] = 0.0
    terms[:, :] = 0.0
    if W[T_THRUST_RATE] != 0.0:
        _add_thrust_rate(applied, f_prev, W[T_THRUST_RATE], costs, terms)
    h2 = 0.5 * dt
    s6 = dt / 6.0
    nblocks = (K + BLOCK - 1) // BLOCK
    Ku = np.uint64(K)
    for b in numba.prange(nblocks):
        # Unsigned sample indices: numba then emits no negative-index wraparound, which
        # would keep LLVM from vectorising the loops over a block's samples.
        k0 = np.uint64(b) * np.uint64(BLOCK)
        k1 = min(Ku, k0 + np.uint64(BLOCK))
        nb = np.int64(k1 - k0)
        for k in range(k0, k1):
            X[k] = x0[0]
            Y[k] = x0[1]
            P[k] = x0[2]
            C[k] = c0
            S[k] = s0
            Uu[k] = x0[3]
            Vv[k] = x0[4]
            R[k] = x0[5]
        if has_obs:
            for k in range(k0, k1):
                LB[k] = -math.inf
                LX[k] = x0[0]
                LY[k] = x0[1]
                LC[k] = c0
                LS[k] = s0
        if store_traj:
            for k in range(k0, k1):
                traj[0, 0, k] = x0[0]
                traj[1, 0, k] = x0[1]
                traj[2, 0, k] = x0[2]
        for t in range(T):
            for k in range(k0, k1):
                _advance(k, X, Y, P, C, S, Uu, Vv, R, applied[0, t, k], applied[1, t, k],
                         applied[2, t, k], applied[3, t, k], p, w, dt, h2, s6, integrator)
            if not paper:
                for k in range(k0, k1):
                    cost, gw = stage_geodesic(k, X[k], Y[k], C[k], S[k], Uu[k], Vv[k],
                                               R[k], dock, data, meta, W, Q, terms, B)
                    costs[k] += cost
                    GW[k] = gw
            else:
                for k in range(k0, k1):
                    cost, gw = stage_paper(k, X[k], Y[k], C[k], S[k], Uu[k], Vv[k], R[k],
                                            dock, data, meta, W, Q, terms, B)
                    costs[k] += cost
                    GW[k] = gw
            # Hull-point clearance (exact, to the perceived wall boxes) of the samples whose
            # center is within reach of a wall; every other sample's is >= d_warn, level 0.
            m = 0
            for k in range(k0, k1):
                if GW[k] < thr:
                    NEAR[k0 + np.uint64(m)] = k
                    m += 1
            if 0 < m and 8 * m < nb:  # a few: one by one
                for q in range(k0, k0 + np.uint64(m)):
                    k = NEAR[q]
                    px, py, cph, sph = _dock_frame(X[k], Y[k], C[k], S[k], dock)
                    costs[k] += _add_clearance_terms(
                        k, _hull_clearance_near(px, py, cph, sph, hull, B, thr), W, Q, terms)
            elif m > 0:  # many: all the block's samples, against the boxes within reach
                n0 = 0
                n1 = 0
                n2 = 0
                for k in range(k0, k1):
                    px, py, cph, sph = _dock_frame(X[k], Y[k], C[k], S[k], dock)
                    NPX[k] = px
                    NPY[k] = py
                    NC[k] = cph
                    NS[k] = sph
                    G[k] = 1e18
                    n0 += _box_g(px, py, B[0], B[1], B[2], B[3]) < thr
                    n1 += _box_g(px, py, B[4], B[5], B[6], B[7]) < thr
                    n2 += _box_g(px, py, B[8], B[9], B[10], B[11]) < thr
                if n0 > 0:
                    _box_min_rows(G, NPX, NPY, NC, NS, hull, k0, k1, B[0], B[1], B[2], B[3])
                if n1 > 0:
                    _box_min_rows(G, NPX, NPY, NC, NS, hull, k0, k1, B[4], B[5], B[6], B[7])
                if n2 > 0:
                    _box_min_rows(G, NPX, NPY, NC, NS, hull, k0, k1, B[8], B[9], B[10],
                                  B[11])
                for k in range(k0, k1):
                    costs[k] += _add_clearance_terms(k, _signed_sqrt(G[k]), W, Q, terms)
            # The obstacle_clear term: the clearance level at the hull points' least
            # obstacle field value, for the samples whose center reads below the gate
            # (obs_meta[4], sqrt(2) times the hull's center-to-corner radius + d_warn): the
            # bilinear field changes by at most sqrt(2) m per m, so every hull point of a
            # sample beyond it reads at least d_warn, level 0; its cost is exactly 0 whether
            # or not it is computed. A sample is read only when LB, a lower bound of its
            # hull points' least clamped read, is below d_warn: LB is lowered by
            # OBS_LIPSCHITZ times each step's largest hull point displacement (center
            # displacement + reach times the change of (cos, sin)) and raised again by each
            # read (center: its clamped read less OBS_LIPSCHITZ reach; hull points: their
            # least clamped read). Off the grid a point reads cap >= d_warn, so a sample
            # with LB >= d_warn has level 0 at every hull point: the same cost as reading
            # it.
            if has_obs:
                for k in range(k0, k1):
                    dx = X[k] - LX[k]
                    dy = Y[k] - LY[k]
                    dc = C[k] - LC[k]
                    ds = S[k] - LS[k]
                    LB[k] -= OBS_LIPSCHITZ * math.sqrt(dx * dx + dy * dy) + lip_reach * (
                        math.sqrt(dc * dc + ds * ds))
                    LX[k] = X[k]
                    LY[k] = Y[k]
                    LC[k] = C[k]
                    LS[k] = S[k]
                m = 0
                for k in range(k0, k1):
                    # Branch-free (the test mispredicted often: samples pass it in runs of a
                    # few): each k written at the next free place, kept there only when
                    # it is read (m moves on), the same list as the branch made.
                    q = k0 + np.uint64(m)
                    NEAR[q] = k
                    OX[q] = X[k]
                    OY[q] = Y[k]
                    m += LB[k] < lb_skip
                _read_rows(obs, ox0, oy0, oh, OX, OY, k0, k0 + np.uint64(m), RV, RIN, RI, RJ,
                           RTX, RTY, V00, V10, V01, V11)
                for q in range(k0, k0 + np.uint64(m)):
                    D0[q] = RV[q] if RIN[q] != 0 else ocap
                # The refreshed samples below the gate, packed, costed in loops over the
                # samples, and added back (the same sums as costing them one by one).
                n = 0
                for q in range(k0, k0 + np.uint64(m)):
                    k = NEAR[q]
                    LB[k] = RV[q] - lip_reach
                    d = k0 + np.uint64(n)  # (branch-free; d <= q: read already)
                    NEAR[d] = k
                    OX[d] = X[k]
                    OY[d] = Y[k]
                    OC[d] = C[k]
                    OS[d] = S[k]
                    n += D0[q] < ogate
                q1 = k0 + np.uint64(n)
                _hull_rows_min(OD, OG, obs, ox0, oy0, oh, ocap, OX, OY, OC, OS, hull, k0, q1,
                               RX, RY, RV, RIN, RI, RJ, RTX, RTY, V00, V10, V01, V11)
                for q in range(k0, q1):
                    OCOST[q] = w_obs * _clearance_level(OD[q], Q)
                for q in range(k0, q1):
                    k = NEAR[q]
                    terms[T_OBSTACLE, k] += OCOST[q]
                    costs[k] += OCOST[q]
                    LB[k] = max(LB[k], OG[q])
            if store_traj:
                for k in range(k0, k1):
                    traj[0, t + 1, k] = X[k]
                    traj[1, t + 1, k] = Y[k]
                    traj[2, t + 1, k] = P[k]
        for k in range(k0, k1):
            costs[k] += terminal_cost(k, X[k], Y[k], C[k], S[k], dock, data, meta, W, Q,
                                      terms)


@numba.njit(**JIT_SERIAL)
def lowest(costs: np.ndarray, order: np.ndarray) -> None:
    """``order`` ``(n,)`` the indices of the ``n`` lowest ``costs`` ``(K,)`` (``n <= K``,
    costs not NaN), lowest first, equal costs by index: ``np.argsort(costs)[:n]`` wherever
    the costs are distinct, as an insertion into the ``n`` best so far (``n`` ~ 20 of
    ``K`` ~ 1000 values: ~ n ln(K / n) insertions instead of a full sort)."""
    n = order.shape[0]
    best = np.empty(n)
    m = 0
    for k in range(costs.shape[0]):
        c = costs[k]
        if m == n and not c < best[n - 1]:
            continue
        q = m if m < n else n - 1  # the slot the new one opens (the worst drops out)
        while q > 0 and c < best[q - 1]:
            best[q] = best[q - 1]
            order[q] = order[q - 1]
            q -= 1
        best[q] = c
        order[q] = k
        m = min(m + 1, n)


@numba.njit(**JIT)
def rollout_poses(x0: np.ndarray, picked: np.ndarray, p: np.ndarray, w: np.ndarray,
                  dt: float, integrator: int, out: np.ndarray) -> None:
    """Poses ``(x, y, psi)`` of the thrust sequences ``picked`` ``(4, T, n)`` (a few
    samples' columns of the applied thrust, :func:`weighted_sequence`) rolled out from
    ``x0`` as :func:`rollout_costs` rolls them: ``out`` ``(n, T + 1, 3)`` (for plots: the
    controller keeps the best few). Time is the outer loop, so the CPU overlaps the samples'
    independent steps (each sample's arithmetic is the same as one sample at a time)."""
    T = picked.shape[1]
    n = picked.shape[2]
    h2 = 0.5 * dt
    s6 = dt / 6.0
    # Sample q's state (x, y, psi, cos, sin, u, v, r) in column q (so that the step is
    # _advance, the rollouts' own).
    st = np.empty((8, n))
    X, Y, P, C, S = st[0], st[1], st[2], st[3], st[4]
    Uu, Vv, R = st[5], st[6], st[7]
    start = np.array([x0[0], x0[1], x0[2], math.cos(x0[2]), math.sin(x0[2]), x0[3], x0[4],
                      x0[5]])
    for q in range(n):
        st[:, q] = start
        out[q, 0, :] = x0[:3]
    for t in range(T):
        for q in range(n):
            _advance(q, X, Y, P, C, S, Uu, Vv, R, picked[0, t, q], picked[1, t, q],
                     picked[2, t, q], picked[3, t, q], p, w, dt, h2, s6, integrator)
            out[q, t + 1, 0] = X[q]
            out[q, t + 1, 1] = Y[q]
            out[q, t + 1, 2] = P[q]


@numba.njit(**JIT_SERIAL)
def path_weights(costs: np.ndarray, lam: float, weights: np.ndarray) -> float:
    """``w_k = exp(-(S_k - S_min) / lam) / sum``; returns the effective sample size."""
    smin = costs.min()
    total = 0.0
    for k in range(costs.shape[0]):
        weights[k] = math.exp(-(costs[k] - smin) / lam)
        total += weights[k]
    sq = 0.0
    for k in range(costs.shape[0]):
        weights[k] /= total
        sq += weights[k] * weights[k]
    return 1.0 / sq


@numba.njit(**JIT_SERIAL)
def weighted_sequence(weights: np.ndarray, applied: np.ndarray, out: np.ndarray,
                      order: np.ndarray, picked: np.ndarray) -> None:
    """``out[t, i] = sum_k w_k applied[i, t, k]`` ``(T, 4)``; and the samples ``order``
    ``(n,)`` (n may be 0) copied into ``picked`` ``(4, T, n)`` on the way, while each row is
    in the first-level cache (``applied`` is larger than the second: read after the pass,
    each sample's 4 T values were 4 T cache misses)."""
    m, T, K = applied.shape
    n = order.shape[0]
    for t in range(T):
        for i in range(m):
            acc = 0.0
            row = applied[i, t]
            for k in range(K):
                acc += weights[k] * row[k]
            out[t, i] = acc
            for q in range(n):
                picked[i, t, q] = row[order[q]]


# The compiled functions a controller call runs in the default configuration (perturb itself
# is Python: it chooses between _perturb_free and _perturb_limited); sim/warmup.py reads
# their compiled signatures and numba cache. At MPPIConfig.precision float32 the first two
# are kernel32's (its ROLLOUT_KERNELS), the weighting stays this module's.
ROLLOUT_KERNELS = (rollout_costs, _perturb_free)
CALL_KERNELS = (*ROLLOUT_KERNELS, path_weights, weighted_sequence)
