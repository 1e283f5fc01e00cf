"""Wall candidates from lines that run on past a wall or are broken by a shadow."""

import math

import numpy as np

from mppidock.perception.config import PerceptionConfig
from mppidock.perception.linejoin import cut_long_lines, join_collinear, step_parts
from mppidock.perception.lines import extract_lines

CFG = PerceptionConfig()
ORIGIN = np.array([2.0, -10.0])


def _run(x0, x1, step, rng, y=0.0):
    x = np.arange(x0, x1, step)
    return np.column_stack([x, y + rng.normal(0.0, 0.03, x.size)])


def test_a_wall_run_on_into_a_box_face_is_cut_at_the_gap():
    rng = np.random.default_rng(0)
    # a 4.1 m wall and, 0.5 m beyond its end, a 1 m box face on the same line
    pts = np.vstack([_run(0.0, 4.1, 0.03, rng), _run(4.6, 5.6, 0.03, rng)])
    lines = extract_lines(pts, ORIGIN, CFG, np.random.default_rng(1))
    assert max(ln.length for ln in lines) > 5.0  # one line across the gap: too long
    out = cut_long_lines(pts, lines, 4.7, ORIGIN, CFG)
    pieces = out[len(lines):]
    assert any(abs(ln.length - 4.1) < 0.1 for ln in pieces)
    assert all(ln.length <= 4.7 for ln in pieces)


def test_a_long_line_without_a_gap_is_kept_whole():
    rng = np.random.default_rng(2)
    pts = _run(0.0, 6.0, 0.03, rng)
    lines = extract_lines(pts, ORIGIN, CFG, np.random.default_rng(3))
    assert cut_long_lines(pts, lines, 4.7, ORIGIN, CFG) == lines


def test_pieces_of_a_shadowed_wall_are_joined():
    rng = np.random.default_rng(4)
    # a 4 m wall with a 1.5 m shadow in the middle (something in front of it)
    a, b = _run(0.0, 1.2, 0.03, rng), _run(2.7, 4.0, 0.03, rng)
    pts = np.vstack([a, b])
    lines = extract_lines(pts, ORIGIN, CFG, np.random.default_rng(5))
    assert len(lines) == 2 and all(ln.length < 1.5 for ln in lines)
    joined = join_collinear(pts, lines, 4.7, ORIGIN, CFG)[len(lines):]
    assert len(joined) == 1 and abs(joined[0].length - 3.97) < 0.1
    # parallel but offset by more than the inlier band: two walls, not one
    c = _run(2.7, 4.0, 0.03, rng, y=0.6)
    pts2 = np.vstack([a, c])
    lines2 = extract_lines(pts2, ORIGIN, CFG, np.random.default_rng(5))
    assert join_collinear(pts2, lines2, 4.7, ORIGIN, CFG) == lines2


def test_a_side_wall_tilted_by_a_boat_past_the_open_face_is_refit():
    from mppidock.perception.linejoin import refit_near_parallel
    from mppidock.perception.lines import _make_line

    rng = np.random.default_rng(6)
    origin = np.array([-10.0, 0.0])  # in front of the open face (x = -2)
    # inner faces of the side walls of a 4 m berth: one seen over x in [-2, 0.5]; a boat
    # moored past the open face, 0.4-0.65 m outboard of that wall's line, seen beyond it
    wall = _run(-2.0, 0.5, 0.02, rng, y=1.95)
    bx = np.arange(-3.2, -2.05, 0.02)
    boat = np.column_stack([bx, 2.35 + 0.25 * (-2.05 - bx) / 1.15
                            + rng.normal(0.0, 0.03, bx.size)])
    other = _run(-2.0, 2.0, 0.02, rng, y=-1.95)
    pts = np.vstack([wall, boat, other])
    n1 = wall.shape[0] + boat.shape[0]
    tilted = _make_line(pts[:n1], np.arange(n1), origin)
    partner = _make_line(pts[n1:], np.arange(n1, pts.shape[0]), origin)
    lines = [tilted, partner]
    da = abs((tilted.angle - partner.angle + np.pi / 2) % np.pi - np.pi / 2)
    assert CFG.parallel_tol < da < 2 * CFG.parallel_tol  # the pair misses the parallel test
    out = refit_near_parallel(pts, lines, 4.0, 0.1, 4.7, origin, CFG)
    assert out, "no refit of the tilted pair"
    best = min(out, key=lambda r: abs((r[2].angle - r[3].angle + np.pi / 2) % np.pi
                                      - np.pi / 2))
    i, j, a, b = best
    assert (i, j) == (0, 1) and b is partner
    assert abs((a.angle - partner.angle + np.pi / 2) % np.pi - np.pi / 2) < np.radians(1.0)
    assert a.ends[:, 0].min() > -2.1  # the boat's returns are left out
    # two walls parallel within their fit noise are left alone
    assert refit_near_parallel(pts, [_make_line(wall, np.arange(wall.shape[0]), origin),
                                     partner], 4.0, 0.1, 4.7, origin, CFG) == []


def test_a_wall_continued_by_a_face_beside_its_line_is_cut_at_the_step():
    rng = np.random.default_rng(6)
    # a 4.1 m wall and, right after its end with no gap, a 1.2 m boat face 0.15 m beside
    # its line (inside the inlier band): one line 5.3 m long that no gap cut can split
    pts = np.vstack([_run(0.0, 4.1, 0.03, rng), _run(4.1, 5.3, 0.03, rng, y=0.15)])
    lines = extract_lines(pts, ORIGIN, CFG, np.random.default_rng(7))
    assert len(lines) == 1 and lines[0].length > 5.0
    a, b = step_parts(pts, lines[0], ORIGIN, CFG)
    assert abs(a.length - 4.1) < 0.1 and abs(b.length - 1.2) < 0.1
    pieces = cut_long_lines(pts, lines, 4.7, ORIGIN, CFG)[len(lines):]
    assert any(abs(ln.length - 4.1) < 0.1 for ln in pieces)
    # the same with the face turned 8 deg instead of offset: also two surfaces
    x = np.arange(4.1, 5.3, 0.03)
    turned = np.column_stack([x, (x - 4.1) * math.tan(math.radians(8.0))
                              + rng.normal(0.0, 0.03, x.size)])
    pts2 = np.vstack([_run(0.0, 4.1, 0.03, rng), turned])
    line2 = extract_lines(pts2, ORIGIN, CFG, np.random.default_rng(7))[0]
    assert step_parts(pts2, line2, ORIGIN, CFG) is not None


def test_a_straight_wall_has_no_step():
    for seed in range(5):
        rng = np.random.default_rng(10 + seed)
        pts = _run(0.0, 6.0, 0.03, rng)
        lines = extract_lines(pts, ORIGIN, CFG, np.random.default_rng(seed))
        assert step_parts(pts, lines[0], ORIGIN, CFG) is None
