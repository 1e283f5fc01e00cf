"""Single-scan dock detection (no memory): :func:`detect_dock`.

:func:`prepare_scan` and :func:`score_pose` let the tracker re-score the readings it holds on
each new scan with the detector's own ray-consistency test (``uscore.score_hypothesis``).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from mppidock.config import DockConfig
from mppidock.perception.across import across_groups, wall_candidates
from mppidock.perception.config import PerceptionConfig
from mppidock.perception.estimate import DockEstimate, entry_point, same_reading
from mppidock.perception.linejoin import refit_near_parallel, step_parts
from mppidock.perception.lines import Line, extract_lines, seeded_rng
from mppidock.perception.noisefit import debiased_lines, refit_reading
from mppidock.perception.prior import Prior, enough_walls
from mppidock.perception.quality import (
    adapted,
    estimate_dropout,
    isolated,
    local_residuals,
    sigma_from_residuals,
)
from mppidock.perception.runon import runs_on, unbroken
from mppidock.perception.segmentation import (
    ScanPoints,
    candidate_groups,
    check_scan,
    cluster_points,
    column_extents,
    scan_points,
    split_oversized,
)
from mppidock.perception.shape import misfit
from mppidock.perception.shortwall import narrowly_refused, short_wall_readings
from mppidock.perception.slide import slide_along_axis
from mppidock.perception.ufit import (
    STAGES,
    Hypothesis,
    contradicted,
    crosses_structure,
    enumerate_hypotheses,
    score_hypothesis,
)
from mppidock.perception.uscore import accepted
from mppidock.perception.wrongu import inside_wrong_us
from mppidock.world.frames import wrap_angle_scalar

_DEFAULT = PerceptionConfig()
_DIAGONALS = np.array([[0.7071, -0.7071], [0.7071, 0.7071]])  # _spread's two directions


def detect_dock(scan, dock: DockConfig, config: PerceptionConfig = _DEFAULT, *,
                prefer=None, prepared: ScanContext | None = None,
                prior: Prior | None = None) -> DockEstimate:
    """Find the U-shaped berth in one LiDAR scan.

    Parameters
    ----------
    scan : mppidock.sensors.lidar.Scan
        ``ranges (N,)`` [m] (``inf`` / NaN = no return), ``angles (N,)`` vessel frame [rad],
        ``pose (3,)`` world ``(x, y, psi)``, ``stamp`` [s], ``max_range`` [m].
    dock : DockConfig
        Nominal dimensions only (width, depth, wall thickness, entry offset); its pose is
        never read.
    config : PerceptionConfig
        ``config.method`` picks the robust chain or the paper's.
    prefer : (cx, cy, theta), optional
        A pose believed so far (the tracker's): when the scan is ambiguous (alternatives that
        score within ``hypothesis_keep_ratio`` of the best, with as many walls), the reading
        that matches it (within 0.5 m and 15 deg) is made the primary one. It never adds or
        removes a reading (robust chain only), but for ``config.report_min_walls > 1``: readings
        of fewer walls are then reported only when one of them matches it.
    prepared : ScanContext, optional
        ``prepare_scan(scan, config)``, when the caller has it already.
    prior : Prior, optional
        The berth wanted, roughly (robust chain): every candidate group is examined, readings
        outside the prior's gate are other berths (reported in ``berths``, never chosen), and
        when no reading is inside it the result is ``none`` (with ``berths`` filled in).

    Returns
    -------
    DockEstimate
        World frame; ``status == "none"`` on empty, all-``inf``/NaN, clutter-only or too
        sparse scans (never an exception for those).

    Raises
    ------
    ValueError
        When ranges and angles are not 1-D arrays of one length or the pose is not ``(3,)``.
    """
    check_scan(scan)
    if config.method == "paper":
        from mppidock.perception.paper import detect_dock_paper

        return detect_dock_paper(scan, dock, config)
    if prepared is None:
        prepared = prepare_scan(scan, config)
    est = _detect_robust(scan, dock, config, prefer, prepared, prior)
    if prepared is not None:
        est = est.with_noise(float(prepared.noise_sigma), float(scan.stamp))
    return est


def _spread(points: np.ndarray) -> float:
    """Largest extent [m] of ``(M, 2)`` points along x, y and the two diagonals."""
    return float(np.max(column_extents(points) + column_extents(points @ _DIAGONALS)))


def _spread_reaches(points: np.ndarray, least: float) -> bool:
    """``_spread(points) >= least``: decided on the extents along x and y where one of them
    reaches ``least`` (the largest extent is at least theirs), else by :func:`_spread`."""
    ext = column_extents(points)
    if max(ext[0], ext[1]) >= least:
        return True
    return _spread(points) >= least


def _distinct(a: Hypothesis, b: Hypothesis) -> bool:
    return not same_reading(a.center, a.theta, b.center, b.theta)


@dataclass(frozen=True)
class ScanContext:
    """One scan's returns and beams as the scoring uses them (see :func:`prepare_scan`)."""

    pts: ScanPoints
    angles: np.ndarray  # (N / stride,) beam angles [rad], vessel frame
    ranges: np.ndarray  # (N / stride,) [m], inf = no return, NaN = unknown
    returns: np.ndarray  # (M / stride, 2) returns, world frame [m]
    stride: int  # every stride-th beam / return is scored; counts are scaled back by it
    max_range: float  # [m]
    # the configuration with its range tolerances scaled to the measured noise
    # (quality.adapted): every fit and score of this scan uses it
    config: PerceptionConfig = _DEFAULT
    base: PerceptionConfig = _DEFAULT  # the configuration before scaling
    noise_sigma: float = float("nan")  # m, measured range noise (nan: too few returns)
    noise_scale: float = 1.0  # -, factor the range tolerances were scaled by
    dropout: float = 0.0  # -, measured fraction of missing returns (0 below dropout_floor)
    # the scan's straight structures longer than any wall of the U (lines.Line, world
    # frame) with the returns on their lines, filled in by the detection of this scan: a
    # reading across one is ruled out (ufit.crosses_structure)
    structures: list = field(default_factory=list)
    # the scan's unbroken straight surfaces longer than any wall of the U (lines.Line,
    # world frame; lines.unbroken), filled in by the detection of this scan: a reading
    # with a wall along one that runs on past the wall's end is ruled out (uscore.runs_on)
    surfaces: list = field(default_factory=list)
    # (3, N / stride) the scored beams' cos / sin of psi + angle, NaN until a reading's
    # scoring first casts that beam, and whether the angles ascend (uscore.score_hypothesis
    # keeps them for the scan)
    trig: np.ndarray | None = None


