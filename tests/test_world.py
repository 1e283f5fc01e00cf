"""World geometry (the U berth, obstacles, frames) and exact hull clearance / collision."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mppidock.config import DockConfig, VesselParams
from mppidock.world.collision import (
    CollisionChecker,
    circle_polygon_distance,
    hull_polygon,
    polygon_distance,
)
from mppidock.world.geometry import (
    Box,
    Circle,
    World,
    compose,
    dock_wall_segments_local,
    dock_walls,
    inverse_transform_points,
    relative,
    transform_points,
    wrap_angle,
)

# docs/model.md, "The berth": wall center lines in the dock frame, thickness 0.1 m.
WALL_TABLE = np.array([
    [-2.0, -2.0, 2.0, -2.0],  # starboard side wall
    [-2.0, 2.0, 2.0, 2.0],  # port side wall
    [2.0, -2.05, 2.0, 2.05],  # back wall
])
# The same walls as rectangles [xmin, xmax, ymin, ymax] in the dock frame.
WALL_RECTS = np.array([
    [-2.0, 2.0, -2.05, -1.95],
    [-2.0, 2.0, 1.95, 2.05],
    [1.95, 2.05, -2.05, 2.05],
])

coord = st.floats(-50.0, 50.0, allow_nan=False)
angle = st.floats(-math.pi, math.pi)
dock_poses = st.tuples(coord, coord, angle)


def rect_of(corners_local: np.ndarray) -> np.ndarray:
    """Axis-aligned ``[xmin, xmax, ymin, ymax]`` of ``(4, 2)`` corners."""
    return np.array([corners_local[:, 0].min(), corners_local[:, 0].max(),
                     corners_local[:, 1].min(), corners_local[:, 1].max()])


def center_line(box: Box) -> np.ndarray:
    """``(2, 2)`` end points of a box's long center line."""
    c = box.corners()  # [(+l, +w), (-l, +w), (-l, -w), (+l, -w)] in the box frame
    return np.array([(c[0] + c[3]) / 2, (c[1] + c[2]) / 2])


# --- the berth ------------------------------------------------------------------------------

def test_default_dock_matches_reference_table():
    dock = DockConfig()
    assert (dock.x, dock.y, dock.yaw) == (10.0, -5.0, 0.0)  # paper's dock center
    np.testing.assert_allclose(dock_wall_segments_local(dock), WALL_TABLE, atol=1e-15)
    # Inner width between wall faces 3.9 m, 4.0 m between center lines.
    assert WALL_RECTS[1, 2] - WALL_RECTS[0, 3] == pytest.approx(3.9)


@settings(max_examples=50, deadline=None)
@given(dock_poses)
def test_dock_walls_at_any_pose(pose):
    dock = DockConfig(x=pose[0], y=pose[1], yaw=pose[2])
    walls = dock_walls(dock)
    assert [w.name for w in walls] == ["starboard wall", "port wall", "back wall"]
    for wall, rect, line in zip(walls, WALL_RECTS, WALL_TABLE, strict=True):
        local = inverse_transform_points(wall.corners(), dock.pose)
        np.testing.assert_allclose(rect_of(local), rect, atol=1e-9)
        # Every corner is a corner of the table's rectangle (it is a rectangle, not rotated).
        for p in local:
            assert min(abs(p[0] - rect[0]), abs(p[0] - rect[1])) < 1e-9
            assert min(abs(p[1] - rect[2]), abs(p[1] - rect[3])) < 1e-9
        ends = inverse_transform_points(center_line(wall), dock.pose)
        got = sorted(map(tuple, np.round(ends, 9)))
        want = sorted([(line[0], line[1]), (line[2], line[3])])
        np.testing.assert_allclose(got, want, atol=1e-9)
        assert wall.width == pytest.approx(0.1)


