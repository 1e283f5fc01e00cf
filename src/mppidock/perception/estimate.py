"""The dock estimate handed to the controller, frame changes, and finite-segment clearance.

World frame unless ``frame == "vessel"`` (see :meth:`DockEstimate.in_vessel_frame`, the paper's
"Transformation to World Frame" section run backwards). Walls are stored twice: as finite
segments ``[x0, y0, x1, y1]`` and in normal form ``[nx, ny, d]`` with ``n . p = d`` for every
point ``p`` on the line (unit ``n``).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from mppidock.config import DockConfig
from mppidock.world.frames import (
    entry_point_xy,
    rotation,
    transform_segments,
    wrap_angle,  # noqa: F401  (perception imports it from here)
    wrap_angle_scalar,  # the same numbers on one float
)
from mppidock.world.geometry import dock_wall_segments_local

STATUSES = ("none", "partial", "full")
WALL_LABELS = ("back", "side", "side_port", "side_starboard", "unknown")
FRAMES = ("world", "vessel")


def entry_point(center: np.ndarray, theta: float, entry_offset: float) -> np.ndarray:
    """``(2,)`` entry point ``center + entry_offset [cos(theta + pi), sin(theta + pi)]``
    (paper "Entry Point Estimation")."""
    c = np.asarray(center, dtype=float)
    return np.array(entry_point_xy(float(c[0]), float(c[1]), float(theta), entry_offset))


def _shape(a) -> tuple:
    """``np.shape(a)``, an array's own ``shape`` read directly (the validation below runs on
    every estimate: np.shape's dispatch was a large part of it)."""
    return a.shape if type(a) is np.ndarray else np.shape(a)


def _nan2() -> np.ndarray:
    return np.full(2, np.nan)


