"""Embedded 2D LiDAR: analytic ranges, misses, rotation, noise model, world-frame points."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from mppidock.config import DockConfig, LidarConfig
from mppidock.sensors.lidar import Lidar, Scan, add_noise, beam_angles, cast_beams, cast_rays
from mppidock.world.geometry import Circle, World, compose, inverse_transform_points

WORLD = World()  # paper's dock at (10, -5), yaw 0
CENTER = np.array([10.0, -5.0, 0.0])  # docked pose
# Dock-frame wall rectangles [xmin, xmax, ymin, ymax] (docs/model.md, thickness 0.1 m).
WALL_RECTS = np.array([
    [-2.0, 2.0, -2.05, -1.95],
    [-2.0, 2.0, 1.95, 2.05],
    [1.95, 2.05, -2.05, 2.05],
])
N = 3600
I_BOW, I_PORT, I_STBD, I_STERN = 1800, 2700, 900, 0  # beams at 0, +90, -90, -180 deg


def test_beam_angles_cover_the_circle_at_0_1_deg():
    a = beam_angles(N)
    assert a.shape == (N,) and a[0] == -math.pi and a[-1] < math.pi
    np.testing.assert_allclose(np.diff(a), math.radians(0.1), rtol=1e-9)
    for i, deg in [(I_BOW, 0.0), (I_PORT, 90.0), (I_STBD, -90.0), (I_STERN, -180.0)]:
        assert a[i] == pytest.approx(math.radians(deg), abs=1e-12)


def test_ranges_at_dock_center_are_analytic():
    """From the center, heading 0: inner wall faces 1.95 m away (depth/2 - thickness/2)."""
    ranges = Lidar(WORLD).cast(CENTER)
    assert abs(ranges[I_BOW] - 1.95) < 1e-9  # back wall inner face
    assert abs(ranges[I_PORT] - 1.95) < 1e-9  # port side wall inner face
    assert abs(ranges[I_STBD] - 1.95) < 1e-9  # starboard side wall
    assert ranges[I_STERN] == math.inf  # out through the open face
    a = beam_angles(N)
    # Every beam: back wall for |a| < 45 deg, side walls out to the open corners
    # (-2, +-1.95): |tan a| >= 1.95 / 2 behind; nothing through the opening.
    expected = np.full(N, math.inf)
    front = np.abs(a) <= math.pi / 4
    expected[front] = 1.95 / np.cos(a[front])
    side = ~front & ((np.abs(a) <= 3 * math.pi / 4) | (np.abs(np.tan(a)) >= 0.975))
    expected[side] = 1.95 / np.abs(np.sin(a[side]))
    np.testing.assert_array_equal(np.isinf(ranges), np.isinf(expected))
    hit = np.isfinite(expected)
    assert np.max(np.abs(ranges[hit] - expected[hit])) < 1e-9
    assert hit.sum() == pytest.approx(N * (1 - 2 * math.atan(0.975) / (2 * math.pi)), abs=2)


@pytest.mark.parametrize("local,beam,expected", [
    # Off-center, heading 0: 1.95 - 0.7 to the back wall, 1.95 - 0.3 to port, 1.95 + 0.3 stbd.
    ((0.7, 0.3, 0.0), I_BOW, 1.25),
    ((0.7, 0.3, 0.0), I_PORT, 1.65),
    ((0.7, 0.3, 0.0), I_STBD, 2.25),
    # Heading +90 deg (bow to port): bow beam sees the port wall, stern beam starboard.
    ((0.0, 0.0, math.pi / 2), I_BOW, 1.95),
    ((0.0, 0.0, math.pi / 2), I_STERN, 1.95),
    ((0.0, 0.0, math.pi / 2), I_STBD, 1.95),  # -90 deg from the bow: the back wall
    ((0.0, 0.0, math.pi / 2), I_PORT, math.inf),  # +90 deg from the bow: the open face
    # Outside, 3 m in front of the open face, looking in: the back wall's inner face at 6.95.
    ((-5.0, 0.0, 0.0), I_BOW, 3.0 + 4.0 - 0.05),
    # Outside behind the dock looking at the back wall's outer face: 3 - 2.05.
    ((5.0, 0.0, math.pi), I_BOW, 5.0 - 2.05),
    # Beside the dock, looking across it: starboard wall's outer face at -2.05.
    ((0.0, -4.0, math.pi / 2), I_BOW, 4.0 - 2.05),
])
def test_hand_made_poses_match_analytic_distances(local, beam, expected):
    for dock_pose in [(10.0, -5.0, 0.0), (-3.0, 12.0, 2.5)]:
        world = World(dock=DockConfig(*dock_pose))
        ranges = Lidar(world).cast(compose(dock_pose, local))
        if math.isinf(expected):
            assert ranges[beam] == math.inf
        else:
            assert abs(ranges[beam] - expected) < 1e-9


def test_misses_are_inf():
    # 30 m from the dock, looking away: only the beams toward the dock return.
    lidar = Lidar(WORLD)
    ranges = lidar.cast([-20.0, -5.0, math.pi])
    a = beam_angles(N)
    toward = np.abs(a) > math.pi - math.atan2(2.05, 28.0)  # dock subtends ~4.2 deg each side
    assert np.all(np.isinf(ranges[~toward]))
    assert np.all(np.isfinite(ranges[np.abs(a) > math.pi - math.radians(3.9)]))
    # Out of range: nothing within 1 m of the center.
    short = Lidar(WORLD, LidarConfig(max_range=1.0)).cast(CENTER)
    assert np.all(np.isinf(short))
    # Nothing at all in sight.
    assert np.all(np.isinf(lidar.cast([200.0, 200.0, 0.0])))


def test_circle_obstacle_range_is_analytic():
    far = DockConfig(x=500.0, y=500.0)
    world = World(dock=far, obstacles=(Circle(5.0, 0.0, 0.5),))
    ranges = Lidar(world).cast([0.0, 0.0, 0.0])
    assert abs(ranges[I_BOW] - 4.5) < 1e-9
    a = beam_angles(N)
    # A beam at angle a hits when 5 |sin a| <= 0.5, at 5 cos a - sqrt(0.25 - 25 sin^2 a).
    hits = (np.abs(a) < math.pi / 2) & (5.0 * np.abs(np.sin(a)) <= 0.5)
    np.testing.assert_array_equal(np.isfinite(ranges), hits)
    expected = 5.0 * np.cos(a[hits]) - np.sqrt(0.25 - 25.0 * np.sin(a[hits]) ** 2)
    assert np.max(np.abs(ranges[hits] - expected)) < 1e-9
    assert hits.sum() == 2 * int(math.degrees(math.asin(0.1)) / 0.1) + 1
    # Turned to +90 deg, the circle is now on the starboard beam.
    turned = Lidar(world).cast([0.0, 0.0, math.pi / 2])
    assert abs(turned[I_STBD] - 4.5) < 1e-9


@settings(max_examples=20, deadline=None)
@given(st.integers(0, N - 1))
def test_rotating_the_vessel_rotates_the_beams(k):
    lidar = Lidar(WORLD)
    pose = np.array([9.3, -4.6, 0.0])
    base = lidar.cast(pose)
    turned = lidar.cast(pose + [0.0, 0.0, k * 2 * math.pi / N])
    # Beam i of the turned vessel points where beam i + k pointed before.
    shifted = np.roll(base, -k)
    np.testing.assert_array_equal(np.isinf(turned), np.isinf(shifted))
    fin = np.isfinite(turned)
    assert np.max(np.abs(turned[fin] - shifted[fin])) < 1e-9


def _slab_ranges(local_pose, n, max_range):
    """Reference ranges from the dock-frame wall rectangles by the slab method."""
    a = local_pose[2] + beam_angles(n)
    dx, dy = np.cos(a), np.sin(a)
    best = np.full(n, np.inf)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for xmin, xmax, ymin, ymax in WALL_RECTS:
            tx1, tx2 = (xmin - local_pose[0]) / dx, (xmax - local_pose[0]) / dx
            ty1, ty2 = (ymin - local_pose[1]) / dy, (ymax - local_pose[1]) / dy
            t_in = np.maximum(np.minimum(tx1, tx2), np.minimum(ty1, ty2))
            t_out = np.minimum(np.maximum(tx1, tx2), np.maximum(ty1, ty2))
            hit = (t_in <= t_out) & (t_in >= 0)
            best = np.where(hit & (t_in < best), t_in, best)
    best[best > max_range] = np.inf
    return best


def _inside_a_wall(x, y, margin=1e-6):
    return any(r[0] - margin <= x <= r[1] + margin and r[2] - margin <= y <= r[3] + margin
               for r in WALL_RECTS)


@settings(max_examples=40, deadline=None)
@given(st.tuples(st.floats(-30, 30), st.floats(-30, 30), st.floats(-math.pi, math.pi)),
       st.tuples(st.floats(-6, 6), st.floats(-6, 6), st.floats(-math.pi, math.pi)))
def test_ranges_match_an_independent_slab_caster(dock_pose, local):
    """Any dock pose, any sensor position outside the walls: the ray caster (segments) agrees
    with slab intersection of the wall rectangles in the dock frame."""
    assume(not _inside_a_wall(local[0], local[1]))
    world = World(dock=DockConfig(*dock_pose))
    cfg = LidarConfig(n_beams=720)
    got = Lidar(world, cfg).cast(compose(dock_pose, local))
    want = _slab_ranges(np.array(local), cfg.n_beams, cfg.max_range)
    both = np.isfinite(got) & np.isfinite(want)
    assert np.all(np.abs(got[both] - want[both]) < 1e-9)
    differ = np.isfinite(got) != np.isfinite(want)
    if differ.any():  # only a beam grazing a wall corner may disagree on hit or miss
        a = local[2] + beam_angles(cfg.n_beams)[differ]
        corners = np.array([(r[i], r[j]) for r in WALL_RECTS for i in (0, 1) for j in (2, 3)])
        rel = corners - np.array(local[:2])
        miss = np.abs(np.outer(np.cos(a), rel[:, 1]) - np.outer(np.sin(a), rel[:, 0]))
        assert np.all(miss.min(axis=1) < 1e-7)


def test_scan_points_land_on_the_walls():
    lidar = Lidar(WORLD, LidarConfig(noise_sigma=0.0))
    for local in [(0.0, 0.0, 0.0), (-4.0, 1.0, 0.3), (4.0, -3.0, 2.0), (0.5, -1.2, -1.0)]:
        scan = lidar.scan(compose(WORLD.dock.pose, local), 0.0, np.random.default_rng(0))
        pts = inverse_transform_points(scan.points_world(), WORLD.dock.pose)
        assert len(pts) > 100
        # Each point is on the boundary of some wall rectangle.
        d = np.full(len(pts), np.inf)
        for xmin, xmax, ymin, ymax in WALL_RECTS:
            inside = ((pts[:, 0] >= xmin - 1e-9) & (pts[:, 0] <= xmax + 1e-9)
                      & (pts[:, 1] >= ymin - 1e-9) & (pts[:, 1] <= ymax + 1e-9))
            edge = np.min(np.abs(np.column_stack([pts[:, 0] - xmin, pts[:, 0] - xmax,
                                                  pts[:, 1] - ymin, pts[:, 1] - ymax])), axis=1)
            d = np.where(inside, np.minimum(d, edge), d)
        assert np.max(d) < 1e-9
        # And the vessel-frame points are the ranges along the beam angles.
        pv = scan.points_vessel()
        fin = np.isfinite(scan.ranges)
        np.testing.assert_allclose(np.hypot(pv[:, 0], pv[:, 1]), scan.ranges[fin])


def test_noisy_points_lie_near_the_walls():
    scan = Lidar(WORLD).scan(CENTER, 0.0, np.random.default_rng(5))
    pts = inverse_transform_points(scan.points_world(), WORLD.dock.pose)
    # From the center every return is on an inner face |x| or |y| = 1.95, +- ~4 sigma.
    dist = np.min(np.column_stack([np.abs(pts[:, 0] - 1.95), np.abs(np.abs(pts[:, 1]) - 1.95)]),
                  axis=1)
    assert np.max(dist) < 0.5 and np.median(dist) < 0.1


def test_noise_has_the_configured_sigma():
    for sigma in (0.1, 0.03):
        lidar = Lidar(WORLD, LidarConfig(noise_sigma=sigma))
        true = lidar.cast(CENTER)
        fin = np.isfinite(true)
        rng = np.random.default_rng(11)
        err = np.concatenate([lidar.scan(CENTER, 0.0, rng).ranges[fin] - true[fin]
                              for _ in range(5)])
        assert err.size > 10_000
        assert np.std(err) == pytest.approx(sigma, rel=0.03)
        assert abs(np.mean(err)) < 4 * sigma / math.sqrt(err.size)
    clean = Lidar(WORLD, LidarConfig(noise_sigma=0.0)).scan(CENTER, 0.0, np.random.default_rng(0))
    np.testing.assert_array_equal(clean.ranges, Lidar(WORLD).cast(CENTER))


def test_noise_is_drawn_for_every_beam_whatever_the_scene():
    lidar = Lidar(WORLD)
    rng_hits, rng_none = np.random.default_rng(42), np.random.default_rng(42)
    many = lidar.scan(CENTER, 0.0, rng_hits)
    none = lidar.scan([300.0, 300.0, 0.0], 0.0, rng_none)
    assert np.isfinite(many.ranges).sum() > 2000 and np.isinf(none.ranges).all()
    assert rng_hits.bit_generator.state == rng_none.bit_generator.state
    assert rng_hits.normal() == rng_none.normal()
    # With a pile added, the beams that still see the same wall carry the same noise.
    world_pile = World(obstacles=(Circle(10.5, -5.0, 0.1),))
    a = lidar.scan(CENTER, 0.0, np.random.default_rng(1))
    b = Lidar(world_pile).scan(CENTER, 0.0, np.random.default_rng(1))
    ta, tb = lidar.cast(CENTER), Lidar(world_pile).cast(CENTER)
    same = np.isfinite(ta) & (ta == tb)
    assert (~same & np.isfinite(ta)).sum() > 10  # the pile shadows some beams
    np.testing.assert_array_equal(a.ranges[same] - ta[same], b.ranges[same] - tb[same])


def test_add_noise_keeps_misses_and_clips_to_the_sensor_range():
    cfg = LidarConfig(n_beams=4, max_range=10.0, noise_sigma=1.0)
    rng = np.random.default_rng(0)
    true = np.array([np.inf, 9.999, 0.01, 5.0])
    outs = np.array([add_noise(true, beam_angles(4), np.zeros(3), 0.0, cfg, rng).ranges
                     for _ in range(400)])
    assert np.all(np.isinf(outs[:, 0]))  # a miss stays a miss
    assert np.all(np.isinf(outs[:, 1]) | (outs[:, 1] <= 10.0))  # beyond max range -> no return
    assert np.isinf(outs[:, 1]).mean() == pytest.approx(0.5, abs=0.1)
    assert np.all(outs[:, 2] >= 0.0) and np.any(outs[:, 2] == 0.0)  # no negative ranges
    np.testing.assert_array_equal(true, [np.inf, 9.999, 0.01, 5.0])  # input untouched


def test_scan_metadata_and_validation():
    scan = Lidar(WORLD).scan(CENTER, 1.4, np.random.default_rng(0))
    assert scan.stamp == 1.4 and scan.max_range == 50.0
    np.testing.assert_array_equal(scan.pose, CENTER)
    assert scan.ranges.shape == scan.angles.shape == (N,)
    with pytest.raises(ValueError, match="equal length"):
        Scan(np.zeros(3), np.zeros(4), np.zeros(3), 0.0, 50.0)
    with pytest.raises(ValueError, match=r"pose must have shape \(3,\)"):
        Scan(np.zeros(3), np.zeros(3), np.zeros(2), 0.0, 50.0)


def test_bad_lidar_inputs_rejected():
    with pytest.raises(ValueError, match="noise_sigma must be >= 0, got -0.1"):
        LidarConfig(noise_sigma=-0.1)
    with pytest.raises(ValueError, match="max_range must be > 0, got 0"):
        LidarConfig(max_range=0.0)
    with pytest.raises(ValueError, match=r"n_beams must be an integer in \[1, 36000\], got 0"):
        LidarConfig(n_beams=0)
    with pytest.raises(ValueError, match="pose must be finite, got .*nan"):
        Lidar(WORLD).cast([10.0, math.nan, 0.0])
    with pytest.raises(ValueError, match=r"pose must be \(x, y, psi\)"):
        Lidar(WORLD).cast([10.0, 0.0])


# --------------------------------------------------------------------------- failure modes
def test_default_sensor_draws_only_the_gaussian_noise():
    """The failure modes are off by default and draw nothing: one normal per beam."""
    cfg = LidarConfig()
    assert (cfg.noise_per_m, cfg.dropout, cfg.spurious) == (0.0, 0.0, 0.0)
    true = Lidar(WORLD).cast(CENTER)
    rng_a, rng_b = np.random.default_rng(3), np.random.default_rng(3)
    scan = add_noise(true, beam_angles(N), CENTER, 0.0, cfg, rng_a)
    z = rng_b.normal(0.0, 1.0, N)
    expected = np.maximum(true + z * 0.1, 0.0)
    expected[~np.isfinite(true) | (expected > 50.0)] = np.inf
    np.testing.assert_array_equal(scan.ranges, expected)
    assert rng_a.bit_generator.state == rng_b.bit_generator.state


def test_noise_grows_with_range():
    cfg = LidarConfig(n_beams=2, noise_sigma=0.05, noise_per_m=0.02)
    rng = np.random.default_rng(7)
    true = np.array([5.0, 40.0])
    out = np.array([add_noise(true, beam_angles(2), np.zeros(3), 0.0, cfg, rng).ranges
                    for _ in range(4000)])
    assert np.std(out[:, 0] - 5.0) == pytest.approx(0.05 + 0.02 * 5.0, rel=0.06)
    assert np.std(out[:, 1] - 40.0) == pytest.approx(0.05 + 0.02 * 40.0, rel=0.06)


def test_dropout_reports_no_return_at_the_configured_rate():
    lidar = Lidar(WORLD, LidarConfig(dropout=0.3))
    true = lidar.cast(CENTER)
    hits = np.isfinite(true)
    scan = lidar.scan(CENTER, 0.0, np.random.default_rng(2))
    lost = np.isinf(scan.ranges[hits]).mean()
    assert lost == pytest.approx(0.3, abs=0.03)
    assert not np.isnan(scan.ranges).any()  # a real driver reports inf, not NaN
    # the survivors carry the ordinary noise
    kept = hits & np.isfinite(scan.ranges)
    assert np.std(scan.ranges[kept] - true[kept]) == pytest.approx(0.1, rel=0.05)
    assert np.isinf(Lidar(WORLD, LidarConfig(dropout=1.0)).scan(
        CENTER, 0.0, np.random.default_rng(0)).ranges).all()


def test_spray_returns_short_ranges_on_any_beam():
    lidar = Lidar(WORLD, LidarConfig(spurious=0.05, spurious_range=4.0))
    far = [300.0, 300.0, 0.0]  # nothing in range: every finite return is spray
    scans = [lidar.scan(far, 0.0, np.random.default_rng(k)).ranges for k in range(4)]
    r = np.concatenate(scans)
    spray = r[np.isfinite(r)]
    assert spray.size / r.size == pytest.approx(0.05, abs=0.01)
    assert spray.min() >= 0.0 and spray.max() < 4.0
    assert np.mean(spray) == pytest.approx(2.0, abs=0.15)  # uniform on [0, 4)
    # a spray droplet farther than the wall does not hide it: the nearer return wins
    near = Lidar(WORLD, LidarConfig(spurious=1.0, spurious_range=5.0, noise_sigma=0.0))
    true = near.cast(CENTER)
    out = near.scan(CENTER, 0.0, np.random.default_rng(1)).ranges
    assert np.all(out <= np.where(np.isfinite(true), true, np.inf))
    assert np.all(np.isfinite(out))


def test_failure_modes_do_not_depend_on_the_scene():
    """Dropout and spray are drawn for every beam: the stream is the same in any world."""
    cfg = LidarConfig(dropout=0.2, spurious=0.1, noise_per_m=0.01)
    ra, rb = np.random.default_rng(9), np.random.default_rng(9)
    Lidar(WORLD, cfg).scan(CENTER, 0.0, ra)
    Lidar(WORLD, cfg).scan([300.0, 300.0, 0.0], 0.0, rb)
    assert ra.bit_generator.state == rb.bit_generator.state


@pytest.mark.parametrize("kwargs,match", [
    ({"noise_per_m": -0.01}, r"noise_per_m must be in \[0, 0.1\], got -0.01"),
    ({"noise_per_m": 0.2}, r"noise_per_m must be in \[0, 0.1\], got 0.2"),
    ({"dropout": 1.5}, r"dropout must be in \[0, 1\], got 1.5"),
    ({"dropout": math.nan}, "dropout must be a finite number"),
    ({"spurious": -0.1}, r"spurious must be in \[0, 1\], got -0.1"),
    ({"spurious": "a"}, "spurious must be a number"),
    ({"spurious_range": 0.0}, "spurious_range must be > 0, got 0"),
])
def test_bad_failure_mode_values_rejected(kwargs, match):
    with pytest.raises(ValueError, match=match):
        LidarConfig(**kwargs)


def test_failure_modes_load_from_toml(tmp_path):
    from mppidock.config import load_config

    f = tmp_path / "harsh.toml"
    f.write_text("[lidar]\nnoise_sigma = 0.3\ndropout = 0.3\nspurious = 0.02\n")
    cfg = load_config(str(f))
    assert (cfg.lidar.noise_sigma, cfg.lidar.dropout, cfg.lidar.spurious) == (0.3, 0.3, 0.02)
    f.write_text("[lidar]\ndropout = 2\n")
    with pytest.raises(ValueError, match=r"lidar: dropout must be in \[0, 1\], got 2"):
        load_config(str(f))


def test_culled_caster_gives_the_full_casters_ranges_bit_for_bit():
    """cast_beams (each wall against the beams within its angular extent, what Lidar.cast
    uses) returns exactly cast_rays' ranges (every beam against every wall): random walls
    and circles, sensors on a wall's line, on an endpoint, inside a circle."""
    rng = np.random.default_rng(7)
    segs = np.vstack([rng.uniform(-20, 20, (25, 4)), WORLD.segment_array(),
                      [[1.0, 0.0, 5.0, 0.0], [2.0, 2.0, 2.0, 2.0], [1e-7, -1.0, 1e-7, 1.0]]])
    circ = np.vstack([np.column_stack([rng.uniform(-20, 20, (5, 2)), rng.uniform(0.1, 3, 5)]),
                      [[0.5, 0.0, 1.0]]])
    for n in (N, 360, 7):
        ang = beam_angles(n)
        for k in range(150):
            ox, oy = rng.uniform(-25, 25, 2)
            psi = float(rng.choice([0.0, math.pi, -math.pi, rng.uniform(-4, 4)]))
            if k % 5 == 0:  # on a wall's endpoint or just off it
                ox, oy = segs[k % len(segs), 0], segs[k % len(segs), 1] + [0.0, 1e-9, 1e-3][k % 3]
            elif k % 5 == 1:  # on the line of the horizontal wall
                oy = 0.0
            full = cast_rays(ox, oy, psi, ang, segs, circ, 50.0)
            culled = cast_beams(ox, oy, psi, ang, segs, circ, 50.0)
            assert np.array_equal(full, culled), (n, ox, oy, psi)
    pose = CENTER + [0.3, 0.1, 0.2]
    assert np.array_equal(Lidar(WORLD).cast(pose), cast_rays(
        *pose, beam_angles(N), WORLD.segment_array(), WORLD.circle_array(), 50.0))


