"""The tracker's modes: one reading of the dock kept alive, its Kalman filter and evidence.

:class:`~mppidock.perception.tracker.DockPerception` keeps up to ``track_max_modes`` of these
(docs/perception.md, tracking); this module holds the per-mode state, the filter's
measurement update and the clean-up of a measurement covariance before it is used.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mppidock.perception.estimate import DockEstimate, same_reading
from mppidock.world.frames import wrap_angle_scalar as wrap_scalar

# wrap_scalar: wrap_angle on one float, the same numbers (world/frames.py) at a fraction of
# the array version's cost

_VAR_FLOOR = np.array([0.01 ** 2, 0.01 ** 2, math.radians(0.1) ** 2])  # m^2, m^2, rad^2
_VAR_CAP = 1.0e4  # variance given to undetermined / non-finite entries
_EYE = np.eye(3)
_FLOOR = _VAR_FLOOR.tolist()


def sanitize(cov: np.ndarray) -> np.ndarray:
    """A symmetric positive-definite copy of a measurement covariance."""
    c = np.array(cov, dtype=float)
    if not np.all(np.isfinite(c)):
        c = np.where(np.isfinite(c), c, 0.0)
        bad = ~np.isfinite(np.diag(np.asarray(cov, float)))
        c[np.diag_indices(3)] = np.where(bad, _VAR_CAP, np.diag(c))
    # 0.5 (c + c.T) with the diagonal clipped to [_VAR_FLOOR, _VAR_CAP], on Python floats
    # (the same sums and products; the clip as np.clip's maximum then minimum of finite
    # numbers)
    a = c.tolist()
    rows = [[0.5 * (a[i][j] + a[j][i]) for j in range(3)] for i in range(3)]
    for i in range(3):
        rows[i][i] = min(max(rows[i][i], _FLOOR[i]), _VAR_CAP)
    c = np.array(rows)
    # keep it positive definite (the detector's c-theta cross terms are zero, so rarely needed)
    if _clearly_positive(c, rows):  # then the eigenvalues below are all > 0: nothing to repair
        return c
    w, v = np.linalg.eigh(c)
    if w.min() <= 0:
        c = (v * np.maximum(w, 1e-12)) @ v.T
    return c


def _clearly_positive(c: np.ndarray, rows=None) -> bool:
    """Whether the symmetric 3x3 ``c`` is positive definite by a margin no rounding of an
    eigenvalue solver can cross: every Gershgorin disc (diagonal minus the row's absolute
    off-diagonal sum) lies above ``1e-10`` times the largest absolute row sum, a bound on
    the spectral norm (solver errors are ~1e-15 of it)."""
    rows = c.tolist() if rows is None else rows  # (c's entries as Python floats)
    sums = [abs(a) + abs(b) + abs(e) for a, b, e in rows]
    bound = 1e-10 * max(sums)
    return all(2.0 * rows[i][i] - sums[i] > bound for i in range(3))


@dataclass(eq=False)
class Mode:
    """One reading of the dock kept alive: its filter and its evidence."""

    x: np.ndarray  # (3,) cx, cy, theta
    p: np.ndarray  # (3, 3)
    last: DockEstimate  # last measurement fused into it (walls, labels, quality)
    t_update: float  # stamp of that measurement
    full: bool = False  # a full measurement has been fused
    confirmed: bool = False  # an unambiguous measurement has been fused
    consistent: int = 0  # scans that showed it without contradicting it
    strikes: int = 0  # consecutive scans that contradicted it
    # consecutive scans that contradicted it while showing it (min_support supporting
    # beams): they see what it was read from and rule it out; a blind or empty scan does not
    refuting: int = 0
    # of the scans that showed it and another live reading (min_support supporting beams
    # each, neither contradicted) and on which one reading led (tracker._lead): how many
    # (compared) and on how many it led (top; uscore's score: support less weighted
    # contradictions), each scan's weight
    # fading by exp(-1 / track_evidence_scans) per such scan: the evidence that tells apart
    # readings a single scan cannot, from the recent views
    compared: float = 0.0
    top: float = 0.0

    def same(self, other: Mode) -> bool:
        return self.same_pose(other.x)

    def rival(self, other: Mode, reach: float) -> bool:
        """Whether ``other`` reads the same structure: its center nearer than ``reach`` [m]
        (two circumradii of the U: the two footprints overlap)."""
        return math.hypot(other.x[0] - self.x[0], other.x[1] - self.x[1]) < reach

    def same_pose(self, x: np.ndarray) -> bool:
        return same_reading(self.x, float(self.x[2]), x, float(x[2]))

    def correct(self, y: np.ndarray, s_inv: np.ndarray, meas: DockEstimate, t: float,
                unambiguous: bool) -> None:
        """Kalman measurement update with innovation ``y`` (heading wrapped) and inverse
        innovation covariance ``s_inv`` from ``meas`` at stamp ``t`` [s]; ``unambiguous``:
        the reading was the only one of its scan."""
        k = self.p @ s_inv
        self.x = self.x + k @ y
        self.x[2] = wrap_scalar(float(self.x[2]))
        p = (_EYE - k) @ self.p
        self.p = 0.5 * (p + p.T)
        self.last, self.t_update = meas, t
        self.full = self.full or meas.status == "full"
        self.confirmed = self.confirmed or unambiguous


def add_evidence(shown, lead, keep: float, reach: float) -> None:
    """One scan's evidence between the readings it shows: ``shown`` its ``(mode, score)``
    pairs (docs/perception.md, "Evidence across scans"). Each reading is compared with its
    rivals (:meth:`Mode.rival` within ``reach``) only: readings of two places (a berth and a
    moored boat 20 m nearer read as a U) are both consistent with the scan, and the nearer
    one scores more beams for being nearer, not for being right. Among a reading and its
    rivals the one whose score leads every other by ``lead(best)`` beams leads the scan; a
    tie tells them no more apart than a single scan does and adds nothing. Otherwise the
    reading's ``compared`` count gains one and its ``top`` count one if it led, both faded
    by ``keep`` first."""
    for m, _ in shown:
        rivals = [(k, score) for k, score in shown if k is m or m.rival(k, reach)]
        if len(rivals) < 2:
            continue
        best = max(score for _, score in rivals)
        leaders = [k for k, score in rivals if score > best - lead(best)]
        if len(leaders) > 1:
            continue
        m.compared = m.compared * keep + 1.0
        m.top = m.top * keep + (1.0 if leaders == [m] else 0.0)


__all__ = ["Mode", "add_evidence", "sanitize"]
