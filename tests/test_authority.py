"""Hold feasibility and control authority with failed thrusters (mppidock.vessel.authority),
against cases worked by hand for this project's layout: B = [[1, 1, 0, 0], [0, 0, 1, 1],
[a/2, -a/2, b/2, -b/2]], a = 0.45 m, b = 0.90 m, each thruster within +-6 N."""

import numpy as np
import pytest

from mppidock.config import VesselParams
from mppidock.vessel.authority import authority, can_hold, hold_margin, stuck_range
from mppidock.vessel.model import thrust_matrix

B = thrust_matrix(VesselParams())
FULL = 6.0


def limits(**fixed):
    lo, hi = np.full(4, -FULL), np.full(4, FULL)
    for k, v in fixed.items():
        i = int(k[1:])
        lo[i] = hi[i] = v
    return lo, hi


def test_layout_is_the_one_worked_by_hand():
    assert VesselParams().thruster_arm_a == 0.45 and VesselParams().thruster_arm_b == 0.90
    assert VesselParams().thrust_min == -FULL and VesselParams().thrust_max == FULL


def test_healthy_authority():
    # X, Y: two thrusters at 6 N each; N: f0 - f1 = 12 -> a/2 12 = 2.7, f2 - f3 = 12 -> 5.4
    np.testing.assert_allclose(authority(B, *limits()), [12, 12, 12, 12, 8.1, 8.1], atol=1e-7)
    assert can_hold(B, *limits())


def test_a_sway_thruster_is_cancelled_only_up_to_3_n():
    # f2 = s: f3 = -s (sway), the moment b s must come from a (f0 - f1) / 2 <= 6 a = 2.7,
    # so |s| <= 6 a / b = 3 N
    for i in (2, 3):
        lo, hi = limits()
        s_lo, s_hi = stuck_range(B, lo, hi, i, -FULL, FULL)
        assert s_lo == pytest.approx(-3.0, abs=1e-7) and s_hi == pytest.approx(3.0, abs=1e-7)


def test_a_surge_thruster_is_cancelled_over_its_whole_range():
    # f0 = s: f1 = -s, the moment a s taken by f2 = -f3 = -a s / b = -s / 2 (within 3 N)
    for i in (0, 1):
        lo, hi = limits()
        s_lo, s_hi = stuck_range(B, lo, hi, i, -FULL, FULL)
        assert s_lo == pytest.approx(-6.0, abs=1e-7) and s_hi == pytest.approx(6.0, abs=1e-7)
        assert can_hold(B, *limits(**{f"f{i}": 6.0}))


def test_sway_stuck_at_2_n_authority_by_hand():
    # f2 = 2: +-X: f3 = -2, f0 - f1 = -8 -> |X| <= 4; +Y: f0 = -f1 = p, f3 = 2 + p <= 6 ->
    # Y = 4 + p <= 8; -Y: p >= -6 -> Y >= -2; N = a p + b 2 in [1.8 - 2.7, 1.8 + 2.7]
    lo, hi = limits(f2=2.0)
    np.testing.assert_allclose(authority(B, lo, hi), [4, 4, 8, 2, 4.5, 0.9], atol=1e-7)
    h = hold_margin(B, *limits(), 2, 2.0, -FULL, FULL)
    assert h.margin == pytest.approx(1.0, abs=1e-7)
    assert "hold margin +1.00 N" in h.describe("sway_bow") and "0.90 N m along -N" in \
        h.describe("sway_bow")


def test_sway_stuck_at_4_n_cannot_hold():
    # the moment left is at least b 4 - 2.7 = 0.9 N m: the vessel turns whatever it does
    lo, hi = limits(f2=4.0)
    assert not can_hold(B, lo, hi)
    a = authority(B, lo, hi)
    assert a[5] == pytest.approx(-0.9, abs=1e-7) and a[4] == pytest.approx(6.3, abs=1e-7)
    # X alone needs f3 = -4 and f0 - f1 = -16: out of reach; Y alone (N = 0): f0 = -f1 = p,
    # f3 = 4 + p <= 6, Y = 8 + p in [2, 10]: pushed to port by at least 2 N
    assert np.all(np.isneginf(a[:2]))
    assert a[2] == pytest.approx(10.0, abs=1e-7) and a[3] == pytest.approx(-2.0, abs=1e-7)
    h = hold_margin(B, *limits(), 2, 4.0, -FULL, FULL)
    assert h.margin == pytest.approx(-1.0, abs=1e-7)
    assert "cancel -3.00 to 3.00 N (hold margin -1.00 N)" in h.describe("sway_bow")
    # the stern one the same, mirrored
    assert hold_margin(B, *limits(), 3, -3.5, -FULL, FULL).margin == pytest.approx(-0.5)


def test_two_lost_thrusters_leave_an_axis_without_authority():
    # two thrusters span a plane of (X, Y, N): some axis cannot be pushed alone
    for i, j in [(0, 1), (2, 3), (0, 2), (1, 3)]:
        a = authority(B, *limits(**{f"f{i}": 0.0, f"f{j}": 0.0}))
        assert can_hold(B, *limits(**{f"f{i}": 0.0, f"f{j}": 0.0}))
        assert a.min() == pytest.approx(0.0, abs=1e-7)
    a = authority(B, *limits(f2=0.0, f3=0.0))  # sway lost: X and N remain
    np.testing.assert_allclose(a, [12, 12, 0, 0, 2.7, 2.7], atol=1e-7)


def test_one_lost_thruster_keeps_full_3_dof():
    # f2 lost: N = 0 with Y = f3 needs f0 - f1 = 2 f3 (a / b = 1/2) -> Y within +-6;
    # N alone: f3 = 0, N = a/2 (f0 - f1) <= 2.7
    a = authority(B, *limits(f2=0.0))
    np.testing.assert_allclose(a, [12, 12, 6, 6, 2.7, 2.7], atol=1e-7)


def test_bad_limits_are_refused():
    with pytest.raises(ValueError, match="lo <= hi"):
        authority(B, np.full(4, 1.0), np.zeros(4))


def test_docking_need_and_shortfall_by_hand():
    from mppidock.vessel.authority import docking_need, shortfall

    # 0.1 m/s against d11 = 6 and d22 = 8 N s/m, 0.1 rad/s against d33 = 1.35 N m s
    need = docking_need(VesselParams())
    np.testing.assert_allclose(need, [0.6, 0.0, 0.8, 0.8, 0.135, 0.135])
    # surge_stbd stuck at -5.76 N: f1 trims +5.76, so ahead only 6 - 5.76 = 0.24 N is left
    # (it holds: margin 0.24 N); astern needs none
    a = authority(B, *limits(f0=-5.76))
    assert a[0] == pytest.approx(0.24, abs=1e-7)
    assert shortfall(a, need) == "+X authority 0.24 N below the 0.60 N docking needs"
    assert shortfall(authority(B, *limits(f0=5.76)), need) is None  # astern 0.24 N: enough
    # sway_bow stuck at s < 0: Y alone needs f3 = s + p (f0 = -f1 = p), Y = 2 s + p <= 6 + 2 s:
    # at -2.67 N only 0.66 N to port
    a = authority(B, *limits(f2=-2.67))
    assert a[2] == pytest.approx(0.66, abs=1e-7)
    assert shortfall(a, need).startswith("+Y authority 0.66 N below")
    assert shortfall(authority(B, *limits(f2=-2.0)), need) is None  # 2 N to port
    assert shortfall(authority(B, *limits(f2=0.0)), need) is None  # a lost thruster
