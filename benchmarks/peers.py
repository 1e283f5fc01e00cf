"""mppidock's controller beside pytorch_mppi on the same vessel model and cost, one core.

Run: ``.venv/bin/python benchmarks/peers.py [--repeats N] [--block N]`` after
``pip install -e '.[peers]'`` (torch, pytorch-mppi). Without the extra it prints one line and
exits 0.

pytorch_mppi (Zhong, Power et al., https://github.com/UM-ARM-Lab/pytorch_mppi) gets the same
problem as ``MPPIController.command``: the shared Fossen model
(:func:`mppidock.vessel.model.fossen_rhs`, forward Euler at dt = 0.1 s, mppidock's rollout
integrator) and the default docking cost (every term of :mod:`mppidock.control.terms` that
``CostConfig()`` weights: the geodesic cost-to-go read bilinearly from the same cost field,
the exact hull clearance to the perceived wall boxes, the speed limit ramp, arrival, hold,
terminal), ported to torch in float64 below. Before timing, the port is checked against
mppidock's numpy specification (:func:`mppidock.control.evaluate.stage_costs`,
:func:`~mppidock.control.evaluate.terminal_costs` and :func:`mppidock.vessel.model.integrate`)
on random states and thrusts, and the largest difference is printed. Both run K = 1024,
T = 50, lambda = 0.1, Sigma = 6 N^2, thrust clipped to +-6 N, from the approach state of
``benchmarks/mppi_step.py`` (3 m in front of the berth). What is not the same: each
library's own sampling (mppidock: noise at 10 knots, null and zero samples, adaptive
temperature, the smoothing stages; pytorch_mppi: white noise per step) - the per-call work
is dominated by the T x K rollouts and costs, which are.

One core: ``NUMBA_NUM_THREADS = OMP_NUM_THREADS = 1`` before import,
``torch.set_num_threads(1)``. Timed two ways: interleaved (the two calls alternate, call by
call, so both see the same machine load; the ratio to report on a shared machine) and in
blocks (``--block`` calls of one, then of the other, repeated: each keeps its caches warm,
closer to a controller running alone). Prints medians and the ratios; asserts nothing.
"""

from __future__ import annotations

import os

# "One core" (README, Benchmarks): must be set before numpy / numba / torch are imported.
os.environ["NUMBA_NUM_THREADS"] = "1"
os.environ["OMP_NUM_THREADS"] = "1"
os.environ["MKL_NUM_THREADS"] = "1"

import argparse  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

try:
    import pytorch_mppi  # noqa: E402
    import torch  # noqa: E402
except ImportError as exc:  # the optional extra is missing: skip with one line
    print(f"peers.py: skipped, the 'peers' extra is not installed ({exc.name} missing; "
          "pip install -e '.[peers]')")
    sys.exit(0)

from mppi_step import STATES, command_fn, dock_state  # noqa: E402

from mppidock.config import CostConfig, DockConfig, MPPIConfig, VesselParams  # noqa: E402
from mppidock.control.evaluate import stage_costs, terminal_costs  # noqa: E402
from mppidock.control.field import FLAT_GRADIENT, CostField, build_field  # noqa: E402
from mppidock.control.mppi import MPPIController  # noqa: E402
from mppidock.control.terms import TERM_INDEX, hull_points, weight_vector  # noqa: E402
from mppidock.vessel.model import (  # noqa: E402
    P_A,
    P_B,
    P_D11,
    P_D11Q,
    P_D22,
    P_D22Q,
    P_D33,
    P_D33Q,
    P_M11,
    P_M22,
    P_M33,
    W_FX,
    W_FY,
    W_N,
    W_VCX,
    W_VCY,
    integrate,
    param_vector,
)

DT = torch.float64


def _smoothstep(s):
    s = s.clamp(0.0, 1.0)
    return s * s * (3.0 - 2.0 * s)


