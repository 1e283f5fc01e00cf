"""The controller's LiDAR obstacle map, its cost-to-go around obstacles and the search."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np

from mppidock.config import AvoidConfig, Config, CostConfig, DockConfig, LidarConfig, VesselParams
from mppidock.control.field import C_CTG, build_field
from mppidock.control.obstacle_costs import obstacle_cost_field
from mppidock.control.obstacles import ObstacleMap, explained
from mppidock.control.search import SearchPlanner
from mppidock.sim.episode import EpisodeSpec
from mppidock.sim.loop import DockingLoop
from mppidock.sim.metrics import PHASE_CODE
from mppidock.sim.simulator import Simulator
from mppidock.world.geometry import Box, Circle, World

DOCK = DockConfig()  # center (10, -5), yaw 0
TRUE = SimpleNamespace(status="full", center=np.array([DOCK.x, DOCK.y]), theta=DOCK.yaw)
NONE = SimpleNamespace(status="none")


def scans(world, pose, n, seed=0):
    sim = Simulator(world, VesselParams(), LidarConfig(), seed)
    first = sim.reset(pose).scan
    return [first] + [sim._scan() for _ in range(n - 1)]


def test_obstacle_needs_two_scans_and_the_dock_is_explained():
    pile = Circle(4.0, -5.0, 0.4)
    omap = ObstacleMap(AvoidConfig(), DOCK)
    s = scans(World(dock=DOCK, obstacles=(pile,)), (0.0, -5.0, 0.0), 3)
    assert not omap.update(s[0], TRUE) and not omap.occupied  # one scan: evidence 1 < 1.5
    assert omap.update(s[1], TRUE) and omap.occupied
    d = np.hypot(omap.cells[:, 0] - pile.x, omap.cells[:, 1] - pile.y)
    assert np.all(d < pile.radius + 0.5)  # only the piling, none of the berth's walls
    assert omap.field.lookup(np.array([[4.0 - 1.4, -5.0]]))[0] < 1.2
    assert omap.field.lookup(np.array([[-30.0, -5.0]]))[0] == omap.field.cap


def test_empty_world_maps_nothing_and_unexplained_walls_are_cleared():
    world = World(dock=DOCK)
    omap = ObstacleMap(AvoidConfig(), DOCK)
    for scan in scans(world, (0.0, -5.0, 0.0), 10):
        omap.update(scan, TRUE)
    assert not omap.occupied
    # Without a dock estimate the walls are obstacles; once the berth is recognised its
    # cells are cleared.
    omap = ObstacleMap(AvoidConfig(), DOCK)
    s = scans(world, (0.0, -5.0, 0.0), 4)
    for scan in s[:3]:
        omap.update(scan, NONE)
    assert omap.occupied
    omap.update(s[3], TRUE)
    assert not omap.occupied
    # a partial estimate turned by 90 degrees still explains its own walls
    turned = SimpleNamespace(status="partial", center=TRUE.center, theta=math.pi / 2)
    pts = scans(world, (0.0, -5.0, 0.0), 1)[0].points_world()
    assert explained(pts, (DOCK.x, DOCK.y, math.pi / 2), DOCK, 0.4).all()
    omap = ObstacleMap(AvoidConfig(), DOCK)
    for scan in scans(world, (0.0, -5.0, 0.0), 4):
        omap.update(scan, turned)
    assert not omap.occupied


def test_evidence_fades_when_the_obstacle_leaves():
    boat = Box(4.0, -5.0, 0.0, 2.0, 1.0)
    omap = ObstacleMap(AvoidConfig(), DOCK)
    for scan in scans(World(dock=DOCK, obstacles=(boat,)), (0.0, -5.0, 0.0), 4):
        omap.update(scan, TRUE)
    assert omap.occupied
    gone = scans(World(dock=DOCK), (0.0, -5.0, 0.0), 6, seed=1)
    counts = []
    for scan in gone:
        omap.update(scan, TRUE)
        counts.append(len(omap.cells))
    assert counts[-1] == 0 and counts[0] > 0  # rays through the empty water freed the cells


def test_cost_to_go_routes_around_a_mapped_obstacle():
    cost, avoid = CostConfig(), AvoidConfig()
    # a wall of cells across the approach, 6 m in front of the berth, |y| <= 3 m
    ys = np.arange(-3.0, 3.01, 0.25)
    cells = np.column_stack([np.full_like(ys, DOCK.x - 6.0), DOCK.y + ys])
    f = obstacle_cost_field(DOCK, cost, avoid, DOCK.pose, cells)
    plain = build_field(DOCK, cost)
    behind = np.array([[-9.0, 0.0]])  # dock frame, straight behind the barrier
    assert f.lookup(behind)[0, C_CTG] > plain.lookup(behind)[0, C_CTG] + 1.0
    beside = np.array([[-9.0, 8.0]])  # not shadowed: about the same
    assert abs(f.lookup(beside)[0, C_CTG] - plain.lookup(beside)[0, C_CTG]) < 0.5


def test_search_goes_around_the_box_that_hides_the_berth():
    world = World(dock=DockConfig(x=19.0, y=0.0), obstacles=(Box(4.0, 0.0, 0.0, 1.0, 6.0),))
    omap = ObstacleMap(AvoidConfig(), DOCK)
    for scan in scans(world, (0.0, 0.0, 0.0), 3):
        omap.update(scan, NONE)
    planner = SearchPlanner(AvoidConfig(), math.hypot(0.5, 0.25))
    wp = planner.target(np.zeros(6), 0.0, omap)
    assert wp is not None and abs(wp[2]) > math.radians(30)  # not into the box
    assert math.hypot(wp[0], wp[1]) >= 2.0


def test_loop_logs_the_search_phase():
    spec = EpisodeSpec(config=Config(), start=(0.0, 0.0, 0.0), dock=(19.0, 0.0, 0.0),
                       obstacles=(Box(4.0, 0.0, 0.0, 1.0, 6.0),), duration=1.5)
    with DockingLoop(spec, warm_up=None) as loop:
        loop.reset()
        while not loop.done:
            loop.step()
        log = loop.log()
    assert np.all(log["est_status"] == 0)
    assert np.all(log["phase"] == PHASE_CODE["search"])
    assert np.abs(log["f0"]).max() > 0  # it moves instead of idling
    assert log["obstacle_cells"][-1] > 0


def _harsh_scans(world, pose, n, seed=0):
    lidar = LidarConfig(noise_sigma=0.3, dropout=0.3, spurious=0.02)
    sim = Simulator(world, VesselParams(), lidar, seed)
    first = sim.reset(pose).scan
    return [first] + [sim._scan() for _ in range(n - 1)]


def test_a_harsh_sensor_maps_no_phantom_obstacles_but_still_the_piling():
    # sigma 0.3 m, 30 % dropout, 2 % spray: the spray (isolated returns) and the noisy walls
    # (within 3 sigma of the estimated U) are not obstacles; a real piling still is.
    omap = ObstacleMap(AvoidConfig(), DOCK)
    for scan in _harsh_scans(World(dock=DOCK), (0.0, -5.0, 0.0), 10):
        omap.update(scan, TRUE)
    assert not omap.occupied
    pile = Circle(4.0, -5.0, 0.4)
    omap = ObstacleMap(AvoidConfig(), DOCK)
    for scan in _harsh_scans(World(dock=DOCK, obstacles=(pile,)), (0.0, -5.0, 0.0), 4):
        omap.update(scan, TRUE)
    assert omap.occupied
    d = np.hypot(omap.cells[:, 0] - pile.x, omap.cells[:, 1] - pile.y)
    assert np.all(d < pile.radius + 1.0)


def test_the_map_reuses_the_noise_perception_measured_on_the_same_scan():
    """DockPerception's estimate carries the range noise it measured on the scan
    (noise_sigma, noise_stamp); the map takes it for that scan and gets the very map it
    gets measuring it itself. A wrong value given for the scan's stamp is used (the map does
    not measure again); for another stamp it is not."""
    from dataclasses import replace

    from mppidock.perception import DockPerception
    from mppidock.perception.quality import local_residuals, sigma_from_residuals

    pile = Circle(4.0, -5.0, 0.4)
    s = scans(World(dock=DOCK, obstacles=(pile,)), (0.0, -5.0, 0.0), 3)
    perception = DockPerception(DOCK)
    ests = [perception.update(scan) for scan in s]
    for scan, est in zip(s, ests, strict=True):
        assert est.noise_stamp == scan.stamp
        assert est.noise_sigma == sigma_from_residuals(local_residuals(scan.ranges))[0]
    reused, measured = ObstacleMap(AvoidConfig(), DOCK), ObstacleMap(AvoidConfig(), DOCK)
    for scan, est in zip(s, ests, strict=True):
        reused.update(scan, est)
        measured.update(scan, replace(est, noise_stamp=float("nan")))
    assert np.array_equal(reused.E, measured.E) and reused.occupied
    omap = ObstacleMap(AvoidConfig(), DOCK)
    assert omap._explain_tol(s[0], replace(ests[0], noise_sigma=1.0))[1] == 1.0
    assert omap._explain_tol(s[0], replace(ests[0], noise_sigma=1.0,
                                           noise_stamp=s[0].stamp + 0.2))[1] != 1.0


def test_the_compiled_map_helpers_match_the_numpy_and_scipy_they_replaced():
    from scipy.spatial import cKDTree

    from mppidock.control.obstacle_grid import (
        _dense,
        _distance_field,
        _neighbor_counts,
        _occupied_among,
    )

    rng = np.random.default_rng(3)
    # returns on a 0.5 m lattice (neighbours at exactly the radius), duplicates, a cluster
    pts = np.vstack([np.mgrid[0:4, 0:3].reshape(2, -1).T * 0.5, [[0.5, 0.5], [0.5, 0.5]],
                     rng.normal(5.0, 0.4, (300, 2)), rng.uniform(-20, 20, (200, 2))])
    q = np.flatnonzero(rng.random(pts.shape[0]) < 0.7)
    ref = cKDTree(pts).query_ball_point(pts[q], 0.5, return_length=True)
    got = _neighbor_counts(pts[:, 0].copy(), pts[:, 1].copy(), q, 0.5)
    assert np.array_equal(got, ref)
    # the early-out test: the same answer as the full count, in any order and in scan
    # order (by bearing from a sensor, where the index neighbours are often enough)
    by_bearing = np.argsort(np.arctan2(pts[:, 1] - 1.0, pts[:, 0] + 2.0), kind="stable")
    for order in (np.arange(pts.shape[0]), by_bearing):
        p = pts[order]
        full = cKDTree(p).query_ball_point(p[q], 0.5, return_length=True)
        for need in (1, 2, 3, 6):
            dense = _dense(p[:, 0].copy(), p[:, 1].copy(), q, 0.5, need)
            assert np.array_equal(dense, full >= need)
            assert need == 1 or 0 < dense.sum() < dense.size
    E = rng.uniform(0.0, 3.0, (40, 50))
    # among candidates: the old occupied cells and the hit ones (repeats, any order)
    old = np.flatnonzero(E >= 2.5)
    hits = np.concatenate([rng.integers(0, E.size, 300), old[:5]])
    want = np.unique(np.concatenate([old, hits]))
    want = want[E.flat[want] >= 1.5]
    assert np.array_equal(_occupied_among(E, 1.5, old, hits), want)
    # the distance field: the capped distance to the nearest cell, cells near the edges too
    D = np.empty((40, 50))
    _distance_field(D, np.array([0, 3, 39, 20]), np.array([0, 49, 10, 25]), 0.25, 3.0)
    gi, gj = np.mgrid[0:40, 0:50]
    want = np.full(D.shape, 3.0)
    for ci, cj in ((0, 0), (3, 49), (39, 10), (20, 25)):
        di, dj = gi - ci, gj - cj
        near = (np.abs(di) <= 12) & (np.abs(dj) <= 12)
        want = np.where(near, np.minimum(want, 0.25 * np.sqrt(di * di + dj * dj)), want)
    assert np.array_equal(D, want)


def test_the_inflation_stamp_is_the_distance_transform_threshold():
    from scipy import ndimage

    from mppidock.control.obstacle_costs import _inflated

    rng = np.random.default_rng(5)
    for h, radius in ((0.25, 0.725), (0.3, 0.9), (0.25, 0.5)):  # 0.5: ties at 2 cells
        hit = rng.random((60, 45)) < 0.02
        hit[0, 0] = hit[59, 44] = True  # at the corners: stamps cut at the edges
        want = ndimage.distance_transform_edt(~hit, sampling=h) < radius
        assert np.array_equal(_inflated(hit, h, radius), want)


def test_explained_is_the_disc_or_wall_band_test_point_for_point():
    from mppidock.control.field import wall_clearance

    rng = np.random.default_rng(11)
    for t in (0.1, 0.3, 1e-9):
        dock = DockConfig(wall_thickness=t)
        pose = (rng.uniform(-50, 50), rng.uniform(-50, 50), rng.uniform(-math.pi, math.pi))
        pts = np.array(pose[:2]) + rng.uniform(-6.0, 6.0, (4000, 2))
        for tol in (0.0, 0.4, 1.3):
            c, s = math.cos(pose[2]), math.sin(pose[2])
            dx, dy = pts[:, 0] - pose[0], pts[:, 1] - pose[1]
            local = np.column_stack([c * dx + s * dy, -s * dx + c * dy])
            want = (np.hypot(dx, dy) < dock.circumradius + tol) | (
                wall_clearance(local, dock) < tol)
            got = explained(pts, pose, dock, tol)
            assert np.array_equal(got, want) and 0 < got.sum() < got.size


def test_the_compiled_disc_test_is_numpys_hypot_to_the_last_bit():
    """obstacle_grid._disc_test against np.hypot, with the radii set to points' own
    distances and the next float above (a distance one bit off flips a comparison)."""
    from mppidock.control.obstacle_grid import _disc_test

    rng = np.random.default_rng(12)
    px, py = rng.uniform(-60, 60, 3000), rng.uniform(-60, 60, 3000)
    x, y = 3.7, -11.2
    r = np.hypot(px - x, py - y)
    for k in rng.integers(0, px.size, 60):
        for lim in (r[k], np.nextafter(r[k], np.inf)):
            shell_lim = np.nextafter(lim, np.inf) + rng.uniform(0.0, 2.0)
            near, shell = _disc_test(px, py, x, y, float(lim), float(shell_lim))
            assert np.array_equal(near, r < lim)
            assert np.array_equal(shell, np.flatnonzero(~(r < lim) & (r < shell_lim)))


def test_the_distance_field_updated_in_place_is_the_one_computed_afresh():
    from mppidock.control.obstacle_grid import (
        _distance_field,
        _distance_field_update,
        _sorted_diff,
    )

    rng = np.random.default_rng(11)
    occ = rng.random((61, 70)) < 0.03  # 4270 cells: 533 words of 8 and 6 past them
    occ[0, 0] = occ[60, 69] = True  # windows cut at the edges
    D = np.empty(occ.shape)
    _distance_field(D, *(a.astype(np.int64) for a in np.nonzero(occ)), 0.25, 3.0)
    for step in range(30):  # a few cells added and removed per step, as per scan
        new = occ.copy()
        flip = rng.integers(0, occ.size, rng.integers(1, 8))
        if step % 3 == 0:
            flip = np.append(flip, occ.size - 1 - step // 3)  # the cells past the last word
        new.flat[flip] = ~new.flat[flip]
        ai, aj = np.nonzero(new & ~occ)
        ri, rj = np.nonzero(occ & ~new)
        added, removed = _sorted_diff(np.flatnonzero(new), np.flatnonzero(occ))
        assert np.array_equal(added, np.flatnonzero(new & ~occ))
        assert np.array_equal(removed, np.flatnonzero(occ & ~new))
        ci, cj = np.nonzero(new)
        _distance_field_update(D, ci.astype(np.int64), cj.astype(np.int64),
                               ai.astype(np.int64), aj.astype(np.int64),
                               ri.astype(np.int64), rj.astype(np.int64), 0.25, 3.0)
        want = np.empty(occ.shape)
        _distance_field(want, ci.astype(np.int64), cj.astype(np.int64), 0.25, 3.0)
        assert np.array_equal(D, want)
        occ = new


def _evidence_reference(E, seen, ox, oy, h, border, hx, hy, sx, sy, psi, angles, ranges,
                        max_range, every, margin, gain, max_level, free_factor, decay=1.0):
    """The evidence update as the module docstring states it, cell by cell in Python: the
    fade (the map's ``E *= decay``, where the time moved on), hits first (once per cell),
    then each ray's cells in turn, each cell freed once per scan."""
    nx, ny = E.shape
    if decay != 1.0:
        E *= decay
    hits, freed = set(), set()
    for x, y in zip(hx, hy, strict=True):
        i, j = int(math.floor((x - ox) / h + 0.5)), int(math.floor((y - oy) / h + 0.5))
        if border <= i < nx - border and border <= j < ny - border and (i, j) not in hits:
            hits.add((i, j))
            E[i, j] = min(max_level, E[i, j] + gain)
            seen[i, j] = True
    for b in range(0, len(angles), every):
        r = ranges[b] if math.isfinite(ranges[b]) else max_range
        if r - margin <= 0.0:
            continue
        dx, dy = math.cos(psi + angles[b]), math.sin(psi + angles[b])
        for m in range(int((r - margin) / h) + 1):
            t = m * h
            i = int(math.floor((sx + t * dx - ox) / h + 0.5))
            j = int(math.floor((sy + t * dy - oy) / h + 0.5))
            if not (0 <= i < nx and 0 <= j < ny):
                break
            if (i, j) not in hits and (i, j) not in freed:
                freed.add((i, j))
                E[i, j] *= free_factor
                seen[i, j] = True


def test_the_compiled_evidence_update_is_the_cell_by_cell_one():
    from mppidock.control.obstacle_grid import _update_evidence

    rng = np.random.default_rng(4)
    n_beams = 720
    angles = -math.pi + 2 * math.pi * np.arange(n_beams) / n_beams
    # a power of two (multiplied by 1 / h) and not; faded or not; the sensor on the grid
    # (its rays leave it: their samples on it a prefix) and off it (rays that enter it
    # later are still stopped at their first sample, off the grid)
    for h, decay, (sx, sy) in ((0.25, 1.0, (10.3, 12.1)), (0.3, 1.0, (10.3, 12.1)),
                               (0.25, 0.97, (3.1, 19.0)), (0.3, 0.5 ** (0.1 / 30.0),
                                                           (0.6, 0.3)),
                               (0.25, 0.9, (-1.0, 5.0)), (0.25, 1.0, (23.0, 21.0))):
        E = rng.uniform(0.0, 4.0, (90, 80))
        seen = rng.random(E.shape) < 0.5
        ranges = rng.uniform(0.2, 14.0, n_beams)
        ranges[rng.random(n_beams) < 0.3] = np.inf  # no return: freed up to max_range
        psi = 0.7
        ok = np.isfinite(ranges)
        hx = sx + ranges[ok] * np.cos(psi + angles[ok])
        hy = sy + ranges[ok] * np.sin(psi + angles[ok])
        args = (0.1, -0.2, h, 3, hx, hy, sx, sy, psi, angles, ranges, 15.0, 3, 0.5, 1.0,
                5.0, 0.7, decay)
        Ew, seen_w = E.copy(), seen.copy()
        _evidence_reference(Ew, seen_w, *args)
        mark = np.zeros(E.shape, dtype=np.uint8)  # scratch: all 0 on entry
        E0 = E.copy() * decay
        hits = _update_evidence(E, mark, seen, *args)
        assert np.array_equal(E, Ew) and np.array_equal(seen, seen_w)
        assert not mark.any()  # left all 0 for the next scan
        # the hit cells: those that gained evidence, each once
        assert np.unique(hits).size == hits.size
        assert np.array_equal(np.sort(hits), np.flatnonzero(E > E0))


def test_the_blank_map_shortcut_gives_the_same_grids():
    """``blank`` (every evidence value 0, as in empty water): with no hit the rays mark
    ``seen`` directly and the pass over the grid is skipped; with a hit the scan takes the
    full update. Both leave the grids the cell-by-cell update leaves."""
    from mppidock.control.obstacle_grid import _update_evidence

    rng = np.random.default_rng(5)
    n_beams = 720
    angles = -math.pi + 2 * math.pi * np.arange(n_beams) / n_beams
    for with_hits, decay in ((False, 1.0), (False, 0.97), (True, 0.97)):
        E = np.full((90, 80), 0.0)
        seen = rng.random(E.shape) < 0.3
        ranges = rng.uniform(0.2, 14.0, n_beams)
        ranges[rng.random(n_beams) < 0.3] = np.inf
        sx, sy, psi = 10.3, 12.1, 0.7
        ok = np.isfinite(ranges) & with_hits
        hx = sx + ranges[ok] * np.cos(psi + angles[ok])
        hy = sy + ranges[ok] * np.sin(psi + angles[ok])
        args = (0.1, -0.2, 0.25, 3, hx, hy, sx, sy, psi, angles, ranges, 15.0, 3, 0.5, 1.0,
                5.0, 0.7, decay)
        Ew, seen_w = E.copy(), seen.copy()
        _evidence_reference(Ew, seen_w, *args)
        mark = np.zeros(E.shape, dtype=np.uint8)
        hits = _update_evidence(E, mark, seen, *args, True)
        assert np.array_equal(E, Ew) and np.array_equal(seen, seen_w)
        assert not mark.any()
        assert (hits.size > 0) == with_hits
        assert seen.sum() > seen_w.size * 0.3  # the rays did mark cells


def test_the_deferred_seen_cells_are_those_marked_scan_by_scan(monkeypatch):
    """Empty-water scans' ``seen`` cells are marked when ``seen`` is read (ObstacleMap.seen):
    the same grid as marking every scan as it comes (``_MAX_DEFERRED = 1``), whether read
    after a few scans, after the kept scans overflowed, across a move of the grid, or after
    scans with hits (which mark their own cells at once)."""
    import mppidock.control.obstacles as obstacles

    empty = World(dock=DOCK)
    boat = World(dock=DOCK, obstacles=(Box(4.0, -5.0, 0.0, 2.0, 1.0),))
    feed = ([s for k in range(3) for s in scans(empty, (-6.0 + 2.5 * k, -8.0 + k, 0.3 * k), 2,
                                                seed=k)]
            + scans(boat, (0.0, -5.0, 0.0), 3) + scans(empty, (-3.0, 2.0, 1.0), 2, seed=5))

    def run(limit, read_at=(), move_at=None):
        monkeypatch.setattr(obstacles, "_MAX_DEFERRED", limit)
        omap = ObstacleMap(AvoidConfig(), DOCK)
        grids = []
        for q, scan in enumerate(feed):
            omap.update(scan, TRUE)
            if q == move_at:
                omap.recenter(float(scan.pose[0]) + 3.3, float(scan.pose[1]) - 1.2)
            if q in read_at:
                grids.append(omap.seen.copy())
        grids.append(omap.seen.copy())
        return grids, omap

    base, _ = run(1, read_at=(1, 4))
    assert base[0].sum() < base[1].sum() < base[2].sum()  # the moving scans add cells
    for limit in (3, 1000):
        got, omap = run(limit, read_at=(1, 4))
        assert all(np.array_equal(a, b) for a, b in zip(got, base, strict=True))
        assert not omap._deferred  # read: nothing left to mark
    moved, _ = run(1, move_at=3)
    for limit in (2, 1000):
        got, _ = run(limit, move_at=3)
        assert np.array_equal(got[-1], moved[-1])
    # scans are kept while no one reads seen: one scan in, its rays not yet marked
    monkeypatch.setattr(obstacles, "_MAX_DEFERRED", 1)
    ref = ObstacleMap(AvoidConfig(), DOCK)
    ref.update(feed[0], TRUE)
    monkeypatch.setattr(obstacles, "_MAX_DEFERRED", 1000)
    omap = ObstacleMap(AvoidConfig(), DOCK)
    omap.update(feed[0], TRUE)
    assert len(omap._deferred) == 1 and not omap._seen.any()
    assert ref._seen.any() and np.array_equal(omap.seen, ref._seen)
