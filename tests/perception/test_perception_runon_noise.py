"""A side wall's line that runs on into a quay face, and wall fits under heavy range noise
(docs/perception.md, "A wall's line that runs on past its end", "Noisy walls: the fit tilts
toward the beams")."""

from __future__ import annotations

import math

import numpy as np
import pytest
from _perception_helpers import nominal, view

from mppidock.config import DockConfig
from mppidock.perception import detect_dock
from mppidock.perception.lines import tls_fit
from mppidock.perception.noisefit import debiased_line
from mppidock.perception.ufit import _anchors
from mppidock.world.geometry import Box, compose

DOCK = DockConfig(x=12.0, y=-3.0, yaw=0.7)


def _err(est, dock=DOCK):
    c = float(np.hypot(*(est.center - dock.pose[:2])))
    o = abs(math.degrees((est.theta - dock.yaw + math.pi) % (2 * math.pi) - math.pi))
    return c, o


def _quay(gap: float) -> Box:
    """A 30 m quay, 2 m thick, its face ``gap`` behind the back wall's outer face."""
    q = compose(DOCK.pose, (2.05 + gap + 1.0, 0.0, math.pi / 2))
    return Box(float(q[0]), float(q[1]), float(q[2]), 30.0, 2.0)


def test_an_extent_longer_than_the_wall_is_also_anchored_at_either_end():
    assert _anchors(-2.0, 2.0, 4.0, 0.25) == [0.0]
    got = _anchors(-2.0, 2.65, 4.0, 0.25)  # ran on 0.65 m past the wall's end
    assert got[0] == pytest.approx(0.325) and got[1:] == pytest.approx([0.0, 0.65])


@pytest.mark.parametrize("local", [(-3.0, 7.5), (-8.0, 10.4)], ids=["pair", "full"])
def test_berth_half_a_metre_before_a_quay_is_not_placed_too_deep(local):
    """Seen from in front and beside, the port wall's line runs on 0.5-0.7 m into the quay
    face; the pair was placed at the middle of that extent (0.3 m too deep), or read with
    the quay face beside the wall as the back wall (0.55 m too deep). Now within 0.1 m."""
    _found_before_quay(local, 0.1)


@pytest.mark.parametrize("local", [(-2.5, -5.6)])
def test_quay_face_beyond_a_wall_end_is_not_the_berth_corner(local):
    """Seen from outside the starboard wall, its line runs on into the quay face 0.5 m past
    the back wall: cut where the quay face crosses it (crossing.cut_at_crossings), and the
    quay face that crosses the wall's line is no side wall of an L turned 90 deg."""
    _found_before_quay(local, 0.15)


def _found_before_quay(local, center_tol: float) -> None:
    """The berth with a quay face 0.5 m behind it, seen from ``local`` (two noise seeds):
    found, its center within ``center_tol`` [m] and its heading within 2 deg."""
    for seed in (1, 2):
        est = detect_dock(view(DOCK, local, seed=seed, obstacles=(_quay(0.5),)),
                          nominal(DOCK))
        assert est.status != "none"
        c, o = _err(est)
        assert c < center_tol and o < 2.0


def _wall_returns(sigma: float, rng: np.random.Generator, r0: float = 20.0,
                  phi: float = math.radians(45.0)):
    """A 4 m wall along x, seen from the origin at incidence ``phi`` from ``r0``, 0.1 deg
    beams, range noise ``sigma``: returns (K, 2)."""
    cx, cy = r0 * math.sin(phi), r0 * math.cos(phi)
    a = np.arange(math.atan2(cy, cx + 2.0), math.atan2(cy, cx - 2.0), math.radians(0.1))
    b = np.column_stack([np.cos(a), np.sin(a)])
    r = cy / b[:, 1] + rng.normal(0.0, sigma, a.size)
    return b * r[:, None]


def test_noise_corrected_fit_removes_the_tilt_toward_the_beams():
    """Total least squares turns a wall seen at 45 deg under 0.3 m range noise by ~1.8 deg
    toward the beams (20 draws: mean well above 1 deg); the corrected fit does not."""
    from mppidock.perception.lines import _make_line

    rng = np.random.default_rng(5)
    tls, fixed = [], []
    for _ in range(20):
        p = _wall_returns(0.3, rng)
        n, _, _ = tls_fit(p)
        tls.append(math.degrees(math.atan2(n[0], n[1])))  # normal's tilt off +-y
        ln = _make_line(p, np.arange(p.shape[0]), np.zeros(2))
        m = debiased_line(p, ln, np.zeros(2), 0.3).normal
        fixed.append(math.degrees(math.atan2(m[0], m[1])))
    tls = [(t + 90.0) % 180.0 - 90.0 for t in tls]
    fixed = [(t + 90.0) % 180.0 - 90.0 for t in fixed]
    assert abs(np.mean(tls)) > 1.2
    assert abs(np.mean(fixed)) < 0.5