def _wrap(a):
    """:func:`mppidock.world.frames.wrap_angle` in torch (``[-pi, pi)``)."""
    w = torch.remainder(a + math.pi, 2.0 * math.pi) - math.pi
    return w - 2.0 * math.pi * (w >= math.pi)


class TorchModel:
    """The vessel model and the docking cost in torch (float64), for one dock pose.

    ``dynamics(x (K, 6), f (K, 4))`` is one forward-Euler step of ``fossen_rhs`` (heading
    wrapped, as :func:`mppidock.vessel.model.integrate`); ``stage_terms`` / ``terminal`` the
    weighted per-term costs of :mod:`mppidock.control.evaluate` at ``(K, 6)`` states.
    """

    def __init__(self, vessel: VesselParams, cost: CostConfig, dock: DockConfig,
                 field: CostField, pose, dt: float, w=None, entrance_active: bool = True):
        if cost.formulation != "geodesic" or cost.w_thrust_rate != 0.0:
            raise ValueError("the port covers the geodesic cost without the thrust-rate term")
        self.p = [float(v) for v in param_vector(vessel)]
        self.w = [0.0] * 5 if w is None else [float(v) for v in w]
        self.dt = dt
        self.cost, self.dock = cost, dock
        self.W = weight_vector(cost)
        self.data = torch.tensor(field.data, dtype=DT)
        self.nx, self.ny = field.data.shape
        self.flat = self.data.reshape(-1)
        self.x0, self.y0, self.h = field.x0, field.y0, field.h
        self.walls = [tuple(float(v) for v in row) for row in field.walls]
        self.hull = [tuple(float(v) for v in row) for row in hull_points(vessel)]
        self.pose = [float(v) for v in pose]
        self.ct, self.st = math.cos(self.pose[2]), math.sin(self.pose[2])
        self.entrance = 1.0 if entrance_active else 0.0

    def dynamics(self, x, f):
        p, w = self.p, self.w
        psi, u, v, r = x[:, 2], x[:, 3], x[:, 4], x[:, 5]
        c, s = torch.cos(psi), torch.sin(psi)
        ucb = c * w[W_VCX] + s * w[W_VCY]
        vcb = -s * w[W_VCX] + c * w[W_VCY]
        ur, vr = u - ucb, v - vcb
        f0, f1, f2, f3 = f[:, 0], f[:, 1], f[:, 2], f[:, 3]
        tau_x = f0 + f1 + c * w[W_FX] + s * w[W_FY]
        tau_y = f2 + f3 - s * w[W_FX] + c * w[W_FY]
        tau_n = 0.5 * p[P_A] * (f0 - f1) + 0.5 * p[P_B] * (f2 - f3) + w[W_N]
        m11, m22 = p[P_M11], p[P_M22]
        ur_dot = (tau_x + m22 * vr * r - (p[P_D11] + p[P_D11Q] * ur.abs()) * ur) / m11
        vr_dot = (tau_y - m11 * ur * r - (p[P_D22] + p[P_D22Q] * vr.abs()) * vr) / m22
        r_dot = (tau_n - (m22 - m11) * ur * vr - (p[P_D33] + p[P_D33Q] * r.abs()) * r) / p[P_M33]
        d = torch.stack([c * u - s * v, s * u + c * v, r, ur_dot + r * vcb, vr_dot - r * ucb,
                         r_dot], dim=1)
        out = x + self.dt * d
        return torch.cat([out[:, :2], _wrap(out[:, 2:3]), out[:, 3:]], dim=1)

    def _frame(self, x):
        dx, dy = x[:, 0] - self.pose[0], x[:, 1] - self.pose[1]
        return (self.ct * dx + self.st * dy, -self.st * dx + self.ct * dy,
                _wrap(x[:, 2] - self.pose[2]))

    def _lookup(self, px, py):
        """:meth:`CostField.lookup` (bilinear, clamped, off-grid distance added to ctg; the
        descent direction against the bilinear gradient of the cell)."""
        fx, fy = (px - self.x0) / self.h, (py - self.y0) / self.h
        cx = fx.clamp(0.0, self.nx - 1.000001)
        cy = fy.clamp(0.0, self.ny - 1.000001)
        extra = torch.hypot((fx - cx) * self.h, (fy - cy) * self.h)
        i = torch.nan_to_num(cx).long().clamp(max=self.nx - 2)
        j = torch.nan_to_num(cy).long().clamp(max=self.ny - 2)
        tx, ty = cx - i, cy - j
        k = i * self.ny + j
        d = self.flat
        c00, c10, c01, c11 = d[k], d[k + self.ny], d[k + 1], d[k + self.ny + 1]
        g = ((1.0 - tx) * (1.0 - ty) * c00 + tx * (1.0 - ty) * c10
             + (1.0 - tx) * ty * c01 + tx * ty * c11) + extra
        gx = (1.0 - ty) * (c10 - c00) + ty * (c11 - c01)
        gy = (1.0 - tx) * (c01 - c00) + tx * (c11 - c10)
        norm = torch.sqrt(gx * gx + gy * gy)
        inv = torch.where(norm > FLAT_GRADIENT * self.h, -1.0 / norm, torch.zeros_like(norm))
        return g, gx * inv, gy * inv

    def _dmin(self, px, py, hd):
        c, s = torch.cos(hd), torch.sin(hd)
        best = None
        for hx, hy in self.hull:
            qx0 = px + c * hx - s * hy
            qy0 = py + s * hx + c * hy
            for mx, my, bx, by in self.walls:
                qx = (qx0 - mx).abs() - bx
                qy = (qy0 - my).abs() - by
                d = (torch.hypot(qx.clamp(min=0.0), qy.clamp(min=0.0))
                     + torch.maximum(qx, qy).clamp(max=0.0))
                best = d if best is None else torch.minimum(best, d)
        return best

    def stage_terms(self, x):
        """``(K, N_TERMS)`` weighted stage terms (the columns of ``stage_costs``)."""
        c, dk, W, T = self.cost, self.dock, self.W, TERM_INDEX
        px, py, hd = self._frame(x)
        u, v, r = x[:, 3], x[:, 4], x[:, 5]
        ctg, dirx, diry = self._lookup(px, py)
        de = torch.hypot(px, py)
        out = torch.zeros(x.shape[0], len(W), dtype=DT)
        out[:, T["dock_goal"]] = W[T["dock_goal"]] * ctg
        speed = torch.hypot(u, v)
        if c.speed_penalty == "paper":
            spd = (speed - c.v_max) ** 2
        else:
            vfar = max(c.v_max_far, c.v_max)
            vlim = c.v_max + (vfar - c.v_max) * _smoothstep(
                (de - dk.safety_zone - c.speed_ramp_offset) / c.speed_ramp_length)
            spd = (speed - vlim).clamp(min=0.0) ** 2
        out[:, T["velocity"]] = W[T["velocity"]] * (
            c.w_back * (-u).clamp(min=0.0) + c.w_lat * v * v + c.w_rot * r * r
            + c.w_max_speed * spd)
        blend = _smoothstep(1.0 - ctg / c.blend_radius)
        ch, sh = torch.cos(hd), torch.sin(hd)
        out[:, T["dock_heading"]] = W[T["dock_heading"]] * (1.0 - blend) * 2.0 * (
            1.0 - (ch * dirx + sh * diry))
        out[:, T["goal_ori"]] = W[T["goal_ori"]] * blend * 2.0 * (1.0 - ch)
        dmin = self._dmin(px, py, hd)
        dc, dw, lw, lc = c.d_crit, c.d_warn, c.clear_level_warn, c.clear_level_crit
        level = (lw * ((dw - dmin) / (dw - dc)).clamp(0.0, 1.0)
                 + (lc - lw) * ((dc - dmin) / dc).clamp(0.0, 1.0))
        out[:, T["dock_clear"]] = W[T["dock_clear"]] * level
        out[:, T["dock_entrance"]] = W[T["dock_entrance"]] * self.entrance * torch.hypot(
            px + dk.entry_offset, py)
        out[:, T["collision"]] = W[T["collision"]] * (dmin <= 0.0).to(DT)
        out[:, T["arrival"]] = W[T["arrival"]] * _smoothstep(1.0 - de / c.arrival_radius) * (
            u * u + v * v + r * r)
        rh = c.hold_radius
        out[:, T["hold"]] = W[T["hold"]] * (torch.clamp(de, max=rh) ** 2 + _smoothstep(
            1.0 - de / rh) * 2.0 * (1.0 - ch))
        return out

    def running_cost(self, x, f):
        return self.stage_terms(x).sum(dim=1)

    def terminal_ctg(self, x):
        px, py, _ = self._frame(x)
        return self.W[TERM_INDEX["terminal"]] * self._lookup(px, py)[0]

    def terminal_cost(self, states, actions):
        """pytorch_mppi's terminal cost: ``states`` ``(M, K, T, 6)``."""
        return self.terminal_ctg(states[0, :, -1, :])


