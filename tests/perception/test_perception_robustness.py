"""Detection on scans that are not clean: noise, dropout, spray; nothing ever raises."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from _perception_helpers import nominal
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mppidock.config import DockConfig, LidarConfig
from mppidock.perception import DockPerception, PerceptionConfig, detect_dock
from mppidock.perception.detector import prepare_scan
from mppidock.perception.quality import adapted, estimate_dropout, estimate_noise
from mppidock.sensors.lidar import Lidar, Scan, beam_angles
from mppidock.world.geometry import World, compose

DOCK = DockConfig(x=12.0, y=-3.0, yaw=0.7)
NOMINAL = nominal(DOCK)


def _scan(local, lidar_cfg: LidarConfig, seed: int, heading: float = 0.4,
          dock: DockConfig = DOCK, obstacles=()) -> Scan:
    lidar = Lidar(World(dock=dock, obstacles=tuple(obstacles)), lidar_cfg)
    pose = compose(dock.pose, (float(local[0]), float(local[1]), heading))
    return lidar.scan(pose, 0.0, np.random.default_rng(seed))


def _err(est, dock=DOCK):
    c = float(np.hypot(*(est.center - dock.pose[:2])))
    o = abs(math.degrees((est.theta - dock.yaw + math.pi) % (2 * math.pi) - math.pi))
    return c, o


# ----------------------------------------------------------------------------- measuring
@pytest.mark.parametrize("sigma", [0.05, 0.1, 0.3])
def test_range_noise_is_measured_from_the_scan(sigma):
    scan = _scan((-8.0, 1.0), LidarConfig(noise_sigma=sigma), seed=1)
    got, n = estimate_noise(scan.ranges)
    assert n > 300
    assert got == pytest.approx(sigma, rel=0.12)


def test_noise_measurement_ignores_dropout_and_a_little_spray():
    scan = _scan((-8.0, 1.0), LidarConfig(noise_sigma=0.2, dropout=0.3, spurious=0.03), 2)
    assert estimate_noise(scan.ranges)[0] == pytest.approx(0.2, rel=0.2)


@pytest.mark.parametrize("p", [0.0, 0.3, 0.5])
def test_dropout_is_measured_from_the_scan(p):
    got = [estimate_dropout(_scan((-6.0, 0.5), LidarConfig(dropout=p), seed=k).ranges, 0.1)
           for k in range(6)]
    assert np.mean(got) == pytest.approx(p, abs=0.04)  # ~300 beams between returns each


def test_tolerances_stay_as_configured_for_the_configured_sensor():
    cfg = PerceptionConfig()
    for seed in range(5):
        ctx = prepare_scan(_scan((-10.0, 2.0), LidarConfig(), seed), cfg)
        assert ctx.noise_scale == 1.0 and ctx.config is cfg and ctx.dropout == 0.0
    scaled, k = adapted(cfg, 0.3)
    assert k == pytest.approx(3.0)
    assert scaled.ransac_threshold == pytest.approx(3 * cfg.ransac_threshold)
    assert scaled.score_range_tol == pytest.approx(3 * cfg.score_range_tol)
    assert scaled.min_support == cfg.min_support


# ----------------------------------------------------------------------------- detecting
@pytest.mark.parametrize("lidar_cfg", [
    LidarConfig(noise_sigma=0.3),
    LidarConfig(dropout=0.3),
    LidarConfig(dropout=0.5),
    LidarConfig(spurious=0.05),
    LidarConfig(noise_sigma=0.3, dropout=0.3, spurious=0.02),
], ids=["sigma0.3", "dropout30", "dropout50", "spray5", "harsh"])
@pytest.mark.parametrize("local", [(-10.0, 1.0), (-6.0, -4.0), (-8.0, 5.0)])
def test_dock_is_found_on_noisy_and_incomplete_scans(lidar_cfg, local):
    """The configuration is the paper sensor's (range_sigma 0.1 m): the detector measures
    the real noise / dropout itself."""
    est = detect_dock(_scan(local, lidar_cfg, seed=5), NOMINAL)
    assert est.status != "none"
    c, o = _err(est)
    assert c < 0.3 and o < 4.0


def test_missing_return_as_inf_or_nan_gives_the_same_reading():
    scan = _scan((-9.0, 0.5), LidarConfig(dropout=0.3), seed=6)
    nan = dataclasses.replace(scan, ranges=np.where(np.isinf(scan.ranges), np.nan,
                                                   scan.ranges))
    a, b = detect_dock(scan, NOMINAL), detect_dock(nan, NOMINAL)
    assert a.status != "none" and b.status != "none"
    assert np.hypot(*(a.center - b.center)) < 0.05


@pytest.mark.parametrize("seed", [15, 17, 19])
def test_permissive_contra_ratio_does_not_raise(seed):
    """max_contra_ratio = 0.4 accepts readings with a negative score; the alternatives were
    then filtered against 0.7 x a negative best, leaving none (IndexError)."""
    rng = np.random.default_rng(seed)
    lidar = Lidar(World(dock=DockConfig()), LidarConfig(noise_sigma=float(rng.choice([0.2, 0.3]))))
    r, b = rng.uniform(4, 25), rng.uniform(-math.pi, math.pi)
    pose = compose(DockConfig().pose, (r * math.cos(b), r * math.sin(b), rng.uniform(-3, 3)))
    scan = lidar.scan(pose, 0.0, rng)
    ranges = scan.ranges.copy()
    ranges[rng.random(ranges.size) < 0.3] = np.inf
    est = detect_dock(dataclasses.replace(scan, ranges=ranges), DockConfig(),
                      PerceptionConfig(max_contra_ratio=0.4))
    assert est.status in ("none", "partial", "full")


# ----------------------------------------------------------------------------- never raises
_FLOATS = {  # field: (lo, hi) inside what PerceptionConfig validates
    "max_contra_ratio": (0.0, 1.0), "hypothesis_keep_ratio": (0.01, 1.0),
    "score_contra_weight": (0.0, 5.0), "ransac_threshold": (0.01, 2.0),
    "score_range_tol": (0.01, 2.0), "range_sigma": (0.005, 1.0),
    "noise_adapt_ratio": (1.0, 4.0), "dropout_floor": (0.0, 1.0),
    "dropout_excuse": (0.0, 5.0), "width_tol": (0.01, 3.0), "corner_tol": (0.01, 3.0),
    "voxel_size": (0.02, 1.0), "dbscan_eps": (0.05, 3.0), "parallel_tol": (0.001, 0.3),
    "score_cos_floor": (0.01, 1.0), "intrude_tol": (0.01, 2.0),
    "structure_margin": (0.0, 3.0), "structure_extend": (0.0, 3.0),
    "runon_min": (0.01, 10.0), "wall_through_ratio": (0.0, 1.0),
}
_INTS = {"min_support": (1, 200), "max_blocked": (1, 50), "min_points": (1, 200),
         "max_lines": (1, 8), "line_min_inliers": (2, 50), "noise_min_samples": (1, 500),
         "max_score_beams": (10, 4000), "max_fit_points": (10, 2000),
         "structure_min_returns": (1, 100), "wall_through_min": (1, 200)}


@st.composite
def configs(draw):
    changes = {}
    for name, (lo, hi) in _FLOATS.items():
        if draw(st.booleans()):
            changes[name] = draw(st.floats(lo, hi))
    for name, (lo, hi) in _INTS.items():
        if draw(st.booleans()):
            changes[name] = draw(st.integers(lo, hi))
    return PerceptionConfig(**changes)


@st.composite
def scans(draw):
    n = 3600
    kind = draw(st.sampled_from(["view", "random", "inf", "nan", "few", "huge"]))
    angles = beam_angles(n)
    pose = np.array([draw(st.floats(-50, 50)), draw(st.floats(-50, 50)),
                     draw(st.floats(-math.pi, math.pi))])
    if kind == "view":
        lc = LidarConfig(noise_sigma=draw(st.floats(0.0, 1.0)),
                         noise_per_m=draw(st.floats(0.0, 0.1)),
                         dropout=draw(st.floats(0.0, 1.0)), spurious=draw(st.floats(0.0, 1.0)))
        local = (draw(st.floats(-30, 30)), draw(st.floats(-30, 30)))
        return _scan(local, lc, draw(st.integers(0, 2 ** 16)),
                     heading=draw(st.floats(-math.pi, math.pi)))
    seed = draw(st.integers(0, 2 ** 16))
    rng = np.random.default_rng(seed)
    if kind == "random":
        r = rng.uniform(0.0, 60.0, n)
        r[rng.random(n) < 0.3] = np.inf
        r[rng.random(n) < 0.1] = np.nan
    elif kind == "inf":
        r = np.full(n, np.inf)
    elif kind == "nan":
        r = np.full(n, np.nan)
    elif kind == "few":
        r = np.full(n, np.inf)
        k = draw(st.integers(1, 30))
        r[rng.integers(0, n, k)] = rng.uniform(0.1, 20.0, k)
    else:
        r = rng.uniform(1e3, 1e12, n)
        r[rng.random(n) < 0.5] = rng.uniform(1.0, 10.0, int((rng.random(n) < 0.5).sum()))[:1]
    return Scan(ranges=r, angles=angles, pose=pose, stamp=0.0, max_range=50.0)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(cfg=configs(), scan=scans(), more=st.lists(scans(), max_size=2))
def test_update_and_detect_never_raise(cfg, scan, more):
    est = detect_dock(scan, NOMINAL, cfg)
    assert est.status in ("none", "partial", "full")
    per = DockPerception(NOMINAL, cfg)
    for k, s in enumerate([scan, *more]):
        out = per.update(dataclasses.replace(s, stamp=0.2 * k))
        assert out.status in ("none", "partial", "full")
        if out.status != "none":
            assert np.all(np.isfinite(out.center)) and math.isfinite(out.theta)


# ----------------------------------------------------------------------------- two berths
def _two_berths(local, seed=0):
    """The berth DOCK and an identical one 12 m to its port side (dock frame +y)."""
    from mppidock.world.geometry import dock_walls

    other = DockConfig(*compose(DOCK.pose, (0.0, 12.0, 0.0)))
    return _scan(local, LidarConfig(), seed, heading=0.0, obstacles=dock_walls(other)), other


@pytest.mark.parametrize("asked", ["near", "far"])
def test_prior_picks_the_berth_asked_for_and_reports_the_other(asked):
    scan, other = _two_berths((-12.0, 2.0))  # nearer to DOCK
    want, not_want = (DOCK, other) if asked == "near" else (other, DOCK)
    prior = want.pose + np.array([0.8, -0.6, math.radians(4.0)])
    per = DockPerception(NOMINAL, prior=prior, prior_sigma=(1.5, math.radians(10.0)))
    est = per.update(scan)
    assert est.status != "none"
    c, o = _err(est, want)
    assert c < 0.3 and o < 3.0
    assert any(np.hypot(*(np.asarray(b[0]) - not_want.pose[:2])) < 0.5 for b in est.berths)
    assert per.update(dataclasses.replace(scan, stamp=0.2)).berths  # still reported


def test_without_prior_the_nearer_berth_is_taken():
    scan, other = _two_berths((-12.0, 2.0))
    est = DockPerception(NOMINAL).update(scan)
    assert _err(est)[0] < 0.3 and est.berths == ()


def test_prior_not_in_view_gives_none_with_the_berths_seen():
    scan, _ = _two_berths((-12.0, 2.0))
    far = compose(DOCK.pose, (0.0, -30.0, 0.0))
    est = DockPerception(NOMINAL, prior=far, prior_sigma=(2.0, 0.2)).update(scan)
    assert est.status == "none" and len(est.berths) >= 1


@pytest.mark.parametrize("kwargs,match", [
    ({"prior": (1.0, 2.0, 0.0)}, "prior_sigma must be given"),
    ({"prior_sigma": (1.0, 0.1)}, "prior_sigma given without prior"),
    ({"prior": (1.0, 2.0), "prior_sigma": (1.0, 0.1)}, "prior must be a finite"),
    ({"prior": (1.0, 2.0, 0.0), "prior_sigma": (0.0, 0.1)}, "sigma_pos must be a finite"),
    ({"prior": (1.0, 2.0, 0.0), "prior_sigma": 1.0}, r"prior_sigma must be \(sigma_pos"),
])
def test_bad_prior_rejected(kwargs, match):
    with pytest.raises(ValueError, match=match):
        DockPerception(NOMINAL, **kwargs)


# ----------------------------------------------------------------------------- harbour
@pytest.mark.parametrize("gap", [0.0, 0.2])
@pytest.mark.parametrize("local", [(-3.0, 8.0), (-6.0, 12.0), (-1.0, 6.0)])
def test_berth_against_a_quay_is_found(gap, local):
    """A 30 m quay `gap` behind the back wall: berth and quay are one cluster, too large for
    the dock; these views found nothing before the oversized clusters were split."""
    from mppidock.world.geometry import Box

    q = compose(DOCK.pose, (2.05 + gap + 1.0, 0.0, math.pi / 2))
    quay = Box(float(q[0]), float(q[1]), float(q[2]), 30.0, 2.0)
    est = detect_dock(_scan(local, LidarConfig(), 1, heading=0.3, obstacles=(quay,)), NOMINAL)
    assert est.status != "none"
    assert _err(est)[0] < 0.25


@pytest.mark.parametrize("local", [(-6.0, -6.0), (-12.0, 1.0)])
def test_boat_moored_beside_a_side_wall_is_not_in_the_berth(local):
    """A 2.5 x 0.8 m boat 0.4 m off the starboard wall's outer face: its returns are outside
    the U, not intruders in its open water."""
    from mppidock.world.geometry import Box

    b = compose(DOCK.pose, (-0.5, -2.05 - 0.4 - 0.4, 0.0))
    boat = Box(float(b[0]), float(b[1]), float(b[2]), 2.5, 0.8)
    est = detect_dock(_scan(local, LidarConfig(), 1, heading=0.3, obstacles=(boat,)), NOMINAL)
    assert est.status != "none" and _err(est)[0] < 0.15


def test_spray_near_the_berth_is_left_out():
    """10 % spray with the vessel 3 m off the open face (most of it inside the berth's
    footprint): the isolated returns are left out and the berth is found."""
    scan = _scan((-5.0, 0.3), LidarConfig(spurious=0.1), seed=8)
    ctx = prepare_scan(scan)
    assert np.isnan(ctx.pts.ranges).sum() > 100  # spray beams marked unknown
    est = detect_dock(scan, NOMINAL)
    assert est.status != "none"
    c, o = _err(est)
    assert c < 0.2 and o < 3.0


def _pocket_drive(config: PerceptionConfig) -> tuple[int, int, int]:
    """Harbour seed 990236870's opening: the berth at (10, -5), a quay 0.7 m behind it, a
    1.0 x 3.4 m boat against the quay at y = 1.5 (its west face 3.4 m long, its north face
    1.0 m, both as a U's walls would be), seen from the north-west over a 4 s drive. Returns
    (scans whose tracked estimate is the boat's pocket, scans whose tracked estimate is the
    berth, scans whose single-scan detection or one of its alternatives is the pocket)."""
    from mppidock.world.geometry import Box

    dock = DockConfig()
    obstacles = (Box(13.744, -5.0, math.pi / 2, 60.0, 2.0),
                 Box(11.977, 1.536, 0.0, 1.042, 3.378), Box(12.165, -10.095, 0.0, 1.122, 2.580))
    lidar = Lidar(World(dock=dock, obstacles=obstacles), LidarConfig())
    tracker = DockPerception(nominal(dock), config)
    rng = np.random.default_rng(3)
    pocket = right = listed = 0
    for k in range(20):
        f = k / 19
        pose = np.array([0.23 + f * 2.9, 12.93 - f * 2.4, -1.16 + f * 0.46])
        scan = lidar.scan(pose, 0.2 * k, rng)
        e = tracker.update(scan)
        if e.status != "none":
            pocket += _is_pocket(e.center)
            right += float(np.hypot(e.center[0] - 10.0, e.center[1] + 5.0)) < 0.5
        d = detect_dock(scan, nominal(dock), config)
        if d.status != "none":
            listed += _is_pocket(d.center) or any(_is_pocket(c) for c, _ in d.hypotheses)
    return pocket, right, listed


def _is_pocket(center) -> bool:
    return float(np.hypot(center[0] - 13.5, center[1] - 1.2)) < 1.0


def test_boat_against_the_quay_is_not_a_berth():
    """The boat's west and north faces and the quay behind them read as a U opening into
    the quay (its open water the quay itself); the quay seen going on beside the boat rules
    that reading out (uscore.crosses_structure) and the tracker holds the true berth. Without
    the rule (structure_min_returns beyond any scan) the pocket is a reading of many scans:
    the estimate itself before the berth's walls were read across candidate groups, an
    alternative reading since."""
    pocket, right, listed = _pocket_drive(PerceptionConfig())
    assert pocket == 0 and listed == 0 and right >= 10
    _, _, listed_off = _pocket_drive(PerceptionConfig(structure_min_returns=10 ** 6))
    assert listed_off >= 5  # 8 of the 20 scans


@pytest.mark.parametrize("gap,local", [(0.0, (-5.5, -5.8)), (0.0, (-5.5, 5.8)),
                                       (0.5, (0.9, 4.1))])
def test_berth_against_a_quay_seen_from_the_side_is_found(gap, local):
    """Seen from off a corner, one side wall is one cluster with the quay (DBSCAN) and the
    other a group of its own: no group held two walls, and the single wall reading was
    4 m off (or, beside the berth, the wall's line ran on into the quay face and was too
    long for a wall: nothing found). Read across the groups (across.across_groups), and
    with the over-long line cut at its gap, the berth is found."""
    from mppidock.world.geometry import Box

    q = compose(DOCK.pose, (2.05 + gap + 1.0, 0.0, math.pi / 2))
    quay = Box(float(q[0]), float(q[1]), float(q[2]), 30.0, 2.0)
    for seed in (1, 2):
        est = detect_dock(_scan(local, LidarConfig(), seed, heading=0.3, obstacles=(quay,)),
                          NOMINAL)
        assert est.status != "none"
        assert _err(est)[0] < 0.25


def test_heavy_dropout_is_measured_before_the_spray_filter():
    """At 50 % dropout 6 % of the returns have no return within 2 beams, and where there are
    enough returns the spray filter leaves them out; measured after it, the dropout came
    out ~35 % and a far berth's missing returns contradicted it (nothing found here).
    Measured before it, the far view is found."""
    got = []
    for seed in range(4):
        ctx = prepare_scan(_scan((-25.0, -10.0), LidarConfig(dropout=0.5), seed, heading=0.3))
        got.append(ctx.dropout)
    assert np.mean(got) == pytest.approx(0.5, abs=0.06)
    est = detect_dock(_scan((-25.0, -10.0), LidarConfig(dropout=0.5), 1, heading=0.3), NOMINAL)
    assert est.status != "none" and _err(est)[0] < 0.25
