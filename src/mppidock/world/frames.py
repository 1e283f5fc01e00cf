"""Angles and frames: the one home of ``wrap_angle`` (numpy and compiled), the 2D rotation
and the pose compositions every module uses (points, segments, poses between a frame and its
parent).

Conventions (docs/model.md): the world frame is x east, y north, angles counter-clockwise
from +x in radians; a pose is ``(x, y, yaw)``.
"""

from __future__ import annotations

import math

import numpy as np


def wrap_angle(a):
    """Wrap angle(s) [rad] to ``[-pi, pi)`` (a float or an array; an array keeps its shape)."""
    w = (np.asarray(a, dtype=float) + np.pi) % (2.0 * np.pi) - np.pi
    # Just below -pi the modulo rounds up to 2 pi, giving +pi: map that onto -pi.
    return w - 2.0 * np.pi * (w >= np.pi)


def _wrap_angle_scalar(a: float) -> float:
    """Scalar :func:`wrap_angle` (the same numbers); compiled as :data:`wrap_angle_jit`."""
    w = (a + math.pi) % (2.0 * math.pi) - math.pi
    if w >= math.pi:
        w -= 2.0 * math.pi
    return w


# The scalar wrap for Python callers on one angle (a float; no numpy call overhead).
wrap_angle_scalar = _wrap_angle_scalar

_JIT = {}


def __getattr__(name: str):
    """``wrap_angle_jit``, the numba-compiled :func:`_wrap_angle_scalar` for compiled code,
    made on first use: importing this module does not import numba (0.5-1 s), so the
    commands that never compile anything (``mppidock config``, ``--help``) start fast."""
    if name == "wrap_angle_jit":
        if not _JIT:
            import numba

            _JIT["f"] = numba.njit(cache=True, inline="always")(_wrap_angle_scalar)
        return _JIT["f"]
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def entry_point_xy(x: float, y: float, yaw: float, offset: float) -> tuple[float, float]:
    """The berth's entry point [m]: ``offset`` out from the dock center ``(x, y)`` through
    its open face, ``(x, y) + offset (cos(yaw + pi), sin(yaw + pi))`` for a dock heading
    ``yaw`` [rad] (the paper's "Entry Point Estimation"; docs/costs.md). The one formula
    the world, the dock estimates and the controller's entrance test use."""
    a = yaw + math.pi
    return x + offset * math.cos(a), y + offset * math.sin(a)


def rotation(yaw: float) -> np.ndarray:
    """``(2, 2)`` rotation matrix for ``yaw`` [rad]."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s], [s, c]])


def transform_points(points: np.ndarray, pose) -> np.ndarray:
    """Map ``(N, 2)`` points from a frame at ``pose = (x, y, yaw)`` into its parent frame."""
    pose = np.asarray(pose, dtype=float)
    return np.asarray(points, dtype=float) @ rotation(pose[2]).T + pose[:2]


def inverse_transform_points(points: np.ndarray, pose) -> np.ndarray:
    """Map ``(N, 2)`` parent-frame points into the frame at ``pose = (x, y, yaw)``."""
    pose = np.asarray(pose, dtype=float)
    return (np.asarray(points, dtype=float) - pose[:2]) @ rotation(pose[2])


def frame_xy(points, center, theta: float) -> tuple[np.ndarray, np.ndarray]:
    """``(x, y)``, each ``(N,)``: world ``points (N, 2)`` in the frame at ``center``
    ``(x, y)``, heading ``theta`` [rad], written out element by element (``c dx + s dy``,
    ``-s dx + c dy``). The same transform as :func:`inverse_transform_points`, whose matrix
    product rounds differently in the last digits: the perception's per-reading geometry
    uses this form, so that its numbers do not depend on the BLAS."""
    c, s = math.cos(theta), math.sin(theta)
    d = np.asarray(points, dtype=float) - np.asarray(center, dtype=float)[:2]
    return c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]


def transform_segments(segments: np.ndarray, center, theta: float) -> np.ndarray:
    """``(S, 4)`` segments ``[x0, y0, x1, y1]`` from the frame at ``(center, theta)`` into its
    parent (both end points mapped as by :func:`transform_points`)."""
    pts = np.asarray(segments, float).reshape(-1, 2, 2) @ rotation(theta).T
    return (pts + np.asarray(center, float)).reshape(-1, 4)


def compose(parent_pose, local_pose) -> np.ndarray:
    """Pose ``local_pose`` given in the frame ``parent_pose``, expressed in the parent's frame."""
    parent_pose = np.asarray(parent_pose, dtype=float)
    local_pose = np.asarray(local_pose, dtype=float)
    xy = transform_points(local_pose[None, :2], parent_pose)[0]
    yaw = float(wrap_angle(parent_pose[2] + local_pose[2]))
    return np.array([xy[0], xy[1], yaw])


def relative(parent_pose, world_pose) -> np.ndarray:
    """Inverse of :func:`compose`: ``world_pose`` expressed in the frame ``parent_pose``.

    Written out on scalars: the numbers of :func:`inverse_transform_points` and
    :func:`wrap_angle` on one pose (the same products and sums; checked bit for bit in
    tests/world/test_frames.py), without a dozen numpy calls on every observation."""
    x0, y0, a0 = np.asarray(parent_pose, dtype=float)[:3].tolist()
    x1, y1, a1 = np.asarray(world_pose, dtype=float)[:3].tolist()
    return np.array(relative_values(x0, y0, a0, x1, y1, a1))


def relative_values(x0: float, y0: float, a0: float, x1: float, y1: float,
                    a1: float) -> tuple[float, float, float]:
    """:func:`relative` of the pose ``(x1, y1, a1)`` in the frame ``(x0, y0, a0)``, on
    Python floats in and out (its one implementation)."""
    c, s = math.cos(a0), math.sin(a0)
    dx, dy = x1 - x0, y1 - y0
    return dx * c + dy * s, dx * -s + dy * c, _wrap_angle_scalar(a1 - a0)
