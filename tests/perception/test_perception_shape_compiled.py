"""The compiled shape checks (perception/shape.py) and the tracker's lazy contradiction test
give the numpy formulas' results exactly (the numpy forms below are the checks as they were
written before they were compiled)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from _perception_helpers import nominal, view

from mppidock.config import DockConfig
from mppidock.perception import detect_dock, shape
from mppidock.perception.config import PerceptionConfig
from mppidock.perception.detector import pose_contradicted, prepare_scan, score_pose
from mppidock.perception.runon import max_missing_run
from mppidock.perception.ufit import contradicted
from mppidock.world.frames import frame_xy
from mppidock.world.geometry import Box, compose

BERTH = DockConfig(x=30.0, y=-12.0, yaw=0.9)


def _misfit_np(center, theta, pts, dock, config, noise_sigma, dropout=0.0):
    world = pts.world
    if world.shape[0] == 0 or not math.isfinite(noise_sigma):
        return False
    sigma = max(config.range_sigma, float(noise_sigma))
    if 3.0 * sigma >= shape.END_SHORTFALL_M:
        return False
    local = np.column_stack(frame_xy(world, center, theta))
    ox, oy = frame_xy(np.asarray(pts.origin, dtype=float)[None, :2], center, theta)
    sensor = (ox[0], oy[0])
    hw, hd, ht = dock.width / 2, dock.depth / 2, dock.wall_thickness / 2
    band = ht + config.ransac_threshold
    seen = []
    for kind, line, lo, hi in [("side", -hw, -hd, hd + ht), ("side", hw, -hd, hd + ht),
                               ("back", hd, -hw - ht, hw + ht)]:
        if kind == "side":
            off, along, sens = local[:, 1] - line, local[:, 0], (sensor[0], sensor[1] - line)
        else:
            off, along, sens = local[:, 0] - line, local[:, 1], (sensor[1], sensor[0] - line)
        near = np.abs(off) <= band
        if kind == "side":
            seen.append(int(np.sum(near & (along >= lo) & (along <= hi)))
                        >= config.line_min_inliers)
        if int(near.sum()) < config.line_min_inliers:
            continue
        if _shortfall_np(pts, off, along, near, lo, hi, band, sens, sigma, config,
                         dropout) >= shape.END_SHORTFALL_M:
            return True
        ends = (True, True) if kind == "side" else (not seen[0], not seen[1])
        if _runs_past_np(pts, off, along, near, lo, hi, band, sigma, dock, config, dropout,
                         ends):
            return True
    return False


def _shortfall_np(pts, off, along, near, lo, hi, band, sensor, sigma, config, dropout):
    m = shape.END_MARGIN_M
    idx = np.flatnonzero(near & (along >= lo - m) & (along <= hi + m))
    if idx.size < config.line_min_inliers:
        return 0.0
    beam, n_beams = pts.beam, pts.ranges.size
    order = idx[np.argsort(along[idx])]
    sens_along, sens_off = sensor
    if abs(sens_off) <= 2.0 * band:
        return 0.0
    da, do = along[idx] - sens_along, off[idx] - sens_off
    cos_along = np.abs(da) / np.maximum(np.hypot(da, do), 1e-9)
    if along[order[-1]] - along[order[0]] < config.line_min_length + \
            6.0 * sigma * float(np.mean(cos_along)):
        return 0.0
    b_first, b_last = int(beam[idx].min()), int(beam[idx].max())
    steps = max_missing_run(dropout) + 1
    total = 0.0
    # an end counts only where it is also an end of the wall's sweep (the last beam's end
    # looks outward at +1, the first beam's at -1; the last wins when they are one beam)
    outward = {b_first: -1, b_last: 1}
    for end, nxt, model_end, sign in ((order[0], order[1], lo, -1.0),
                                      (order[-1], order[-2], hi, 1.0)):
        excess = sign * (model_end - along[end])
        out = outward.get(int(beam[end]))
        if excess <= 0.0 or out is None:
            continue
        b = int(beam[end])
        spacing = abs(float(along[end] - along[nxt])) / abs(b - int(beam[nxt]))
        side = 1.0 if sens_off >= 0.0 else -1.0
        free = True
        for k in range(1, steps + 1):
            bb = b + out * k
            if bb < 0 or bb >= n_beams or math.isnan(pts.ranges[bb]):
                free = False
                break
            if math.isinf(pts.ranges[bb]):
                continue
            i = int(np.searchsorted(beam, bb))
            if i >= beam.size or int(beam[i]) != bb or side * off[i] >= -band:
                free = False
                break
        if free:
            total += max(excess - steps * spacing - 3.0 * sigma, 0.0)
    return total


def _runs_past_np(pts, off, along, near, lo, hi, band, sigma, dock, config, dropout, ends):
    reach = max(dock.width, dock.depth) + dock.wall_thickness + config.length_tol
    margin = max(shape.END_MARGIN_M, 3.0 * sigma)
    for dist, check in ((lo - along, ends[0]), (along - hi, ends[1])):
        if not check:
            continue
        sel = np.flatnonzero(near & (dist > margin) & (dist <= reach))
        if sel.size < shape.RUN_MIN_RETURNS:
            continue
        at_end = np.flatnonzero(near & (dist <= margin) & (dist >= -shape.RUN_GAP_M))
        if at_end.size == 0:
            continue
        sel = sel[np.argsort(dist[sel])]
        dsel = dist[sel]
        start = max(0.0, float(dist[at_end].max()))
        breaks = np.flatnonzero(np.diff(np.concatenate([[start], dsel])) > shape.RUN_GAP_M)
        stop = int(breaks[0]) if breaks.size else dsel.size
        if stop < shape.RUN_MIN_RETURNS or dsel[stop - 1] < config.runon_min:
            continue
        anchor = int(at_end[np.argmin(dist[at_end])])
        b0, b1 = int(pts.beam[anchor]), int(pts.beam[sel[0]])
        lo_b, hi_b = min(b0, b1), max(b0, b1)
        r = pts.ranges[lo_b + 1:hi_b]
        miss = np.isinf(r[~np.isnan(r)])
        if miss.any():
            edges = np.diff(np.concatenate([[0], miss.astype(np.int8), [0]]))
            if int(np.max(np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1))) > \
                    max_missing_run(dropout):
                continue
        i0, i1 = np.searchsorted(pts.beam, [lo_b + 1, hi_b])
        if bool(np.all(np.abs(off[i0:i1]) <= band)):
            return True
    return False


def _scans():
    quay_pose = compose(BERTH.pose, (2.0 + 0.1 + 1.0, 0.0, math.pi / 2))
    quay = Box(float(quay_pose[0]), float(quay_pose[1]), float(quay_pose[2]), 30.0, 2.0)
    out = []
    for width, depth, local in ((4.0, 4.0, (-9.0, 3.0)), (2.5, 4.0, (-2.9, 17.2)),
                                (4.0, 8.0, (19.5, 4.8)), (4.0, 8.0, (22.2, -4.0)),
                                (4.0, 4.0, (-6.0, -2.0))):
        out.append(view(dataclasses.replace(BERTH, width=width, depth=depth), local, seed=3))
    out.append(view(BERTH, (-8.0, 5.0), seed=2, obstacles=(quay,)))
    return out


@pytest.mark.parametrize("k", range(6))
def test_compiled_misfit_matches_the_numpy_checks(k):
    scan = _scans()[k]
    ctx = prepare_scan(scan)
    rng = np.random.default_rng(k)
    dock = nominal(BERTH)
    verdicts = set()
    for _ in range(30):
        c = BERTH.pose[:2] + rng.normal(0.0, 0.8, 2)
        th = float(BERTH.pose[2] + rng.choice([0.0, math.pi / 2, math.pi, -math.pi / 2])
                   + rng.normal(0.0, 0.05))
        for sigma, dropout in ((ctx.noise_sigma, 0.0), (0.12, 0.3)):
            got = shape.misfit(c, th, ctx.pts, dock, ctx.config, sigma, dropout)
            assert got == _misfit_np(c, th, ctx.pts, dock, ctx.config, sigma, dropout)
            verdicts.add(got)
    assert verdicts == {True, False}  # both outcomes exercised



def test_lazy_contradiction_is_the_full_test():
    cfg = PerceptionConfig()
    dock = nominal(BERTH)
    rng = np.random.default_rng(1)
    seen = set()
    for scan in _scans():
        ctx = prepare_scan(scan, cfg)
        detect_dock(scan, dock, cfg, prepared=ctx)  # fills its structures and surfaces
        for _ in range(40):
            c = BERTH.pose[:2] + rng.normal(0.0, 0.5, 2)
            th = float(BERTH.pose[2] + rng.choice([0.0, math.pi / 2, math.pi]))
            full = score_pose(ctx, c, th, dock, cfg)
            lazy, h = pose_contradicted(ctx, c, th, dock, cfg)
            assert lazy == contradicted(full, cfg)
            assert (h.support, h.contra, h.blocked) == (full.support, full.contra, full.blocked)
            seen.add(lazy)
    assert seen == {True, False}


def test_scalar_wrap_is_the_array_wrap():
    """ufit places a reading's heading by the scalar wrap: numpy's wrap's numbers."""
    from mppidock.world.frames import wrap_angle, wrap_angle_scalar

    rng = np.random.default_rng(2)
    a = np.concatenate([rng.uniform(-20.0, 20.0, 20000),
                        math.pi + rng.normal(0.0, 1e-3, 500), -math.pi + rng.normal(0.0, 1e-3, 500),
                        rng.integers(-5, 6, 500) * math.pi,
                        [0.0, -0.0, np.nextafter(-math.pi, -4.0), np.nextafter(math.pi, 4.0)]])
    for x, y in zip(a.tolist(), wrap_angle(a).tolist(), strict=True):
        w = wrap_angle_scalar(x)
        assert w == y and math.copysign(1.0, w) == math.copysign(1.0, y)