def test_dock_corners_at_a_rotated_pose_by_hand():
    # Dock at (3, 4) turned +90 deg: dock +x is world +y, dock +y is world -x.
    dock = DockConfig(x=3.0, y=4.0, yaw=math.pi / 2)
    back = dock_walls(dock)[2]
    # Back wall spans dock x 1.95..2.05, y -2.05..2.05 -> world x 0.95..5.05, y 5.95..6.05.
    c = back.corners()
    np.testing.assert_allclose([c[:, 0].min(), c[:, 0].max(), c[:, 1].min(), c[:, 1].max()],
                               [0.95, 5.05, 5.95, 6.05], atol=1e-12)
    stbd = dock_walls(dock)[0]
    # Starboard wall: dock y -2.05..-1.95 -> world x 4.95..5.05, dock x -2..2 -> world y 2..6.
    c = stbd.corners()
    np.testing.assert_allclose([c[:, 0].min(), c[:, 0].max(), c[:, 1].min(), c[:, 1].max()],
                               [4.95, 5.05, 2.0, 6.0], atol=1e-12)


def test_dock_dimensions_are_configuration():
    dock = DockConfig(x=0.0, y=0.0, width=6.0, depth=8.0, wall_thickness=0.2)
    np.testing.assert_allclose(dock_wall_segments_local(dock),
                               [[-4, -3, 4, -3], [-4, 3, 4, 3], [4, -3.1, 4, 3.1]])
    back = dock_walls(dock)[2]
    assert (back.length, back.width) == pytest.approx((6.2, 0.2))


@settings(max_examples=50, deadline=None)
@given(dock_poses)
def test_entry_point_is_2m_out_through_the_open_face(pose):
    world = World(dock=DockConfig(x=pose[0], y=pose[1], yaw=pose[2]))
    entry = world.entry_point()
    # Dock frame (-2, 0): the middle of the open face.
    np.testing.assert_allclose(inverse_transform_points(entry[None], world.dock.pose)[0],
                               [-2.0, 0.0], atol=1e-9)
    assert np.linalg.norm(entry - world.dock.pose[:2]) == pytest.approx(2.0)
    np.testing.assert_array_equal(world.docked_pose(), world.dock.pose)


def test_default_entry_point_and_docked_pose():
    world = World()
    np.testing.assert_allclose(world.entry_point(), [8.0, -5.0], atol=1e-12)
    np.testing.assert_array_equal(world.docked_pose(), [10.0, -5.0, 0.0])


def test_obstacles_boxes_and_circles():
    box = Box(0.0, 0.0, 0.3, 2.0, 1.0, name="pontoon")
    pile = Circle(5.0, 1.0, 0.25, name="pile")
    world = World(obstacles=(box, pile))
    assert world.boxes[:3] == world.walls and world.boxes[3] is box
    assert world.circles == (pile,)
    assert world.segment_array().shape == (16, 4)  # 4 boxes x 4 edges, walls first
    np.testing.assert_array_equal(world.segment_array()[12:], box.edges())
    np.testing.assert_array_equal(world.circle_array(), [[5.0, 1.0, 0.25]])
    assert world.polygon_array().shape == (4, 4, 2)
    # Box corners: CCW, the right size.
    c = box.corners()
    area = 0.5 * np.sum(c[:, 0] * np.roll(c[:, 1], -1) - np.roll(c[:, 0], -1) * c[:, 1])
    assert area == pytest.approx(2.0)  # positive: counter-clockwise
    np.testing.assert_allclose(np.linalg.norm(c[0] - c[1]), 2.0)
    np.testing.assert_allclose(np.linalg.norm(c[1] - c[2]), 1.0)
    assert World().circle_array().shape == (0, 3)


