"""Control authority of a thruster set with some thrusters failed (docs/faults.md, "Abort").

With the thrust ``f`` (4,) confined to per-thruster limits ``lo <= f <= hi`` (a thruster
stuck at ``s``: ``lo = hi = s``; lost: ``lo = hi = 0``; reduced: its limits scaled), the
body force and moment the vessel can produce is the polytope ``{B f}``. Two questions
decide whether docking can go on, both linear programs (``scipy.optimize.linprog``):

* **Hold**: is ``B f = 0`` reachable? Without it the vessel cannot stand still: a net
  force or moment stays whatever the others do, and no berth can be held.
* **Authority**: how much force (moment) can it still produce along each body axis, in
  each direction, with the other two held at zero (``+X, -X, +Y, -Y, +N, -N``, N and N m)?

For one thruster ``i`` with every other one given, the values of ``i`` the others can
cancel form an interval (:func:`stuck_range`, the projection of a polytope), and the
*hold margin* of a stuck value ``s`` is its distance inside that interval
(:func:`hold_margin`, N; negative: beyond what the others can cancel). With this project's
layout (docs/model.md: surge pair ``a`` apart, sway pair ``b`` apart, +-6 N each) a surge
thruster stuck at any value within its limits is cancelled (the other surge thruster takes
``-s``, the sway pair the moment ``a s`` with ``-+ a s / b``), while a sway thruster stuck at
``s`` leaves the other sway thruster ``-s`` and a moment ``b s`` that only the surge pair's
``a (f0 - f1) / 2 <= 6 a`` can take: cancelled only for ``|s| <= 6 a / b = 3 N``.

Holding is not docking: the vessel must also *make way* to the berth. :func:`docking_need`
is the authority that takes (docs/faults.md, "Abort"): ``DOCKING_SPEED_MPS`` ahead and either
way sideways and ``DOCKING_YAW_RATE`` either way, against the linear damping
(``d11 U``, ``d22 U``, ``d33 r``); astern none (the damping brakes).

One implementation, used by the abort rule (``mppidock.sim.onboard``) and its tests.
"""

from __future__ import annotations

import dataclasses

import numpy as np

# the six directions of :func:`authority`, in order
DIRECTIONS = ("+X", "-X", "+Y", "-Y", "+N", "-N")
_AXES = (0, 0, 1, 1, 2, 2)
_SIGNS = (1.0, -1.0, 1.0, -1.0, 1.0, -1.0)
# m/s: the slowest way docking can still make: an approach of 10-15 m (docs/evaluation.md,
# the families' starts) within the 150 s episode limit needs 0.1 m/s on average. Three
# thrusters stuck-trimmed to less authority than this timed out 4-14 m from the berth
# (+X 0.05 and 0.24 N, +Y 0.65 N), while every one with more docked (+X >= 1.47 N,
# +-Y >= 1.81 N; docs/faults.md, "Abort")
DOCKING_SPEED_MPS = 0.1
DOCKING_YAW_RATE = 0.1  # rad/s: the same for turning onto the berth's heading


def docking_need(params) -> np.ndarray:
    """``(6,)`` the least authority along :data:`DIRECTIONS` docking needs [N, N m]:
    ``d11 U`` ahead (none astern), ``d22 U`` either way sideways, ``d33 r`` either way in
    yaw (``U = DOCKING_SPEED_MPS``, ``r = DOCKING_YAW_RATE``)."""
    u, r = DOCKING_SPEED_MPS, DOCKING_YAW_RATE
    return np.array([params.d11 * u, 0.0, params.d22 * u, params.d22 * u, params.d33 * r,
                     params.d33 * r])


def shortfall(auth: np.ndarray, need: np.ndarray) -> str | None:
    """The first direction where ``auth`` falls below ``need``, as text, else ``None``."""
    for k in range(len(DIRECTIONS)):
        if auth[k] < need[k]:
            unit = "N m" if _AXES[k] == 2 else "N"
            return (f"{DIRECTIONS[k]} authority {auth[k]:.2f} {unit} below the "
                    f"{need[k]:.2f} {unit} docking needs")
    return None


def _linprog(c, A_eq, b_eq, bounds):
    from scipy.optimize import linprog

    return linprog(c, A_eq=A_eq, b_eq=b_eq, bounds=bounds, method="highs")


def _bounds(lo, hi) -> list[tuple[float, float]]:
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    if lo.shape != hi.shape or np.any(lo > hi):
        raise ValueError(f"thrust limits lo {lo} and hi {hi}: expected lo <= hi, same shape")
    return list(zip(lo.tolist(), hi.tolist(), strict=True))


