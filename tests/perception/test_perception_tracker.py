"""DockPerception: fusing scans, holding a stale estimate, gating outliers, re-starting."""

from __future__ import annotations

import math

import numpy as np
import pytest
from _perception_helpers import angle_error, empty_scan, nominal, view

from mppidock.config import DockConfig
from mppidock.perception import DockPerception, PerceptionConfig, detect_dock

DOCK = DockConfig(x=10.0, y=-5.0, yaw=0.3)


def err(est, dock=DOCK) -> float:
    return float(np.hypot(*(est.center - dock.pose[:2])))


def test_no_track_yet():
    tr = DockPerception(nominal(DOCK))
    est = tr.update(empty_scan(stamp=1.0))
    assert est.status == "none" and est.stale and not tr.has_track
    assert tr.predict(2.0).status == "none"


def test_fuses_scans_and_beats_single_scans():
    tr = DockPerception(nominal(DOCK))
    single, fused = [], []
    for k in range(12):
        scan = view(DOCK, (-18.0 + 0.5 * k, 1.0), seed=k, stamp=0.2 * k)
        single.append(err(detect_dock(scan, nominal(DOCK))))
        est = tr.update(scan)
        fused.append(err(est))
        assert not est.stale and est.age_s == 0.0 and est.stamp == pytest.approx(0.2 * k)
    assert est.status == "full"
    assert np.mean(fused[4:]) < np.mean(single[4:])
    assert fused[-1] < 0.05
    assert angle_error(est.theta, DOCK.yaw) < math.radians(0.5)
    # the covariance shrinks as scans are fused
    first = DockPerception(nominal(DOCK)).update(view(DOCK, (-18.0, 1.0), seed=0))
    assert np.trace(est.covariance) < np.trace(first.covariance)


def test_holds_a_stale_estimate_when_the_dock_leaves_view():
    tr = DockPerception(nominal(DOCK))
    for k in range(3):
        last = tr.update(view(DOCK, (-10.0, 0.0), seed=k, stamp=0.2 * k))
    held = []
    for k in range(3, 8):
        est = tr.update(empty_scan(stamp=0.2 * k))
        held.append(est)
        assert est.stale and est.status == "full"
        np.testing.assert_array_equal(est.center, last.center)
        assert est.stamp == pytest.approx(0.4)  # the scan it comes from
    ages = [e.age_s for e in held]
    assert np.all(np.diff(ages) > 0) and ages[-1] == pytest.approx(1.0)  # 1.4 s - 0.4 s
    assert held[-1].quality < last.quality
    assert np.trace(held[-1].covariance) > np.trace(last.covariance)
    # predict between scans: age grows, track unchanged
    p = tr.predict(5.0)
    assert p.age_s == pytest.approx(4.6) and p.stale
    np.testing.assert_array_equal(p.center, last.center)
    # the dock comes back into view
    back = tr.update(view(DOCK, (-9.0, 0.0), seed=9, stamp=2.0))
    assert not back.stale and back.age_s == 0.0


def test_predict_is_fresh_just_after_a_scan():
    tr = DockPerception(nominal(DOCK))
    tr.update(view(DOCK, (-10.0, 0.0), seed=1, stamp=3.0))
    p = tr.predict(3.1)
    assert not p.stale and p.age_s == pytest.approx(0.1)


def test_rejects_an_outlier_and_restarts_when_the_dock_really_moved():
    cfg = PerceptionConfig(track_reinit_after=3)
    tr = DockPerception(nominal(DOCK), cfg)
    for k in range(4):
        good = tr.update(view(DOCK, (-10.0, 0.5), seed=k, stamp=0.2 * k))
    moved = DockConfig(x=DOCK.x + 3.0, y=DOCK.y - 1.0, yaw=DOCK.yaw)
    for k in range(4, 6):  # two scans of a displaced dock: rejected, estimate held
        est = tr.update(view(moved, (-10.0, 0.5), seed=k, stamp=0.2 * k))
        assert tr.last_measurement.status == "full"
        assert est.stale
        np.testing.assert_allclose(est.center, good.center)
    est = tr.update(view(moved, (-10.0, 0.5), seed=7, stamp=1.4))  # third in a row: restart
    assert not est.stale
    assert err(est, moved) < 0.1