def test_bad_geometry_rejected():
    with pytest.raises(ValueError, match="width must be > 0, got -4.0"):
        DockConfig(width=-4.0)
    with pytest.raises(ValueError, match="depth must be > 0, got 0.0"):
        DockConfig(depth=0.0)
    with pytest.raises(ValueError, match="yaw must be a finite number, got nan"):
        DockConfig(yaw=math.nan)
    with pytest.raises(ValueError, match="x must be a finite number, got inf"):
        DockConfig(x=math.inf)
    with pytest.raises(ValueError, match="wall_thickness"):
        DockConfig(wall_thickness=2.5)
    with pytest.raises(ValueError, match="box length must be a finite number > 0, got -1.0"):
        Box(0.0, 0.0, 0.0, -1.0, 1.0)
    with pytest.raises(ValueError, match="pontoon width .* got nan"):
        Box(0.0, 0.0, 0.0, 1.0, math.nan, name="pontoon")
    with pytest.raises(ValueError, match="box pose must be finite, got nan"):
        Box(math.nan, 0.0, 0.0, 1.0, 1.0)
    with pytest.raises(ValueError, match="circle radius must be a finite number > 0, got -0.5"):
        Circle(0.0, 0.0, -0.5)
    with pytest.raises(ValueError, match="obstacles must be Box, Circle or Polygon, got tuple"):
        World(obstacles=((0.0, 0.0),))


# --- frames ---------------------------------------------------------------------------------

@given(dock_poses, st.tuples(coord, coord, angle))
def test_compose_and_relative_are_inverses(parent, local):
    world_pose = compose(parent, local)
    back = relative(parent, world_pose)
    np.testing.assert_allclose(back[:2], local[:2], atol=1e-9)
    assert math.cos(back[2] - local[2]) == pytest.approx(1.0)
    assert -math.pi <= world_pose[2] < math.pi and -math.pi <= back[2] < math.pi
    pts = np.array([[1.0, 2.0], [-3.0, 0.5]])
    np.testing.assert_allclose(inverse_transform_points(transform_points(pts, parent), parent),
                               pts, atol=1e-9)


@given(dock_poses, st.tuples(coord, coord, angle))
def test_relative_gives_the_numbers_of_the_array_transforms(parent, world_pose):
    # relative() is written out on scalars; it must give inverse_transform_points' and
    # wrap_angle's numbers to the bit (the observation and the logs depend on them).
    got = relative(parent, world_pose)
    xy = inverse_transform_points(np.asarray(world_pose, float)[None, :2], parent)[0]
    yaw = float(wrap_angle(world_pose[2] - parent[2]))
    assert got.tolist() == [xy[0], xy[1], yaw]


def test_yaw_just_below_minus_pi_wraps_to_minus_pi():
    below = float(np.nextafter(-math.pi, -math.inf))
    assert compose((0, 0, below), (0, 0, 0))[2] == -math.pi
    assert relative((0, 0, 0), (0, 0, below))[2] == -math.pi


# --- clearance and collision ----------------------------------------------------------------

# Dock at the origin, unrotated: wall faces at dock-frame coordinates (WALL_RECTS).
ORIGIN_WORLD = World(dock=DockConfig(x=0.0, y=0.0, yaw=0.0))
# Dock far away; one box obstacle with exactly representable faces (y = -0.75 on top).
FAR = DockConfig(x=500.0, y=500.0)
BOX_WORLD = World(dock=FAR, obstacles=(Box(0.0, -1.0, 0.0, 4.0, 0.5),))


def test_hull_polygon_corners():
    hull = hull_polygon([1.0, 2.0, math.pi / 2])
    # 1.0 x 0.5 hull turned 90 deg: bow at (1, 2.5), spans x 0.75..1.25, y 1.5..2.5.
    np.testing.assert_allclose(sorted(map(tuple, hull)),
                               sorted([(1.25, 2.5), (0.75, 2.5), (0.75, 1.5), (1.25, 1.5)]),
                               atol=1e-12)


def test_touching_pose_has_zero_clearance_and_collides():
    checker = CollisionChecker(BOX_WORLD)
    # Hull bottom side at y = -0.5 - 0.25 = -0.75, exactly on the box's top face.
    assert checker.clearance([0.0, -0.5, 0.0]) == 0.0
    assert checker.collides([0.0, -0.5, 0.0])
    # Against a dock wall, to rounding: hull side on the starboard wall's inner face.
    wall = CollisionChecker(ORIGIN_WORLD)
    assert abs(wall.clearance([0.0, -1.95 + 0.25, 0.0])) < 1e-12