def can_hold(B: np.ndarray, lo, hi) -> bool:
    """Whether ``B f = 0`` is reachable with ``lo <= f <= hi`` (the vessel can stand still)."""
    B = np.asarray(B, float)
    res = _linprog(np.zeros(B.shape[1]), B, np.zeros(B.shape[0]), _bounds(lo, hi))
    return bool(res.status == 0)


def authority(B: np.ndarray, lo, hi) -> np.ndarray:
    """``(6,)`` the largest force [N] or moment [N m] along ``+X, -X, +Y, -Y, +N, -N``
    (:data:`DIRECTIONS`) with the other two axes at zero, within ``lo <= f <= hi``.

    ``max t`` subject to ``B f = t e``; ``t`` may come out negative (the vessel is pushed
    the other way whatever it does, so it cannot hold still) and is ``-inf`` where no ``f``
    puts the force on that axis alone. All six are ``>= 0`` exactly when :func:`can_hold`.
    """
    B = np.asarray(B, float)
    n_axes, n = B.shape
    out = np.empty(len(DIRECTIONS))
    bounds = _bounds(lo, hi) + [(None, None)]
    c = np.zeros(n + 1)
    c[-1] = -1.0  # maximise t
    for k, (axis, sign) in enumerate(zip(_AXES, _SIGNS, strict=True)):
        e = np.zeros(n_axes)
        e[axis] = sign
        A = np.hstack([B, -e[:, None]])
        res = _linprog(c, A, np.zeros(n_axes), bounds)
        out[k] = float(res.x[-1]) if res.status == 0 else -np.inf
    return out


def stuck_range(B: np.ndarray, lo, hi, i: int, vmin: float, vmax: float
                ) -> tuple[float, float] | None:
    """The values ``s`` in ``[vmin, vmax]`` of thruster ``i`` that the others, within
    ``lo, hi`` (``i``'s own entries ignored), cancel (``B f = 0`` with ``f_i = s``):
    ``(s_lo, s_hi)``, or ``None`` when not even one value can be held."""
    lo = np.array(lo, float)
    hi = np.array(hi, float)
    lo[i], hi[i] = vmin, vmax
    B = np.asarray(B, float)
    bounds = _bounds(lo, hi)
    ends = []
    for sign in (1.0, -1.0):
        c = np.zeros(B.shape[1])
        c[i] = sign  # minimise, then maximise, f_i
        res = _linprog(c, B, np.zeros(B.shape[0]), bounds)
        if res.status != 0:
            return None
        ends.append(float(res.x[i]))
    return ends[0], ends[1]


@dataclasses.dataclass(frozen=True)
class HoldMargin:
    """:func:`hold_margin`'s answer for thruster ``i`` stuck at ``value``."""

    value: float  # N, the stuck value
    range: tuple[float, float] | None  # N, the values the others cancel (None: none)
    margin: float  # N, distance of value inside range (negative: outside; -inf: no range)
    authority: np.ndarray  # (6,) :func:`authority` with i at value

    def describe(self, name: str) -> str:
        """One line for an abort reason or a log."""
        if self.range is None:
            return f"{name} stuck at {self.value:.2f} N: the others cannot hold any value"
        lo, hi = self.range
        txt = (f"{name} stuck at {self.value:.2f} N; the other thrusters cancel "
               f"{lo:.2f} to {hi:.2f} N (hold margin {self.margin:+.2f} N)")
        if self.margin >= 0:
            k = int(np.argmin(self.authority))
            txt += (f", least authority left {self.authority[k]:.2f} "
                    f"{'N m' if _AXES[k] == 2 else 'N'} along {DIRECTIONS[k]}")
        return txt


def hold_margin(B: np.ndarray, lo, hi, i: int, value: float, vmin: float,
                vmax: float) -> HoldMargin:
    """How far thruster ``i`` stuck at ``value`` is inside the range the others cancel
    (:func:`stuck_range`; ``lo, hi`` the others' limits, ``[vmin, vmax]`` ``i``'s own)."""
    rng = stuck_range(B, lo, hi, i, vmin, vmax)
    margin = -np.inf if rng is None else float(min(value - rng[0], rng[1] - value))
    lo2, hi2 = np.array(lo, float), np.array(hi, float)
    lo2[i] = hi2[i] = value
    return HoldMargin(float(value), rng, margin, authority(B, lo2, hi2))
