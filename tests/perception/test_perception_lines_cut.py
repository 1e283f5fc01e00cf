"""Wall candidates from lines that run on past a wall or are broken by a shadow."""

import numpy as np

from mppidock.perception.config import PerceptionConfig
from mppidock.perception.lines import cut_long_lines, extract_lines, join_collinear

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