@pytest.mark.parametrize("pose,gap", [
    ((0.0, -0.4, 0.0), 0.1),  # hull bottom at -0.65, box top at -0.75
    ((0.0, 0.0, 0.0), 0.5),
    ((0.0, 0.25, math.pi / 2), 0.5),  # turned: half length 0.5 below the center -> -0.25
])
def test_separated_pose_with_known_gap(pose, gap):
    checker = CollisionChecker(BOX_WORLD)
    assert checker.clearance(pose) == pytest.approx(gap, abs=1e-12)
    assert not checker.collides(pose)


@pytest.mark.parametrize("pose,gap", [
    ((0.0, 0.0, 0.0), 1.45),  # docked at the center: bow 0.5 from center, back face at 1.95
    ((0.6, 0.5, 0.0), 0.85),  # bow at 1.1 -> 0.85 to the back wall (1.2 to the port wall)
    ((0.0, 0.0, math.pi / 2), 1.45),  # turned across the berth: 1.95 - 0.5 to the side walls
    ((-1.0, -1.2, 0.0), 0.5),  # hull side at -1.45, starboard face at -1.95
    # Outside, beyond the back-port corner (2.05, 2.05): corner to corner (0.3, 0.4) -> 0.5.
    ((2.05 + 0.5 + 0.3, 2.05 + 0.25 + 0.4, 0.0), 0.5),
    # Outside the open face, off the end of the starboard wall (x = -2): 0.7 in x.
    ((-2.0 - 0.5 - 0.7, -2.0, 0.0), 0.7),
])
def test_clearance_to_dock_walls(pose, gap):
    assert CollisionChecker(ORIGIN_WORLD).clearance(pose) == pytest.approx(gap, abs=1e-12)


@pytest.mark.parametrize("pose,depth", [
    ((0.0, -1.95 + 0.25 - 0.03, 0.0), 0.03),  # 3 cm into the starboard wall
    ((0.0, -2.04 + 0.25, 0.0), 0.09),  # 9 cm in: pushing back out (0.09) beats through (0.51)
    ((1.45 + 0.1, 0.0, 0.0), 0.1),  # bow 10 cm into the back wall
    # Straddling the back wall (hull x 1.5..2.5, wall 1.95..2.05): 0.55 either way out, not
    # the 0.1 m the projections share.
    ((2.0, 0.0, 0.0), 0.55),
])
def test_overlapping_pose_has_negative_clearance(pose, depth):
    checker = CollisionChecker(ORIGIN_WORLD)
    assert checker.clearance(pose) == pytest.approx(-depth, abs=1e-12)
    assert checker.collides(pose)


def test_clearance_with_a_dock_at_an_arbitrary_pose():
    dock = DockConfig(x=-3.0, y=7.0, yaw=2.2)
    checker = CollisionChecker(World(dock=dock))
    for local, gap in [((0.0, 0.0, 0.0), 1.45), ((-1.0, -1.2, 0.0), 0.5),
                       ((0.0, -1.95 + 0.25 - 0.03, 0.0), -0.03)]:
        assert checker.clearance(compose(dock.pose, local)) == pytest.approx(gap, abs=1e-9)