def test_ambiguous_start_is_resolved_by_a_full_view():
    # first scans from behind (back wall alone: ambiguous), then from the front
    dock = DockConfig(x=0.0, y=0.0, yaw=0.0)
    tr = DockPerception(nominal(dock))
    est = tr.update(view(dock, (12.0, 0.0), seed=1, stamp=0.0))
    assert est.status == "partial" and len(est.hypotheses) >= 1
    assert err(est, dock) < 0.1  # the readings share the center
    est = tr.update(view(dock, (-10.0, 0.0), seed=2, stamp=0.2))
    assert est.status == "full" and est.hypotheses == ()
    assert err(est, dock) < 0.1
    assert angle_error(est.theta, dock.yaw) < math.radians(1.0)


def test_partial_updates_what_it_sees():
    # a track from full views, then back-wall-only scans: the heading and the along-axis
    # position stay consistent; nothing jumps to the alternative reading
    dock = DockConfig(x=2.0, y=1.0, yaw=-0.7)
    tr = DockPerception(nominal(dock))
    for k in range(3):
        tr.update(view(dock, (-10.0, 0.0), seed=k, stamp=0.2 * k))
    for k in range(3, 8):
        est = tr.update(view(dock, (-30.0, 0.0), seed=k, stamp=0.2 * k))
        assert not est.stale
        assert err(est, dock) < 0.1
        assert angle_error(est.theta, dock.yaw) < math.radians(1.0)


def test_reset():
    tr = DockPerception(nominal(DOCK))
    tr.update(view(DOCK, (-10.0, 0.0)))
    assert tr.has_track
    tr.reset()
    assert not tr.has_track and tr.predict(0.0).status == "none"


def test_paper_method_tracks_without_error():
    tr = DockPerception(nominal(DOCK), PerceptionConfig(method="paper"))
    for k in range(3):
        est = tr.update(view(DOCK, (-10.0, 0.0), seed=k, stamp=0.2 * k))
    assert est.status in ("partial", "full")
    assert np.all(np.isfinite(est.center))


def test_wrong_single_wall_start_is_replaced_by_an_unambiguous_view():
    # beside the berth only one side wall is seen: the readings share the center but the
    # heading is ambiguous; the first unambiguous (pair / L / full) reading takes over
    dock = DockConfig(x=0.0, y=0.0, yaw=0.0)
    tr = DockPerception(nominal(dock))
    scan = view(dock, (0.0, 8.0), seed=1, stamp=0.0)
    # the track starts on "back wall seen from behind", 90 deg off (a tie on this scan)
    meas = detect_dock(scan, nominal(dock), PerceptionConfig(), prefer=(0.0, 0.0, math.pi / 2))
    tr._init(meas, 0.0)  # noqa: SLF001 -- the wrong-primary state under test
    est = tr.predict(0.0)
    assert est.status == "partial" and len(est.hypotheses) >= 1
    assert angle_error(est.theta, dock.yaw) > math.radians(45.0)
    # 60 deg off the axis, 10 m out: both side walls, no back wall (a partial "pair")
    est = tr.update(view(dock, (-5.0, 8.66), seed=2, stamp=0.2))
    assert tr.last_measurement.status == "partial"
    assert tr.last_measurement.hypotheses == ()
    assert not est.stale and est.hypotheses == ()
    assert err(est, dock) < 0.15
    assert angle_error(est.theta, dock.yaw) < math.radians(1.0)


def _arc_drive(dock_seen: DockConfig, r0: float, b0: float, turn: float, n: int, seed: int):
    """The tracker's estimates along an arc at 1 m/s, 5 Hz, ``r0`` [m] from the origin (the
    U's center), starting at bearing ``b0`` [rad], heading along the arc."""
    from mppidock.config import LidarConfig
    from mppidock.sensors.lidar import Lidar
    from mppidock.world.geometry import World

    lidar = Lidar(World(dock=dock_seen), LidarConfig())
    tr = DockPerception(nominal(DockConfig(x=0.0, y=0.0, yaw=0.0)))
    out = []
    for k in range(n):
        b = b0 + turn * 0.2 * k / r0
        pose = np.array([r0 * math.cos(b), r0 * math.sin(b), b + turn * math.pi / 2])
        out.append(tr.update(lidar.scan(pose, 0.2 * k, np.random.default_rng(100 * seed + k))))
    return out, tr