@pytest.mark.parametrize("cfg", [LidarConfig(), LidarConfig(noise_per_m=0.02),
                                 LidarConfig(noise_sigma=0.5, max_range=10.0)])
def test_compiled_range_noise_gives_the_numpy_formulas_numbers(cfg):
    # add_noise's step 1 (compiled) against its numpy form, the same draws, on hits, misses,
    # a NaN, zero and ranges at and around the maximum
    n = cfg.n_beams
    g = np.random.default_rng(11)
    true = np.where(g.random(n) < 0.4, g.random(n) * 1.2 * cfg.max_range, np.inf)
    true[:6] = [0.0, 1e-3, cfg.max_range - 1e-3, cfg.max_range, cfg.max_range + 1e-3, np.nan]
    z = np.random.default_rng(3).normal(0.0, 1.0, n)
    if cfg.noise_per_m > 0.0:
        noise = z * (cfg.noise_sigma + cfg.noise_per_m * np.where(np.isfinite(true), true, 0.0))
    else:
        noise = z * cfg.noise_sigma
    want = np.maximum(true + noise, 0.0)
    want[~np.isfinite(true) | (want > cfg.max_range)] = np.inf
    got = add_noise(true, beam_angles(n), np.zeros(3), 0.0, cfg, np.random.default_rng(3))
    assert got.ranges.tobytes() == want.tobytes()