def prepare_scan(scan, config: PerceptionConfig = _DEFAULT) -> ScanContext | None:
    """The usable returns of ``scan`` and the beams a reading is scored on (``None`` when the
    pose is not finite). Dense scans (seen from inside the berth) are scored on every k-th
    beam; counts are scaled back by k so the thresholds keep their meaning."""
    check_scan(scan)
    pts = scan_points(scan, config)
    if pts is None:
        return None
    sigma, _ = sigma_from_residuals(local_residuals(pts.ranges), config.noise_min_samples)
    eff, scale = adapted(config, sigma)
    # before the spray filter: it takes out the returns with no neighbours, the very ones
    # that frame the most missing beams (measured after it, 50 % dropout read as ~35 %)
    dropout = estimate_dropout(pts.ranges, sigma, config.dropout_min_samples)
    lone = isolated(pts.ranges, sigma if math.isfinite(sigma) else config.range_sigma)
    n_lone = int(np.count_nonzero(lone))
    if pts.world.shape[0] >= config.noise_min_samples and \
            n_lone > config.spray_floor * pts.world.shape[0]:
        keep = ~lone[pts.beam]
        ranges = pts.ranges.copy()
        ranges[lone] = np.nan  # unknown: neither support nor contradiction
        pts = dataclasses.replace(pts, world=pts.world[keep], vessel=pts.vessel[keep],
                                  beam=pts.beam[keep], ranges=ranges)
    stride = max(1, -(-pts.world.shape[0] // config.max_score_beams))
    if dropout < config.dropout_floor:
        dropout = 0.0
    return ScanContext(
        pts=pts,
        angles=np.ascontiguousarray(np.asarray(scan.angles, dtype=np.float64)[::stride]),
        ranges=np.ascontiguousarray(pts.ranges[::stride]),
        returns=np.ascontiguousarray(pts.world[::stride]), stride=stride,
        trig=np.full((3, -(-len(scan.angles) // stride)), np.nan),
        max_range=min(config.max_range, float(getattr(scan, "max_range", np.inf))),
        config=eff, base=config, noise_sigma=sigma, noise_scale=scale, dropout=dropout)


def score_pose(ctx: ScanContext, center, theta: float, dock: DockConfig,
               config: PerceptionConfig = _DEFAULT) -> Hypothesis:
    """The nominal U placed at ``(center, theta)`` (world) scored on the prepared scan: its
    ``support``, ``contra``, ``intruders``, ``blocked`` and ``n_pred`` (beams the model
    predicts a return for) filled in."""
    h, cfg = _pose_counts(ctx, center, theta, dock, config)
    h.crossed = crosses_structure(h.center, h.theta, dock, ctx.structures, cfg)
    h.runs_on = runs_on(h.center, h.theta, dock, ctx.surfaces, cfg)
    return h


def _pose_counts(ctx: ScanContext, center, theta: float, dock: DockConfig,
                 config: PerceptionConfig) -> tuple[Hypothesis, PerceptionConfig]:
    """The nominal U at ``(center, theta)`` with its ray counts scored, and the scan's
    scaled configuration they were scored with."""
    h = Hypothesis(center=np.asarray(center, dtype=float)[:2].copy(), theta=float(theta),
                   roles=(), kind="pose", covariance=np.zeros((3, 3)))
    cfg = _scaled(ctx, config)
    score_hypothesis(h, ctx.pts.origin, ctx.pts.psi, ctx.angles, ctx.ranges, ctx.returns,
                     dock, cfg, ctx.max_range, ctx.stride, ctx.dropout, ctx.trig)
    return h, cfg


def pose_contradicted(ctx: ScanContext, center, theta: float, dock: DockConfig,
                      config: PerceptionConfig = _DEFAULT) -> tuple[bool, Hypothesis]:
    """``(ufit.contradicted(h), h)`` for ``h = score_pose(ctx, center, theta, dock, config)``,
    with the structure and run-on tests (``h.crossed``, ``h.runs_on``) made only where they
    can change that answer: each can only add a reason to contradict, so a pose the ray
    counts contradict already is not tested further (its ``crossed`` / ``runs_on`` are then
    left ``False``)."""
    h, cfg = _pose_counts(ctx, center, theta, dock, config)
    if contradicted(h, cfg):
        return True, h
    _structure_tests(h, ctx, dock, cfg)
    return contradicted(h, cfg), h


def _structure_tests(h: Hypothesis, ctx: ScanContext, dock: DockConfig,
                     config: PerceptionConfig) -> None:
    """``h.crossed`` (a long structure through its open water), then ``h.runs_on`` (a wall
    running on past its end) unless crossed: each only adds a reason against ``h``."""
    h.crossed = crosses_structure(h.center, h.theta, dock, ctx.structures, config)
    if not h.crossed:
        h.runs_on = runs_on(h.center, h.theta, dock, ctx.surfaces, config)


def _scaled(ctx: ScanContext, config: PerceptionConfig) -> PerceptionConfig:
    """``config`` with the scan's noise scale applied (``ctx.config`` when it is the one the
    scan was prepared with)."""
    if ctx.noise_scale == 1.0 or config is ctx.config:
        return config
    if config is ctx.base:
        return ctx.config
    return adapted(config, ctx.noise_sigma)[0]


def _detect_robust(scan, dock: DockConfig, config: PerceptionConfig, prefer=None,
                   ctx: ScanContext | None = None, prior: Prior | None = None
                   ) -> DockEstimate:
    stamp = float(scan.stamp)
    if ctx is None:
        ctx = prepare_scan(scan, config)
    if ctx is None or ctx.pts.world.shape[0] < config.min_points:
        return DockEstimate.none(stamp)
    config = _scaled(ctx, config)
    pts = ctx.pts
    labels = cluster_points(pts.world, config)
    oversized: list[np.ndarray] = []
    groups = candidate_groups(pts.world, labels, dock, config, oversized)
    rng = seeded_rng(config.ransac_seed)
    structures: list[Line] = []
    if oversized:
        # a berth against a quay: the dock-sized parts of the larger structures, after the
        # ordinary groups (a scan without such clusters draws nothing more from rng); the
        # long structures themselves are kept: no reading may lie across one
        split_rng = seeded_rng(config.ransac_seed + 1)
        for big in oversized:
            groups += split_oversized(pts.world, big, pts.origin, dock, config, split_rng,
                                      structures)
        groups = groups[:config.max_candidates]
    # each structure with the returns on its line (anywhere along it: a quay hidden behind
    # a boat shows again beside it)
    ctx.structures[:] = [(ln, pts.world[np.abs(pts.world @ ln.normal - ln.offset)
                                        < config.ransac_threshold]) for ln in structures]
    # the unbroken ones of them, and below of the groups' over-long lines: no wall of the U
    # may lie along one that runs on past the wall's end (a U of another size)
    ctx.surfaces[:] = [ln for ln in structures if unbroken(pts, ln, config, ctx.dropout)]
    if not groups:
        return DockEstimate.none(stamp)
    stride, angles, ranges, returns = ctx.stride, ctx.angles, ctx.ranges, ctx.returns
    max_range = ctx.max_range
    half_t = dock.wall_thickness / 2
    max_len = max(dock.width, dock.depth) + dock.wall_thickness + config.length_tol
    scored: list[tuple[Hypothesis, list[Line], list[int]]] = []
    # each examined group's wall lines (as fitted, not shifted), the points they index, thin
    examined: list[tuple[list[Line], np.ndarray, int]] = []
    small: list[np.ndarray] = []  # groups too small to be examined alone

    # id(h) -> (h, how many of ctx.surfaces h's runs_on was evaluated on)
    surfaces_checked: dict[int, tuple[Hypothesis, int]] = {}

    def _score(h: Hypothesis, worth=None) -> bool:
        """Score ``h``; whether its structure test was made (not where ``worth(h)`` fails)."""
        score_hypothesis(h, pts.origin, pts.psi, angles, ranges, returns, dock, config,
                         max_range, stride, ctx.dropout, ctx.trig)
        # every reading is judged by accepted() alone: the structure, run-on and shape
        # checks only where they can change its outcome, the cheapest first (elsewhere
        # crossed / runs_on / misfit stay False, read by nothing but _score_short's caller)
        if not accepted(h, config) or (worth is not None and not worth(h)):
            return False
        _structure_tests(h, ctx, dock, config)
        if h.crossed:
            return True
        surfaces_checked[id(h)] = (h, len(ctx.surfaces))
        if not h.runs_on:
            h.misfit = misfit(h.center, h.theta, pts, dock, config, ctx.noise_sigma,
                              ctx.dropout)
        return True

    def _score_short(h: Hypothesis) -> None:
        # the short-wall pass refits readings accepted() refuses narrowly and reads their
        # structure and run-on tests (shortwall._near_miss): made for those too
        if not _score(h) and narrowly_refused(h, config):
            _structure_tests(h, ctx, dock, config)

    for g in groups:
        if g.size < config.min_support or \
                not _spread_reaches(pts.world[g], config.min_group_spread):
            small.append(g)
            continue  # too few returns to reach min_support, or too small to be the dock
        most = max((h.n_walls for h, _, _ in scored), default=0)
        if most == 3 and prior is None:
            break  # a full U is explained; the remaining (smaller) groups are clutter
        thin = max(1, -(-g.size // config.max_fit_points))
        q = pts.world[g[::thin]]
        lines = extract_lines(q, pts.origin, config, rng)
        if not lines:
            continue
        ctx.surfaces.extend(ln for ln in lines
                            if ln.length > max_len and unbroken(pts, ln, config, ctx.dropout)
                            and step_parts(q, ln, pts.origin, config) is None)
        lines = wall_candidates(q, lines, max_len, pts.origin, config)
        lines += [ln for _, _, a, b in refit_near_parallel(
            q, lines, dock.width, dock.wall_thickness, max_len, pts.origin, config)
            for ln in (a, b)]
        if ctx.noise_scale > 1.0:  # noisy scan: the fits' tilt toward the beams taken out
            lines = debiased_lines(q, lines, pts.origin, ctx.noise_sigma)
        examined.append((lines, q, thin))
        center_lines, memo = [ln.shifted(half_t) for ln in lines], {}  # memo: for the stages
        # richest readings first; a stage with an accepted reading ends the group
        for kinds in STAGES:
            if kinds == STAGES[-1] and most >= 2:
                break  # one-wall readings rank below the 2-wall reading already found
            found = False
            for h in enumerate_hypotheses(center_lines, dock, config, kinds,
                                          run_on=bool(ctx.structures), memo=memo):
                _score(h)
                if accepted(h, config):
                    scored.append((h, center_lines, [thin] * len(center_lines)))
                    found = True
            if found:
                break
    if (prior is not None or max((h.n_walls for h, _, _ in scored), default=0) < 3) \
            and len(examined) + len(small) > 1:
        scored += across_groups(pts, examined, small, dock, config, half_t, max_len, _score,
                                run_on=bool(ctx.structures))
    if not scored and examined:  # no reading at all: a short wall and a second wall seen
        scored = short_wall_readings(examined, dock, config, half_t, _score_short, returns,
                                     stride, pts)
    if ctx.surfaces:  # a surface found in a later group rules out an earlier reading too
        # (each reading checked on the surfaces found after its own check: runs_on is true
        # when any surface runs on, so that is the test on all of them)
        scored = [hl for hl in scored
                  if not runs_on(hl[0].center, hl[0].theta, dock,
                                 ctx.surfaces[surfaces_checked.get(id(hl[0]), (None, 0))[1]:],
                                 config)]
    if scored:  # a U of another width seen from inside: its walls are not the berth's
        scored = inside_wrong_us(scored, examined, ctx.structures, pts, ctx.dropout, dock, config)
    if scored and config.report_min_walls > 1:
        scored = enough_walls(scored, config.report_min_walls, prefer)
    berths: list[Hypothesis] = []
    if prior is not None and scored:
        for h, _, _ in sorted(scored, key=lambda hl: (-hl[0].n_walls, -hl[0].score)):
            if not prior.admits(h.center, h.theta) and all(_distinct(h, b) for b in berths):
                berths.append(h)
        scored = [hl for hl in scored if prior.admits(hl[0].center, hl[0].theta)]
    if not scored:
        est = DockEstimate.none(stamp)
        if berths:
            est = dataclasses.replace(est, berths=_berth_list(berths))
        return est
    # more walls fitted to the U is stronger evidence than more beams: any straight object
    # gives a single-wall reading, so a pair seen far away beats a long wall up close
    scored.sort(key=lambda hl: (-hl[0].n_walls, -hl[0].score))
    # alternatives within hypothesis_keep_ratio of the best score (measured from below when
    # the best score is negative: a max_contra_ratio above 1/3 accepts such readings); the
    # best is always kept
    b0 = scored[0][0].score
    ratio = config.hypothesis_keep_ratio
    floor = ratio * b0 if b0 >= 0 else (2.0 - ratio) * b0
    top = [scored[0]] + [hl for hl in scored[1:] if hl[0].n_walls == scored[0][0].n_walls
                         and hl[0].score >= floor]
    pick = 0
    if prefer is not None and len(top) > 1:
        # an ambiguous scan: keep the reading the track already holds as the primary one
        ref = Hypothesis(center=np.asarray(prefer[:2], dtype=float), theta=float(prefer[2]),
                         roles=(), kind="pose", covariance=np.zeros((3, 3)))
        near = [(float(np.hypot(*(h.center - ref.center))), i)
                for i, (h, _, _) in enumerate(top) if not _distinct(h, ref)]
        if near:
            pick = min(near)[1]
    best, best_lines, best_thin = top[pick]
    if ctx.structures:  # a wall's line ran on into a quay and placed the reading too deep
        best = slide_along_axis(best, _score, config)
    if ctx.noise_scale > 1.0:  # noisy scan: the walls refit on the returns the reading puts on them
        best, best_lines, best_thin = refit_reading(
            best, best_lines, best_thin, pts.world, pts.origin, dock, config, ctx.noise_sigma,
            _score)
    alts: list[Hypothesis] = []
    for h, _, _ in top:
        if h is best:
            continue
        if _distinct(h, best) and all(_distinct(h, a) for a in alts):
            alts.append(h)
    est = _estimate_from(best, best_lines, best_thin, alts, dock, stamp)
    if berths:
        est = dataclasses.replace(est, berths=_berth_list(berths))
    return est


def _berth_list(berths: list[Hypothesis]) -> tuple:
    return tuple((h.center.copy(), wrap_angle_scalar(float(h.theta))) for h in berths)


def _estimate_from(h: Hypothesis, lines: list[Line], thin: list[int],
                   alts: list[Hypothesis], dock: DockConfig, stamp: float) -> DockEstimate:
    walls, normals, labels, counts = [], [], [], []
    for k, label in sorted(h.roles, key=lambda r: r[1]):
        ln = lines[k]
        walls.append(ln.ends.reshape(4))
        normals.append([ln.normal[0], ln.normal[1], ln.offset])
        labels.append(label)
        counts.append(ln.count * thin[k])  # points the fit stands for
    agree = h.support / max(h.n_pred, 1)
    seen = int(np.count_nonzero(h.wall_support >= 10))
    # np.clip of one number (not NaN: a ratio of counts) as min / max
    quality = float(min(max(agree * (0.4 + 0.6 * seen / 3.0) / (1.0 + len(alts)), 0.0), 1.0))
    theta = wrap_angle_scalar(float(h.theta))  # (wrap_angle's numbers on one float)
    status = "full" if h.kind == "full" else "partial"
    return DockEstimate.unchecked(  # (the fields made to the checked shapes above)
        status=status, center=h.center.copy(), theta=theta,
        entry=entry_point(h.center, theta, dock.entry_offset),
        walls=np.array(walls, dtype=float).reshape(-1, 4),
        wall_normals=np.array(normals, dtype=float).reshape(-1, 3),
        wall_labels=tuple(labels), inliers=np.array(counts, dtype=int),
        covariance=h.covariance.copy(), quality=quality, stamp=stamp, stale=False, age_s=0.0,
        hypotheses=tuple((a.center.copy(), wrap_angle_scalar(float(a.theta))) for a in alts))


__all__ = ["detect_dock", "prepare_scan", "score_pose", "pose_contradicted", "ScanContext", "Prior"]
