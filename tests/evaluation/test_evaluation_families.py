"""Episode seeds and start families (dock frame sectors, wall clearance, determinism)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mppidock.config import Config, DockConfig, VesselParams
from mppidock.evaluation.campaign import CampaignParams, ConfigEntry, plan_campaign
from mppidock.evaluation.families import (
    FAMILIES,
    MIN_START_CLEARANCE,
    StartSampler,
    sample_dock_pose,
)
from mppidock.evaluation.seeds import episode_seed
from mppidock.world.geometry import relative

# The families as the issue states them (independent of the implementation's constants):
# (r_min, r_max, sector axes [deg], half width [deg])
SECTORS = {"front": (6.0, 15.0, (180.0,), 30.0), "side": (5.0, 12.0, (90.0, -90.0), 30.0),
           "behind": (6.0, 15.0, (0.0,), 45.0)}
SAMPLER = StartSampler()


def _cfg(name="default", **kw):
    return Config(name=name, **kw)


def test_episode_seeds_are_pinned():
    # Computed once from SeedSequence([campaign_seed, family_code, index]); changing them
    # changes every campaign's starts.
    assert [episode_seed(0, f, i) for f in ("front", "side", "behind") for i in range(3)] == [
        3964924996, 901243215, 3884055042, 3141116543, 1961547765, 1425400168,
        2613022947, 3679268941, 3170341645]
    assert episode_seed(12345, "side", 7) == 336153134
    assert episode_seed(2**40, "behind", 999) == 1128512242


def test_episode_seed_rejects_bad_input():
    for bad in ((-1, "front", 0), (0, "upside", 0), (0, "front", -1), (1.5, "front", 0)):
        with pytest.raises(ValueError):
            episode_seed(*bad)


def _in_sector(family, local):
    r_min, r_max, axes, half = SECTORS[family]
    x, y, psi = local
    bearing = math.degrees(math.atan2(y, x))
    off = min(abs((bearing - a + 180.0) % 360.0 - 180.0) for a in axes)
    return (r_min - 1e-9 <= math.hypot(x, y) <= r_max + 1e-9 and off <= half + 1e-9
            and -math.pi <= psi < math.pi)


@settings(max_examples=150, deadline=None)
@given(family=st.sampled_from(sorted(FAMILIES)), seed=st.integers(0, 2**32 - 1))
def test_family_samples_lie_in_their_sector(family, seed):
    local = SAMPLER.sample(family, np.random.default_rng(seed))
    assert _in_sector(family, local)
    assert SAMPLER.clearance(local) >= MIN_START_CLEARANCE


@settings(max_examples=60, deadline=None)
@given(family=st.sampled_from(sorted(FAMILIES)), seed=st.integers(0, 2**32 - 1),
       width=st.floats(8.0, 14.0), depth=st.floats(8.0, 14.0))
def test_big_berth_starts_are_redrawn_clear_of_walls(family, seed, width, depth):
    # A 8-14 m berth puts walls inside every family's region, so some draws hit a wall.
    sampler = StartSampler(DockConfig(width=width, depth=depth), VesselParams())
    local = sampler.sample(family, np.random.default_rng(seed))
    assert _in_sector(family, local)
    assert sampler.clearance(local) >= MIN_START_CLEARANCE


def test_redraws_really_happen_for_a_big_berth():
    # Over many draws of "side" in a 12 m wide berth, some first attempts overlap a wall:
    # the accepted start then differs from the first attempt of the same stream.
    sampler = StartSampler(DockConfig(width=12.0, depth=12.0))
    redrawn = 0
    for seed in range(200):
        first = np.random.default_rng(seed)
        axis = FAMILIES["side"].axes[int(first.integers(2))]
        r = first.uniform(5.0, 12.0)
        b = axis + first.uniform(-math.radians(30), math.radians(30))
        p0 = np.array([r * math.cos(b), r * math.sin(b), first.uniform(-math.pi, math.pi)])
        got = sampler.sample("side", np.random.default_rng(seed))
        if sampler.clearance(p0) < MIN_START_CLEARANCE:
            redrawn += 1
            assert not np.allclose(got, p0)
        else:
            assert np.allclose(got, p0)
    assert redrawn > 10


def test_random_dock_within_50m():
    rng = np.random.default_rng(3)
    poses = np.array([sample_dock_pose(rng) for _ in range(500)])
    assert np.all(np.hypot(poses[:, 0], poses[:, 1]) <= 50.0)
    assert np.all((poses[:, 2] >= -math.pi) & (poses[:, 2] < math.pi))
    assert np.hypot(poses[:, 0], poses[:, 1]).max() > 40.0  # area-uniform reaches the rim


def test_plan_same_starts_across_configs_and_dock_frame():
    params = CampaignParams(episodes=3, seed=5, dock=(3.0, -7.0, 1.0))
    a = plan_campaign(params, [ConfigEntry.of(_cfg("a")), ConfigEntry.of(_cfg("b"))])
    assert len(a) == 2 * 3 * 3
    by = {}
    for t in a:
        by.setdefault((t.scenario, t.index), []).append(t)
        assert t.seed == episode_seed(5, t.scenario, t.index)
        assert _in_sector(t.scenario, t.start_dock)
        assert np.allclose(relative(t.dock, t.start), t.start_dock)
        assert t.spec.seed == t.seed and t.spec.start == t.start and t.dock == (3.0, -7.0, 1.0)
    for pair in by.values():
        assert pair[0].start == pair[1].start and pair[0].seed == pair[1].seed
    # default dock pose is each configuration's
    b = plan_campaign(CampaignParams(episodes=1), [ConfigEntry.of(
        _cfg("c", dock=replace(DockConfig(), x=1.0, y=2.0, yaw=0.5)))])
    assert all(t.dock == (1.0, 2.0, 0.5) for t in b)


def test_plan_random_dock_and_disturbance_directions():
    params = CampaignParams(episodes=4, scenarios=("behind",), random_dock=True, current=0.1,
                            wind=2.0, hold_after=5.0, duration=60.0, oracle_dock=True)
    tasks = plan_campaign(params, [ConfigEntry.of(_cfg())])
    docks = {t.dock for t in tasks}
    assert len(docks) == 4
    for t in tasks:
        assert math.hypot(t.dock[0], t.dock[1]) <= 50.0
        assert np.allclose(relative(t.dock, t.start), t.start_dock)
        d = t.spec.disturbance
        assert d.current_speed == 0.1 and d.wind_force == 2.0
        assert -math.pi <= d.current_dir < math.pi and -math.pi <= d.wind_dir < math.pi
        assert t.spec.hold_after == 5.0 and t.spec.duration == 60.0 and t.spec.oracle_dock
    assert len({t.spec.disturbance.current_dir for t in tasks}) == 4
    # without --current/--wind the directions stay 0 (nothing to point)
    calm = plan_campaign(CampaignParams(episodes=2), [ConfigEntry.of(_cfg())])
    assert all(t.spec.disturbance.current_dir == 0.0 == t.spec.disturbance.wind_dir
               for t in calm)