@dataclass(frozen=True)
class DockEstimate:
    """What perception knows about the berth.

    Attributes
    ----------
    status : str
        ``"none"`` (no dock), ``"partial"`` (fewer than three walls fitted) or ``"full"``.
    center : ndarray, shape (2,)
        Dock center [m] (``nan`` when ``status == "none"``).
    theta : float
        Direction into the berth, i.e. the docked heading [rad], in ``[-pi, pi)``.
    entry : ndarray, shape (2,)
        Entry point ``center + entry_offset [cos(theta + pi), sin(theta + pi)]`` [m] (paper).
    walls : ndarray, shape (W, 4)
        Fitted finite wall segments ``[x0, y0, x1, y1]`` [m]; for the robust chain these are
        wall center lines (the seen face shifted by half the wall thickness).
    wall_normals : ndarray, shape (W, 3)
        The same walls in normal form ``[nx, ny, d]``, ``n . p = d``, ``|n| = 1``; for the
        robust chain ``n`` points toward the sensor position of the scan that saw the wall.
    wall_labels : tuple of str
        Per wall: ``"back"``, ``"side_port"``, ``"side_starboard"``, ``"side"`` (paper chain:
        side of unknown hand) or ``"unknown"``.
    inliers : ndarray, shape (W,)
        Inlier points per wall fit.
    covariance : ndarray, shape (3, 3)
        Covariance of ``(cx, cy, theta)`` [m^2, m^2 rad, rad^2] given that the primary
        hypothesis is the right one (the robust chain's weighted least squares; the paper chain
        reports a fixed nominal figure). Undetermined directions carry large variances.
    quality : float
        Confidence in ``[0, 1]`` (share of the model's predicted beams that agree, lowered for
        missing walls and ambiguity; decays with age in the tracker).
    stamp : float
        Time [s] of the scan the estimate comes from.
    stale : bool
        The tracker is holding an estimate the latest scan did not update.
    age_s : float
        Seconds since the last scan that updated the estimate.
    hypotheses : tuple of (ndarray (2,), float)
        Alternative ``(center, theta)`` explaining the scan about as well (e.g. a wall seen
        alone), best first; the primary is not repeated. From the tracker: the other readings
        it keeps alive (none of them contradicted by the recent scans), until an unambiguous
        reading has been fused.
    berths : tuple of (ndarray (2,), float)
        Other berths of the nominal shape in view, ``(center, theta)``, that were not chosen
        because a ``prior`` asked for another (:class:`DockPerception`); empty without a
        prior.
    frame : str
        ``"world"`` or ``"vessel"`` (after :meth:`in_vessel_frame`).
    noise_sigma : float
        Range noise sigma [m] measured on the scan taken at ``noise_stamp`` (the latest the
        detector or tracker read; docs/perception.md, "Noise and missing returns"); ``nan``
        when that scan had too few returns, or from the paper chain. The controller's obstacle
        map reuses it for the same scan instead of measuring it again.
    noise_stamp : float
        Time [s] of the scan ``noise_sigma`` was measured on (``nan``: none).
    """

    status: str
    center: np.ndarray
    theta: float
    entry: np.ndarray
    walls: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    wall_normals: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    wall_labels: tuple[str, ...] = ()
    inliers: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    covariance: np.ndarray = field(default_factory=lambda: np.full((3, 3), np.nan))
    quality: float = 0.0
    stamp: float = 0.0
    stale: bool = False
    age_s: float = 0.0
    hypotheses: tuple = ()
    frame: str = "world"
    berths: tuple = ()
    noise_sigma: float = float("nan")
    noise_stamp: float = float("nan")

    def __post_init__(self) -> None:
        if self.status not in STATUSES:
            raise ValueError(f"status must be one of {STATUSES}, got {self.status!r}")
        if self.frame not in FRAMES:
            raise ValueError(f"frame must be one of {FRAMES}, got {self.frame!r}")
        shapes = {"center": (2,), "entry": (2,), "covariance": (3, 3)}
        for name, shape in shapes.items():
            if _shape(getattr(self, name)) != shape:
                raise ValueError(f"{name} must have shape {shape}, "
                                 f"got {np.shape(getattr(self, name))}")
        w = _shape(self.walls)
        if len(w) != 2 or w[1] != 4:
            raise ValueError(f"walls must have shape (W, 4), got {w}")
        if _shape(self.wall_normals) != (w[0], 3):
            raise ValueError(f"wall_normals must have shape ({w[0]}, 3), "
                             f"got {np.shape(self.wall_normals)}")
        if _shape(self.inliers) != (w[0],):
            raise ValueError(f"inliers must have shape ({w[0]},), got {np.shape(self.inliers)}")
        if len(self.wall_labels) != w[0]:
            raise ValueError(f"wall_labels must have {w[0]} entries, got {len(self.wall_labels)}")
        for lab in self.wall_labels:
            if lab not in WALL_LABELS:
                raise ValueError(f"wall label must be one of {WALL_LABELS}, got {lab!r}")

    # ------------------------------------------------------------------ constructors
    @staticmethod
    def none(stamp: float = 0.0) -> DockEstimate:
        """An estimate saying "no dock" (``nan`` center and heading)."""
        return DockEstimate(status="none", center=_nan2(), theta=float("nan"), entry=_nan2(),
                            stamp=float(stamp))

    @staticmethod
    def unchecked(**fields) -> DockEstimate:
        """A :class:`DockEstimate` of ``fields`` (the others at their defaults) made without
        ``__post_init__``'s checks: for the detector's and the tracker's own estimates, whose
        fields they build to the checked shapes and values (as :meth:`with_noise` takes a
        checked estimate's)."""
        out = object.__new__(DockEstimate)
        out.__dict__.update(_DEFAULTS)
        for name, factory in _FACTORIES:
            if name not in fields:
                out.__dict__[name] = factory()
        out.__dict__.update(fields)
        return out

    def with_noise(self, sigma: float, stamp: float) -> DockEstimate:
        """This estimate with ``noise_sigma`` / ``noise_stamp`` set (``dataclasses.replace``
        of those two floats; the other fields, validated already, are taken as they are)."""
        out = object.__new__(DockEstimate)
        out.__dict__.update(self.__dict__)
        out.__dict__["noise_sigma"] = float(sigma)
        out.__dict__["noise_stamp"] = float(stamp)
        return out

    # ------------------------------------------------------------------ views
    @property
    def pose(self) -> np.ndarray:
        """``(3,)`` ``[cx, cy, theta]``."""
        return np.array([self.center[0], self.center[1], self.theta])

    @property
    def detected(self) -> bool:
        """``status != "none"``."""
        return self.status != "none"

    def nominal_walls(self, dock: DockConfig) -> np.ndarray:
        """``(3, 4)`` the nominal U's wall center lines placed at ``(center, theta)``.

        Rows: starboard side wall, port side wall, back wall (as
        :func:`mppidock.world.geometry.dock_wall_segments_local`). Only ``dock``'s dimensions
        are used, never its pose. All ``nan`` when ``status == "none"``.
        """
        local = dock_wall_segments_local(dock)
        if not self.detected:
            return np.full((3, 4), np.nan)
        return transform_segments(local, self.center, self.theta)

    # ------------------------------------------------------------------ frames
    def in_vessel_frame(self, pose) -> DockEstimate:
        """The same estimate expressed in the vessel frame at world ``pose = (x, y, psi)``.

        Raises
        ------
        ValueError
            If ``pose`` is not a finite ``(3,)`` or the estimate is not in the world frame.
        """
        if self.frame != "world":
            raise ValueError("in_vessel_frame needs a world-frame estimate")
        p = _check_pose(pose)
        # frame at pose -> parent: p_w = R p_v + t, so p_v = R^T (p_w - t)
        rt = rotation(-p[2])
        t = -rt @ p[:2]
        return self._mapped(rt, t, -p[2], "vessel")

    def in_world_frame(self, pose) -> DockEstimate:
        """Inverse of :meth:`in_vessel_frame`: a vessel-frame estimate back in the world."""
        if self.frame != "vessel":
            raise ValueError("in_world_frame needs a vessel-frame estimate")
        p = _check_pose(pose)
        return self._mapped(rotation(p[2]), p[:2].copy(), p[2], "world")

    def _mapped(self, r: np.ndarray, t: np.ndarray, dyaw: float, frame: str) -> DockEstimate:
        """Apply ``p -> r p + t``, ``theta -> theta + dyaw`` to every field."""
        center = r @ self.center + t
        entry = r @ self.entry + t
        theta = float(wrap_angle(self.theta + dyaw)) if math.isfinite(self.theta) else self.theta
        walls = self.walls.reshape(-1, 2, 2) @ r.T + t
        walls = walls.reshape(-1, 4)
        n = self.wall_normals[:, :2] @ r.T
        d = self.wall_normals[:, 2] + n @ t
        normals = np.column_stack([n, d]).reshape(-1, 3)
        j = np.eye(3)
        j[:2, :2] = r
        cov = j @ self.covariance @ j.T
        hyps = tuple((r @ np.asarray(c, float) + t, float(wrap_angle(th + dyaw)))
                     for c, th in self.hypotheses)
        return DockEstimate(status=self.status, center=center, theta=theta, entry=entry,
                            walls=walls, wall_normals=normals, wall_labels=self.wall_labels,
                            inliers=self.inliers.copy(), covariance=cov, quality=self.quality,
                            stamp=self.stamp, stale=self.stale, age_s=self.age_s,
                            hypotheses=hyps, frame=frame,
                            berths=tuple((r @ np.asarray(c, float) + t,
                                          float(wrap_angle(th + dyaw)))
                                         for c, th in self.berths),
                            noise_sigma=self.noise_sigma, noise_stamp=self.noise_stamp)


