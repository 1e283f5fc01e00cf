"""DockEstimate frames, nominal walls, finite-segment clearance, configuration validation."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from _perception_helpers import view
from hypothesis import given, settings
from hypothesis import strategies as st

from mppidock.config import DockConfig
from mppidock.perception import (
    DockEstimate,
    PerceptionConfig,
    clearance_to_segments,
    detect_dock,
)
from mppidock.world.geometry import dock_wall_segments_local, relative

SQUARE = np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]])  # 2 x 2 hull


def make_estimate(center=(4.0, 1.0), theta=0.5) -> DockEstimate:
    walls = np.array([[0.0, 0.0, 1.0, 0.0], [2.0, -1.0, 2.0, 3.0]])
    normals = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 2.0]])
    c = np.asarray(center, float)
    return DockEstimate(
        status="partial", center=c, theta=theta,
        entry=c + 2.0 * np.array([math.cos(theta + math.pi), math.sin(theta + math.pi)]),
        walls=walls, wall_normals=normals, wall_labels=("side_port", "back"),
        inliers=np.array([10, 20]), covariance=np.diag([0.01, 0.04, 0.001]), quality=0.7,
        stamp=3.0, hypotheses=((np.array([2.0, 2.0]), -1.0),))


# ----------------------------------------------------------------- frames
def test_in_vessel_frame_hand_computed():
    # vessel at (1, 2) heading +90 deg: p_v = R(-pi/2) (p_w - t), R(-pi/2) (a, b) = (b, -a);
    # center (4, 1): R(-pi/2) (3, -1) = (-1, -3); heading 0.5 - pi/2
    est = make_estimate().in_vessel_frame((1.0, 2.0, math.pi / 2))
    assert est.frame == "vessel"
    np.testing.assert_allclose(est.center, [-1.0, -3.0], atol=1e-12)
    assert est.theta == pytest.approx(0.5 - math.pi / 2)
    # wall [0,0]-[1,0]: (0,0) -> R(-pi/2)(-1,-2) = (-2, 1); (1,0) -> (-2, 0)
    np.testing.assert_allclose(est.walls[0], [-2.0, 1.0, -2.0, 0.0], atol=1e-12)
    # its normal (0, 1) -> (1, 0); offset d' = d - n.t = 0 - (0,1).(1,2) = -2
    np.testing.assert_allclose(est.wall_normals[0], [1.0, 0.0, -2.0], atol=1e-12)
    # covariance rotated by 90 deg swaps the position variances
    np.testing.assert_allclose(np.diag(est.covariance), [0.04, 0.01, 0.001], atol=1e-12)
    # hypothesis center (2, 2): R(-pi/2) (1, 0) = (0, -1)
    np.testing.assert_allclose(est.hypotheses[0][0], [0.0, -1.0], atol=1e-12)
    assert est.hypotheses[0][1] == pytest.approx(-1.0 - math.pi / 2)


@settings(max_examples=40, deadline=None)
@given(x=st.floats(-50, 50), y=st.floats(-50, 50), psi=st.floats(-math.pi, math.pi))
def test_in_vessel_frame_round_trip(x, y, psi):
    est = make_estimate()
    v = est.in_vessel_frame((x, y, psi))
    back = v.in_world_frame((x, y, psi))
    np.testing.assert_allclose(back.center, est.center, atol=1e-9)
    np.testing.assert_allclose(back.entry, est.entry, atol=1e-9)
    np.testing.assert_allclose(back.walls, est.walls, atol=1e-9)
    np.testing.assert_allclose(back.wall_normals, est.wall_normals, atol=1e-9)
    np.testing.assert_allclose(back.covariance, est.covariance, atol=1e-12)
    assert abs((back.theta - est.theta + math.pi) % (2 * math.pi) - math.pi) < 1e-9
    # the vessel-frame center agrees with geometry.relative
    np.testing.assert_allclose(v.center, relative((x, y, psi), (*est.center, 0.0))[:2],
                               atol=1e-9)
    # the normal form still holds for the transformed segments
    for seg, (nx, ny, d) in zip(v.walls, v.wall_normals, strict=True):
        assert nx * seg[0] + ny * seg[1] == pytest.approx(d, abs=1e-9)


def test_frame_misuse_raises():
    est = make_estimate()
    with pytest.raises(ValueError):
        est.in_world_frame((0.0, 0.0, 0.0))
    with pytest.raises(ValueError):
        est.in_vessel_frame((0.0, 0.0, 0.0)).in_vessel_frame((0.0, 0.0, 0.0))
    with pytest.raises(ValueError):
        est.in_vessel_frame((0.0, 0.0))


def test_real_estimate_in_vessel_frame():
    dock = DockConfig(x=10.0, y=-5.0, yaw=0.0)
    scan = view(dock, (-10.0, 0.0), heading=0.0, sigma=0.0)  # vessel at (0, -5), heading 0
    v = detect_dock(scan, dock).in_vessel_frame(scan.pose)
    np.testing.assert_allclose(v.center, [10.0, 0.0], atol=0.03)  # 10 m dead ahead
    np.testing.assert_allclose(v.entry, [8.0, 0.0], atol=0.03)
    assert abs(v.theta) < math.radians(0.3)


# ----------------------------------------------------------------- none / nominal walls
def test_none_estimate():
    e = DockEstimate.none(stamp=4.0)
    assert e.status == "none" and not e.detected and e.stamp == 4.0
    assert np.all(np.isnan(e.center)) and math.isnan(e.theta)
    assert e.walls.shape == (0, 4) and e.wall_labels == ()
    assert np.all(np.isnan(e.nominal_walls(DockConfig())))
    assert np.all(np.isnan(e.in_vessel_frame((1.0, 2.0, 0.3)).center))


def test_nominal_walls():
    dock = DockConfig(x=99.0, y=99.0, yaw=1.0)  # only its dimensions count
    e = make_estimate(center=(0.0, 0.0), theta=0.0)
    np.testing.assert_allclose(e.nominal_walls(dock), dock_wall_segments_local(dock))
    # at (1, 2), heading +90 deg: the back wall center line (2, -2.05)-(2, 2.05) becomes
    # (1 + 2.05, 2 + 2)-(1 - 2.05, 2 + 2)
    e = make_estimate(center=(1.0, 2.0), theta=math.pi / 2)
    np.testing.assert_allclose(e.nominal_walls(dock)[2], [3.05, 4.0, -1.05, 4.0], atol=1e-12)


def test_estimate_validation():
    base = make_estimate()
    with pytest.raises(ValueError, match="status"):
        dataclasses.replace(base, status="maybe")
    with pytest.raises(ValueError, match="center"):
        dataclasses.replace(base, center=np.zeros(3))
    with pytest.raises(ValueError, match="wall_normals"):
        dataclasses.replace(base, wall_normals=np.zeros((3, 3)))
    with pytest.raises(ValueError, match="wall label"):
        dataclasses.replace(base, wall_labels=("side_port", "roof"))


# ----------------------------------------------------------------- clearance
def test_clearance_hand_computed():
    # corner (1, 1) to the segment x = 3, y in [-5, 5]: 2
    assert clearance_to_segments(SQUARE, np.array([[3.0, -5.0, 3.0, 5.0]])) == pytest.approx(2)
    # the paper's infinite line y = 0 x + 4 would give 3 from corner (1, 1); the finite
    # segment from (10, 4) to (20, 4) is sqrt(9^2 + 3^2) away
    seg = np.array([[10.0, 4.0, 20.0, 4.0]])
    assert clearance_to_segments(SQUARE, seg) == pytest.approx(math.hypot(9.0, 3.0))
    # a segment end pointing at an edge: end (0, 3) to edge y = 1 is 2 (corners are sqrt 5)
    assert clearance_to_segments(SQUARE, np.array([[0.0, 3.0, 0.0, 8.0]])) == pytest.approx(2)
    # crossing the hull: 0
    assert clearance_to_segments(SQUARE, np.array([[-3.0, 0.5, 3.0, 0.5]])) == 0.0
    # touching an edge: 0
    assert clearance_to_segments(SQUARE, np.array([[1.0, 2.0, 1.0, 5.0]])) == pytest.approx(1)
    assert clearance_to_segments(SQUARE, np.array([[1.0, 1.0, 4.0, 4.0]])) == 0.0
    # the least over several walls
    walls = np.array([[3.0, -5.0, 3.0, 5.0], [-5.0, -1.5, 5.0, -1.5]])
    assert clearance_to_segments(SQUARE, walls) == pytest.approx(0.5)
    # collinear but apart: distance between the ends
    assert clearance_to_segments(SQUARE, np.array([[2.0, 1.0, 5.0, 1.0]])) == pytest.approx(1)
    assert clearance_to_segments(SQUARE, np.zeros((0, 4))) == math.inf


def test_clearance_batched_and_validated():
    walls = np.array([[3.0, -5.0, 3.0, 5.0]])
    hulls = np.stack([SQUARE, SQUARE + [1.0, 0.0], SQUARE - [1.0, 0.0]])
    np.testing.assert_allclose(clearance_to_segments(hulls, walls), [2.0, 1.0, 3.0])
    with pytest.raises(ValueError, match="corners"):
        clearance_to_segments(np.zeros((4, 3)), walls)
    with pytest.raises(ValueError, match="walls"):
        clearance_to_segments(SQUARE, np.zeros((2, 3)))
    with pytest.raises(ValueError, match="finite"):
        clearance_to_segments(SQUARE, np.array([[np.nan, 0, 1, 1]]))


# ----------------------------------------------------------------- configuration
def test_config_defaults_and_validation():
    cfg = PerceptionConfig()
    assert cfg.method == "robust"
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.method = "paper"  # type: ignore[misc]
    with pytest.raises(ValueError, match="method"):
        PerceptionConfig(method="magic")
    for field, bad in (("ransac_threshold", -0.1), ("dbscan_eps", 0.0),
                       ("ransac_hypotheses", 0), ("max_contra_ratio", 1.5),
                       ("max_range", float("nan")), ("line_min_inliers", 2.5),
                       ("track_gate_chi2", -1.0), ("parallel_tol", 1.0)):
        with pytest.raises(ValueError, match=field):
            PerceptionConfig(**{field: bad})