def test_noisy_oblique_views_give_the_heading_better():
    """Range noise 0.3 m, the berth seen obliquely from in front and beside (mostly the two
    side walls): over 36 scans the heading errs 1.2 deg on average with the corrected fits
    and the refit reading, 1.7 deg without them."""
    errs = []
    for local in ((-16.0, 22.0), (-20.0, -28.0), (-12.0, 16.0), (-25.0, 20.0),
                  (-10.0, -14.0), (-18.0, 30.0)):
        for seed in range(6):
            est = detect_dock(view(DOCK, local, sigma=0.3, seed=seed), nominal(DOCK))
            assert est.status != "none"
            errs.append(_err(est)[1])
    assert float(np.mean(errs)) < 1.45


def test_over_long_line_is_cut_where_another_crosses_it():
    """A 4 m wall along y = 0 whose line ran on 0.5 m into a quay face crossing it at
    x = 4.5 (no gap left to cut at): cut at the crossing, the wall's part is 4 m long."""
    from mppidock.perception.config import PerceptionConfig
    from mppidock.perception.crossing import cut_at_crossings
    from mppidock.perception.lines import _make_line

    rng = np.random.default_rng(0)
    wall = np.column_stack([np.linspace(0.0, 4.0, 200), rng.normal(0.0, 0.03, 200)])
    face = np.column_stack([4.5 + rng.normal(0.0, 0.03, 60), np.linspace(-1.0, 1.0, 60)])
    pts = np.vstack([wall, face])
    origin = np.array([2.0, -8.0])
    band = np.flatnonzero(np.abs(pts[:, 1]) < 0.25)
    long_line = _make_line(pts[band], band, origin)
    quay = _make_line(face, np.arange(200, 260), origin)
    assert long_line.length > 4.4
    out = cut_at_crossings(pts, [long_line, quay], 4.2, origin, PerceptionConfig())
    parts = out[2:]
    assert len(parts) == 1
    assert parts[0].length == pytest.approx(4.0, abs=0.05)


# moored boxes (dock frame: x, y, yaw, length, width) and the sensor (x, y, heading) of two
# views of the benchmark's `clutter` condition that found nothing: the walls seen over
# 1.3-3 m only
SHORT_WALL_VIEWS = {
    "a": ((-3.045, 7.328, 0.503), ((-2.723, -2.902, 0.0, 2.516, 0.883),
                                   (0.593, -3.217, 0.0, 1.116, 1.085),
                                   (1.521, 3.545, 0.0, 2.983, 0.771))),
    "c": ((-5.111, -8.076, -2.059), ((0.608, -2.99, 0.0, 1.769, 0.66),
                                     (-1.498, 2.849, 0.0, 2.014, 1.073),
                                     (0.703, -4.28, 0.0, 2.76, 0.526),
                                     (0.113, 2.652, 0.0, 1.721, 0.754))),
}


@pytest.mark.parametrize("name", sorted(SHORT_WALL_VIEWS))
def test_short_walls_with_a_second_wall_seen_are_the_berth(name):
    """Boats moored beside the berth hide all but 1.3-3 m of its walls: no wall long enough
    to be read alone, no pair or corner fitted (nothing found on these three scans before).
    A short wall read alone, supported by the scan on a second wall of the U too, is the
    berth (shortwall.short_wall_readings)."""
    (sx, sy, heading), boxes = SHORT_WALL_VIEWS[name]
    obstacles = []
    for x, y, yaw, length, width in boxes:
        p = compose(DOCK.pose, (x, y, yaw))
        obstacles.append(Box(float(p[0]), float(p[1]), float(p[2]), length, width))
    for seed in (1, 3, 4):
        est = detect_dock(view(DOCK, (sx, sy), seed=seed, obstacles=obstacles,
                               heading=heading), nominal(DOCK))
        assert est.status != "none"
        assert _err(est)[0] < 0.3