@pytest.mark.parametrize("center,radius,expected", [
    ((0.0, 1.0), 0.3, 0.45),  # hull top at 0.25; 1.0 - 0.25 - 0.3
    ((0.0, 0.5), 0.25, 0.0),  # touching: 0.5 - 0.25 - 0.25
    ((0.0, 0.5), 0.3, -0.05),  # 5 cm overlap: 0.5 - 0.25 - 0.3
    ((0.0, 0.45), 0.3, -0.1),  # 0.45 - 0.25 - 0.3
    ((0.5 + 0.3, 0.25 + 0.4), 0.2, 0.3),  # off the bow-port corner: 0.5 - 0.2
    ((0.1, 0.05), 0.1, -0.3),  # center inside the hull: 0.2 to the nearest side + radius
])
def test_circle_clearance(center, radius, expected):
    world = World(dock=FAR, obstacles=(Circle(center[0], center[1], radius),))
    checker = CollisionChecker(world)
    assert checker.clearance([0.0, 0.0, 0.0]) == pytest.approx(expected, abs=1e-12)
    assert checker.collides([0.0, 0.0, 0.0]) == (expected <= 0.0)
    # The standalone function agrees, and is symmetric in which side of the hull faces it.
    hull = hull_polygon([0.0, 0.0, math.pi])
    assert circle_polygon_distance(-center[0], -center[1], radius, hull) == pytest.approx(
        expected, abs=1e-12)


def test_clearance_rejects_bad_pose():
    checker = CollisionChecker(BOX_WORLD)
    with pytest.raises(ValueError, match="pose must be finite"):
        checker.clearance([0.0, math.nan, 0.0])


def _rect(cx, cy, hx, hy):
    return np.array([[cx + hx, cy + hy], [cx - hx, cy + hy], [cx - hx, cy - hy],
                     [cx + hx, cy - hy]])


@settings(max_examples=200, deadline=None)
@given(st.tuples(coord, coord, st.floats(0.05, 3.0), st.floats(0.05, 3.0)),
       st.tuples(coord, coord, st.floats(0.05, 3.0), st.floats(0.05, 3.0)), angle)
def test_polygon_distance_of_rectangles_is_analytic(ra, rb, theta):
    """Axis-aligned rectangles: gap = |(max(0, gx), max(0, gy))|, penetration = -min overlap;
    rotating both together changes nothing."""
    a, b = _rect(*ra), _rect(*rb)
    gx = abs(ra[0] - rb[0]) - ra[2] - rb[2]
    gy = abs(ra[1] - rb[1]) - ra[3] - rb[3]
    expected = math.hypot(max(gx, 0.0), max(gy, 0.0)) if max(gx, gy) > 0 else max(gx, gy)
    assert polygon_distance(a, b) == pytest.approx(expected, abs=1e-9)
    assert polygon_distance(b, a) == pytest.approx(expected, abs=1e-9)
    c, s = math.cos(theta), math.sin(theta)
    rot = np.array([[c, -s], [s, c]])
    assert polygon_distance(a @ rot.T, b @ rot.T) == pytest.approx(expected, abs=1e-9)


def test_vessel_size_is_used():
    big = CollisionChecker(ORIGIN_WORLD, VesselParams(length=2.0, beam=1.0))
    assert big.clearance([0.0, 0.0, 0.0]) == pytest.approx(1.95 - 1.0)


def test_entry_point_is_one_formula_for_world_and_estimates():
    """The world's entry point and a dock estimate's are frames.entry_point_xy's numbers:
    ``offset`` out through the open face (toward -x of the dock frame)."""
    from mppidock.perception.estimate import entry_point
    from mppidock.world.frames import entry_point_xy
    from mppidock.world.geometry import World

    for x, y, yaw in [(10.0, -5.0, 0.0), (-3.2, 7.7, 2.4), (0.0, 0.0, -math.pi)]:
        dock = DockConfig(x=x, y=y, yaw=yaw)
        ex, ey = entry_point_xy(x, y, yaw, dock.entry_offset)
        assert math.hypot(ex - x, ey - y) == pytest.approx(dock.entry_offset)
        # through the open face: the entry point lies at -entry_offset along the dock's +x
        assert (ex - x) * math.cos(yaw) + (ey - y) * math.sin(yaw) == pytest.approx(
            -dock.entry_offset)
        assert World(dock=dock).entry_point().tolist() == [ex, ey]
        assert entry_point(np.array([x, y]), yaw, dock.entry_offset).tolist() == [ex, ey]