def check_port(vessel, cost, dock, field, n: int = 4096, seed: int = 0) -> tuple[float, float]:
    """Largest absolute difference of the torch dynamics and cost terms from mppidock's
    numpy specification, on ``n`` random states (dock frame within 25 m, every heading,
    speeds to 1.5 m/s) and thrusts, under a current and wind: ``(dynamics, cost terms,
    cost terms relative to max(1, |term|))`` (the speed term reaches ~1e4)."""
    rng = np.random.default_rng(seed)
    pose = np.array([3.0, -4.0, 0.7])
    loc = np.column_stack([rng.uniform(-25, 25, n), rng.uniform(-25, 25, n)])
    loc[: n // 2] = rng.uniform(-4, 4, (n // 2, 2))  # half near the walls and the berth
    c, s = math.cos(pose[2]), math.sin(pose[2])
    X = np.column_stack([pose[0] + c * loc[:, 0] - s * loc[:, 1],
                         pose[1] + s * loc[:, 0] + c * loc[:, 1],
                         rng.uniform(-math.pi, math.pi, n), rng.uniform(-1.5, 1.5, (n, 3))])
    F = rng.uniform(-6, 6, (n, 4))
    w = np.array([0.1, -0.05, 0.5, -0.3, 0.05])
    diff_dyn = diff_cost = diff_rel = 0.0
    for active in (True, False):
        m = TorchModel(vessel, cost, dock, field, pose, 0.1, w, active)
        xt = torch.tensor(X, dtype=DT)
        nxt = m.dynamics(xt, torch.tensor(F, dtype=DT)).numpy()
        ref = integrate(X, F, param_vector(vessel), w, 0.1, "euler", 1)
        d = np.abs(nxt - ref)
        d[:, 2] = np.abs(np.remainder(nxt[:, 2] - ref[:, 2] + math.pi, 2 * math.pi) - math.pi)
        diff_dyn = max(diff_dyn, float(d.max()))
        want = stage_costs(X, pose, cost, dock, vessel, field, entrance_active=active)
        got = m.stage_terms(xt).numpy()
        tw = terminal_costs(X, pose, cost, dock, vessel, field)[:, TERM_INDEX["terminal"]]
        for g, r in ((got, want), (m.terminal_ctg(xt).numpy(), tw)):
            diff_cost = max(diff_cost, float(np.abs(g - r).max()))
            diff_rel = max(diff_rel, float((np.abs(g - r) / np.maximum(1.0, np.abs(r))).max()))
    return diff_dyn, diff_cost, diff_rel


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=100, help="timed calls of each (default 100)")
    ap.add_argument("--block", type=int, default=20, help="calls per block (default 20)")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    vessel, cost, dock = VesselParams(), CostConfig(), DockConfig()
    field = build_field(dock, cost)
    dyn, cst, rel = check_port(vessel, cost, dock, field)
    print(f"torch port vs mppidock's numpy specification (4096 random states x 2 entrance "
          f"settings, current and wind): max |diff| dynamics {dyn:.2e}, cost terms {cst:.2e} "
          f"(relative {rel:.2e})")
    import importlib.metadata as md

    print(f"pytorch_mppi {md.version('pytorch-mppi')}, torch {torch.__version__}, "
          f"{torch.get_num_threads()} torch thread, NUMBA_NUM_THREADS=1")
    label = "approach (-2.97, 0.4)"
    sx, sy, speed, _target = STATES[label]
    x = dock_state(dock, sx, sy, speed)
    cfg = MPPIConfig(samples=1024, horizon=50)
    ctl = MPPIController(vessel, cfg, cost, dock, np.random.default_rng(1))
    ours = command_fn(ctl, x, dock.pose)
    d_goal = math.hypot(x[0] - dock.pose[0], x[1] - dock.pose[1])
    entry = np.asarray(dock.pose[:2]) - dock.entry_offset * np.array(
        [math.cos(dock.yaw), math.sin(dock.yaw)])
    active = math.hypot(x[0] - entry[0], x[1] - entry[1]) > cost.entrance_radius
    model = TorchModel(vessel, cost, dock, field, dock.pose, cfg.dt, None, active)
    torch.manual_seed(1)
    peer = pytorch_mppi.MPPI(
        model.dynamics, model.running_cost, 6,
        noise_sigma=torch.eye(4, dtype=DT) * cfg.noise_variance, num_samples=cfg.samples,
        horizon=cfg.horizon, device="cpu", terminal_state_cost=model.terminal_cost,
        lambda_=cfg.temperature, u_min=torch.full((4,), vessel.thrust_min, dtype=DT),
        u_max=torch.full((4,), vessel.thrust_max, dtype=DT))
    xt = torch.tensor(x, dtype=DT)

    def theirs():
        return peer.command(xt)

    print(f"state: {label}, {d_goal:.2f} m from the dock center; K={cfg.samples} "
          f"T={cfg.horizon}")
    for _ in range(10):  # warm up (numba compiled, caches, the nominal sequences)
        ours()
        theirs()
    a, b = np.empty(args.repeats), np.empty(args.repeats)
    for i in range(args.repeats):  # interleaved, call by call
        t0 = time.perf_counter()
        ours()
        t1 = time.perf_counter()
        theirs()
        a[i], b[i] = t1 - t0, time.perf_counter() - t1
    ma, mb = np.median(a) * 1e3, np.median(b) * 1e3
    ratios = b / a
    print(f"interleaved ({args.repeats} calls each): mppidock median {ma:.3f} ms, "
          f"pytorch_mppi median {mb:.3f} ms, ratio {mb / ma:.1f}x (median of per-pair "
          f"ratios {np.median(ratios):.1f}x)")
    blocks = max(1, args.repeats // args.block)
    ba, bb = [], []
    for _ in range(blocks):  # in blocks
        for fn, out in ((ours, ba), (theirs, bb)):
            for _ in range(args.block):
                t0 = time.perf_counter()
                fn()
                out.append(time.perf_counter() - t0)
    ma, mb = np.median(ba) * 1e3, np.median(bb) * 1e3
    print(f"blocks ({blocks} x {args.block} calls each): mppidock median {ma:.3f} ms, "
          f"pytorch_mppi median {mb:.3f} ms, ratio {mb / ma:.1f}x")
    print("on a shared machine compare the ratios (interleaved first), not the times")
    return 0


if __name__ == "__main__":
    sys.exit(main())