# DockEstimate.unchecked's defaults: plain values, and the factories of the array fields
_DEFAULTS = {f.name: f.default for f in dataclasses.fields(DockEstimate)
             if f.default is not dataclasses.MISSING}
_FACTORIES = tuple((f.name, f.default_factory) for f in dataclasses.fields(DockEstimate)
                   if f.default_factory is not dataclasses.MISSING)


def _check_pose(pose) -> np.ndarray:
    p = np.asarray(pose, dtype=float)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise ValueError(f"pose must be a finite (3,) (x, y, psi), got {pose!r}")
    return p


def normal_form(segments: np.ndarray) -> np.ndarray:
    """``(W, 3)`` normal form ``[nx, ny, d]`` of ``(W, 4)`` segments (``n`` = left normal of
    ``p0 -> p1``; a zero-length segment gives ``nan``)."""
    s = np.asarray(segments, float).reshape(-1, 4)
    e = s[:, 2:] - s[:, :2]
    length = np.hypot(e[:, 0], e[:, 1])
    with np.errstate(invalid="ignore", divide="ignore"):
        n = np.column_stack([-e[:, 1], e[:, 0]]) / length[:, None]
    d = np.einsum("ij,ij->i", n, s[:, :2])
    return np.column_stack([n, d])


def _point_segment_dist(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distances from points to segments, broadcast: ``p (..., 2)``, ``a, b (..., 2)``."""
    e = b - a
    w = p - a
    ll = np.einsum("...k,...k->...", e, e)
    safe = np.where(ll > 0, ll, 1.0)
    t = np.clip(np.einsum("...k,...k->...", w, e) / safe, 0.0, 1.0)
    t = np.where(ll > 0, t, 0.0)
    q = w - t[..., None] * e
    return np.sqrt(np.einsum("...k,...k->...", q, q))


def _orient(a, b, c):
    return (b[..., 0] - a[..., 0]) * (c[..., 1] - a[..., 1]) - \
        (b[..., 1] - a[..., 1]) * (c[..., 0] - a[..., 0])


def _segments_touch(p0, p1, q0, q1) -> np.ndarray:
    """True where segments ``p0->p1`` and ``q0->q1`` (broadcast, ``(..., 2)``) cross or
    touch (collinear ones only when they overlap)."""
    o1, o2 = _orient(p0, p1, q0), _orient(p0, p1, q1)
    o3, o4 = _orient(q0, q1, p0), _orient(q0, q1, p1)
    collinear = (o1 == 0) & (o2 == 0)
    general = (o1 * o2 <= 0) & (o3 * o4 <= 0) & ~collinear
    lo_p, hi_p = np.minimum(p0, p1), np.maximum(p0, p1)
    lo_q, hi_q = np.minimum(q0, q1), np.maximum(q0, q1)
    overlap = np.all((lo_p <= hi_q) & (lo_q <= hi_p), axis=-1)
    return general | (collinear & overlap)


def clearance_to_segments(corners: np.ndarray, walls: np.ndarray):
    """Least distance [m] between a hull outline and finite wall segments.

    Exact distance between the closed polygon outline ``corners`` and the segments: the
    minimum over hull corners -> segments and segment ends -> hull edges, and 0 where a
    segment crosses or touches a hull edge. (The paper's formula uses infinite lines
    ``|m x0 - y0 + c| / sqrt(m^2 + 1)`` from the corners only; docs/perception.md.)
    Segments are wall center lines: subtract half the wall thickness for the face gap.

    Parameters
    ----------
    corners : ndarray, shape (4, 2) or (K, 4, 2)
        Hull polygon corners in order (any number of corners >= 2 works).
    walls : ndarray, shape (W, 4)
        Segments ``[x0, y0, x1, y1]``.

    Returns
    -------
    float or ndarray of shape (K,)
        ``inf`` when there are no walls. A segment lying wholly inside the hull counts as
        its distance to the outline (no penetration sign).

    Raises
    ------
    ValueError
        On wrong shapes or non-finite values.
    """
    c = np.asarray(corners, dtype=float)
    w = np.asarray(walls, dtype=float)
    if c.ndim not in (2, 3) or c.shape[-1] != 2 or c.shape[-2] < 2:
        raise ValueError(f"corners must have shape (4, 2) or (K, 4, 2), got {c.shape}")
    if w.ndim != 2 or w.shape[1] != 4:
        raise ValueError(f"walls must have shape (W, 4), got {w.shape}")
    if not (np.all(np.isfinite(c)) and np.all(np.isfinite(w))):
        raise ValueError("corners and walls must be finite")
    single = c.ndim == 2
    if single:
        c = c[None]
    if w.shape[0] == 0:
        out = np.full(c.shape[0], np.inf)
        return float(out[0]) if single else out
    a, b = w[None, None, :, :2], w[None, None, :, 2:]  # (1, 1, W, 2)
    e0 = c[:, :, None, :]  # (K, E, 1, 2) hull edge starts (= corners)
    e1 = np.roll(c, -1, axis=-2)[:, :, None, :]
    d_corner = _point_segment_dist(e0, a, b).min(axis=(1, 2))  # corners -> segments
    d_a = _point_segment_dist(a, e0, e1).min(axis=(1, 2))  # segment ends -> hull edges
    d_b = _point_segment_dist(b, e0, e1).min(axis=(1, 2))
    touch = _segments_touch(e0, e1, a, b).any(axis=(1, 2))
    out = np.where(touch, 0.0, np.minimum(d_corner, np.minimum(d_a, d_b)))
    return float(out[0]) if single else out


# Two dock readings closer than this are the same reading (detector alternatives, tracker
# modes, refuted poses).
SAME_CENTER = 0.5  # m
SAME_THETA = math.radians(15.0)  # rad


def same_reading(center_a, theta_a: float, center_b, theta_b: float) -> bool:
    """Whether two dock poses (world frame) are the same reading: centers within
    ``SAME_CENTER`` and headings within ``SAME_THETA``."""
    return (float(math.hypot(center_a[0] - center_b[0], center_a[1] - center_b[1]))
            <= SAME_CENTER and abs(wrap_angle_scalar(float(theta_a - theta_b))) <= SAME_THETA)


__all__ = ["DockEstimate", "clearance_to_segments", "entry_point", "normal_form",
           "same_reading",
           "wrap_angle", "STATUSES", "WALL_LABELS"]