@pytest.mark.parametrize("seed", [0, 1])
def test_a_wrong_size_u_the_views_rule_out_is_dropped(seed):
    """A U 7 m wide (not the berth) passed along its port side (a drive of the
    wrong-size U measurement, docs/perception.md "Ambiguous views and the tracker"): its
    4 m side wall alone is read as the berth's, then the views see that wall and its 7 m
    back wall running on past where the berth's corner would be. The reading is held while
    the views cannot tell, then dropped (before: held to the end, with no alternative)."""
    wide = DockConfig(x=0.0, y=0.0, yaw=0.0, width=7.0, depth=4.0)
    est, tr = _arc_drive(wide, 8.066, 1.7150, -1.0, 36, seed)
    assert sum(e.status != "none" for e in est[:18]) == 18
    assert est[-1].status == "none" and not tr.has_track


def test_the_berth_on_the_same_drive_keeps_its_track():
    est, _ = _arc_drive(DockConfig(x=0.0, y=0.0, yaw=0.0), 8.066, 1.7150, -1.0, 36, 0)
    assert all(e.status != "none" for e in est[2:])
    assert err(est[-1], DockConfig(x=0.0, y=0.0, yaw=0.0)) < 0.1


@pytest.mark.parametrize("r0,b0", [(9.0, -math.pi + 13.5 * math.pi / 18),
                                    (6.0, -math.pi + 21.5 * math.pi / 18)])
def test_the_reading_the_scans_favour_is_held_over_the_nearer_one(r0, b0):
    """An arc behind the square berth toward its open face: every scan fits the true reading
    and one 90 deg from it, the true one a few beams ahead on nearly every scan (its open
    face and wall ends). The shortest-path rule alone held the other (its berth nearer)
    to the end, 90 deg off, though the detector alone picked the truth; the scans'
    evidence now decides (docs/perception.md, "Ambiguous views and the tracker"). From 9 m
    the lead is often one beam, and some scans tie: counted since a lead scales with the
    score and ties add nothing ("Evidence across scans", issue 11)."""
    dock = DockConfig(x=0.0, y=0.0, yaw=0.0)
    est, _ = _arc_drive(dock, r0, b0, -1.0 if b0 > 0 else 1.0, 30, 0)
    assert err(est[-1], dock) < 0.1
    assert angle_error(est[-1].theta, 0.0) < math.radians(2.0)


def test_keeps_its_berth_over_a_nearer_false_u_elsewhere():
    """A harbour campaign failure (eval --scenarios harbour, seed 0, #23): starting 17 m
    south of the berth, beside a moored boat whose side and end read as two walls of a U
    (the rest of it inside the quay). The berth was tracked from the second scan; the
    boat's reading, 20 m away and nearer the vessel, scored more beams on most scans and
    took over (the vessel held in front of the boat until the time limit). Readings of two
    places are not rivals: the scans' evidence and the nearest-approach rule choose only
    among readings whose U footprints overlap."""
    from mppidock.config import LidarConfig, VesselParams
    from mppidock.sim.simulator import Simulator
    from mppidock.world.geometry import Box, Circle, World

    dock = DockConfig()
    obstacles = (Box(13.16, -5.0, math.pi / 2, 60.0, 2.0), Box(11.30, 0.28, 0.0, 1.24, 3.41),
                 Box(11.05, -11.03, 0.0, 1.80, 4.78), Box(11.40, -17.97, 0.0, 1.01, 3.14),
                 Box(11.10, -23.96, 0.0, 1.90, 3.50), Box(11.21, -28.22, 0.0, 1.82, 2.70),
                 Circle(-3.99, 1.46, 0.34))
    sim = Simulator(World(dock=dock, obstacles=obstacles), VesselParams(), LidarConfig(), 7)
    tracker = DockPerception(dock)
    way = np.array([[4.72, -21.53, 0.63], [4.94, -20.57, 1.19], [5.00, -19.06, 1.36],
                    [5.37, -17.67, 1.01]])
    seen_boat = False
    for s in np.linspace(0.0, 3.0, 140):
        i = min(int(s), 2)
        sim.reset(way[i] + (s - i) * (way[i + 1] - way[i]))
        est = tracker.update(sim._scan())
        seen_boat |= any(float(np.hypot(m[0][0] - 12.2, m[0][1] + 24.26)) < 1.0
                        for m in tracker.modes[1:])
    assert est.status != "none"
    assert float(np.hypot(*(est.center - dock.pose[:2]))) < 0.5  # still the berth
    assert seen_boat  # the boat's reading was there, an alternative mode
