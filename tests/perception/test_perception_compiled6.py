"""The compiled paths of speed round 6 give the numpy paths' results exactly: a line's band
returns and its step search (``linejoin.band_returns``, ``linejoin._step_parts``), the U
of another width found with its distances tabled (``wrongu.wrong_width_us``)."""

import math

import numpy as np
import pytest

from mppidock.perception import PerceptionConfig, linejoin, npblas, wrongu
from mppidock.perception.lines import _make_line


def _surfaces(rng, n):
    """Returns along a straight surface, with a step (offset, turn) part way in some cases,
    in a random place and direction, noisy, in random order; a few stray points."""
    a = rng.uniform(-np.pi, np.pi)
    d, nrm = np.array([np.cos(a), np.sin(a)]), np.array([-np.sin(a), np.cos(a)])
    length = rng.uniform(2.0, 14.0)
    t = np.sort(rng.uniform(0.0, length, n))
    off = np.zeros(n)
    if rng.random() < 0.6:  # a second surface beside the first from a split on
        cut = rng.uniform(0.2, 0.8) * length
        off = np.where(t > cut, rng.choice([0.05, 0.15, 0.4]) + rng.normal(0, 0.02)
                       * (t - cut), 0.0)
    p = rng.uniform(-30, 30, 2) + t[:, None] * d + (off + rng.normal(0, rng.choice(
        [0.005, 0.03]), n))[:, None] * nrm
    if rng.random() < 0.3:
        p[rng.integers(0, n, 3)] += rng.normal(0, 1.0, (3, 2))
    if rng.random() < 0.3:  # repeated positions along the line: ties in the order
        p[1::7] = p[::7][:p[1::7].shape[0]]
    return p[rng.permutation(n)]


def _bench_modules():
    """benchmarks/harbour_scans.py and perception_accuracy.py, imported with os.environ
    kept as it was (perception_accuracy sets the one-core variables at import, which numba
    reads again when it next compiles: a later test's compile would then fail)."""
    import os
    import sys

    saved = dict(os.environ)
    if "benchmarks" not in sys.path:
        sys.path.insert(0, "benchmarks")
    try:
        import harbour_scans as hs
        import perception_accuracy as pa
    finally:
        os.environ.clear()
        os.environ.update(saved)
    return hs, pa


def _same_line(a, b):
    assert np.array_equal(a.normal, b.normal) and a.offset == b.offset
    assert np.array_equal(a.ends, b.ends) and a.count == b.count and a.sigma == b.sigma
    assert np.array_equal(a.index, b.index) and a.spread == b.spread


def test_band_returns_and_step_parts_match_numpy(monkeypatch):
    if not npblas.AVAILABLE:
        pytest.skip("numpy's OpenBLAS not found: only the numpy code runs")
    rng = np.random.default_rng(6)
    cfg = PerceptionConfig()
    origin = np.zeros(2)
    steps = 0
    for case in range(400):
        p = _surfaces(rng, int(rng.integers(1, 160)))
        ln = _make_line(p, np.arange(p.shape[0]), origin) if p.shape[0] >= 2 else None
        if ln is None:
            continue
        ln2 = _make_line(p[: max(2, p.shape[0] // 2)], np.arange(max(2, p.shape[0] // 2)),
                         origin)  # a line that misses part of the points
        for line in (ln, ln2):
            monkeypatch.setattr(linejoin, "_COMPILED", True)
            idx, t = linejoin.band_returns(p, line, cfg)
            got = linejoin._step_parts(p, line, origin, cfg, None)
            monkeypatch.setattr(linejoin, "_COMPILED", False)
            idx0, t0 = linejoin.band_returns(p, line, cfg)
            want = linejoin._step_parts(p, line, origin, cfg, None)
            assert idx.dtype == idx0.dtype and np.array_equal(idx, idx0), case
            assert np.array_equal(t, t0), case
            assert (got is None) == (want is None), case
            if got is not None:
                steps += 1
                for a, b in zip(got, want, strict=True):
                    _same_line(a, b)
    assert steps > 30  # the cases reach the split lines, not only None


def test_step_split_statistic_matches_numpy():
    """The split and its F statistic themselves, bit for bit (the lines above would hide a
    difference that moves no split)."""
    if not npblas.AVAILABLE:
        pytest.skip("numpy's OpenBLAS not found: only the numpy code runs")
    rng = np.random.default_rng(7)
    cfg = PerceptionConfig()
    m, min_len = cfg.line_min_inliers, float(cfg.line_min_length)
    found = 0
    for case in range(400):
        p = _surfaces(rng, int(rng.integers(2 * m, 300)))
        ln = _make_line(p, np.arange(p.shape[0]), np.zeros(2))
        idx, _ = linejoin.band_returns(p, ln, cfg)
        if idx.size < 2 * m:
            continue
        q = np.ascontiguousarray(p[idx])
        got = linejoin._step_split(npblas.FNS, q, ln.direction, m, min_len)
        want = linejoin._step_split_numpy(q, ln.direction, m, min_len)
        assert got[0] == want[0] and got[1] == want[1], case
        found += got[0] >= 0
    assert found > 100


# ------------------------------------------------------------ wrongu: the distances tabled
def _wrong_width_us_reference(lines, dock, config, pts, dropout=0.0):
    """The rule as written before its distances were tabled (main at 314bf3f)."""
    least = config.single_wall_min_length
    tol, ctol = config.parallel_tol, config.corner_tol
    band = dock.wall_thickness / 2 + config.ransac_threshold
    steps = wrongu.max_missing_run(dropout) + 1
    longs = [ln for ln in lines if ln.length >= least]
    out = []
    if len(longs) < 2:
        return out
    for i in longs:
        for k in lines:
            if k is i or abs(wrongu._axial(i.angle - k.angle - math.pi / 2)) > tol:
                continue
            di = np.array([wrongu._dist(k, e) for e in i.ends])  # i's ends from k's line
            dk = np.array([wrongu._dist(i, e) for e in k.ends])  # k's ends from i's line
            if np.abs(di).min() > ctol or np.abs(dk).min() > ctol:
                continue
            far_i = di[int(np.argmax(np.abs(di)))]
            if far_i <= 0.0:
                continue  # i runs from k's line away from the side the sensor sees k from
            far_k = dk[int(np.argmax(np.abs(dk)))]
            sgn = 1.0 if far_k >= 0.0 else -1.0  # k runs from i toward this side of i
            for j in longs:
                if j is i or j is k or abs(wrongu._axial(j.angle - i.angle)) > tol:
                    continue
                s = sgn * wrongu._dist(i, 0.5 * (j.ends[0] + j.ends[1]))
                if s < 0.5 * dock.width or abs(s - dock.width) < wrongu.WIDTH_OFF_M:
                    continue
                if abs(far_k) < min(0.5 * s, least) or abs(far_k) > s + ctol:
                    continue
                if abs(s - abs(far_k)) > ctol and not wrongu._hidden_past(
                        k, k.ends[int(np.argmax(np.abs(dk)))], k.ends[int(np.argmin(np.abs(dk)))],
                        j, pts, band, steps):
                    continue  # k ends short of j in view: no U's back wall between them
                dj = np.array([wrongu._dist(k, e) for e in j.ends])
                if np.abs(dj).min() > ctol or dj[int(np.argmax(np.abs(dj)))] <= 0.0:
                    continue
                if wrongu._runs_past_corners(k, i, j, lines, band, tol, ctol) or \
                        wrongu._divided(k, i, j, sgn, s, lines, band, tol, ctol):
                    continue
                side_j = 1.0 if wrongu._dist(j, 0.5 * (i.ends[0] + i.ends[1])) > 0.0 else -1.0
                out.append(((i, sgn), (k, 1.0), (j, side_j)))
    return out


def _collected_calls(monkeypatch):
    """The arguments of every wrong_width_us call of the detection on views of Us 7 m and
    2.5 m wide and of the berth (tests/perception/test_perception_wrong_width.py's), and of
    the benchmark's no_dock_shapes and two_berths cases."""
    import dataclasses

    from _perception_helpers import nominal, view

    from mppidock.config import DockConfig
    from mppidock.perception import detect_dock

    calls = []
    orig = wrongu.wrong_width_us

    def spy(*a, **k):
        calls.append((a, k))
        return orig(*a, **k)

    monkeypatch.setattr(wrongu, "wrong_width_us", spy)
    berth = DockConfig(x=30.0, y=-12.0, yaw=0.9)
    for width in (7.0, 2.5, berth.width):
        u = dataclasses.replace(berth, width=width)
        for local in ((-8.47, 7.38), (-5.55, 6.38), (-28.17, 17.92), (-0.89, -2.99),
                      (-12.0, 0.0), (-3.0, 0.5)):
            detect_dock(view(u, local, seed=1), nominal(berth))
    hs, pa = _bench_modules()
    cfg = PerceptionConfig()
    for name in ("no_dock_shapes", "two_berths", "quay_0"):
        for i in range(12):
            rng = np.random.default_rng(np.random.SeedSequence([pa.hs_seed(name), i]))
            case = hs.make_case(name, rng, DockConfig())
            scan = pa._scan_obj(hs.scan_of(case, hs.CONDITIONS[name]["sensor"], rng), case.pose)
            detect_dock(scan, pa.nominal_only(DockConfig()), cfg)
    monkeypatch.setattr(wrongu, "wrong_width_us", orig)
    return calls


def test_wrong_width_us_with_tabled_distances_is_the_rule_as_written(monkeypatch):
    calls = _collected_calls(monkeypatch)
    rng = np.random.default_rng(8)
    found = 0
    for (lines, dock, config, pts, *rest), kw in calls:
        # as detected, and with the lines nudged (ties and near-misses of the tests move)
        for nudge in (0.0, 0.05, 0.3):
            ls = lines if nudge == 0.0 else [
                type(ln)(ln.normal, ln.offset + float(rng.normal(0, nudge)),
                         ln.ends + rng.normal(0, nudge, (2, 2)), ln.count, ln.sigma, ln.index,
                         ln.spread) for ln in lines]
            got = wrongu.wrong_width_us(ls, dock, config, pts, *rest, **kw)
            want = _wrong_width_us_reference(ls, dock, config, pts, *rest, **kw)
            assert len(got) == len(want)
            for u, v in zip(got, want, strict=True):
                assert all(a is b and sa == sb for (a, sa), (b, sb) in zip(u, v, strict=True))
            found += len(got)
    assert len(calls) > 30 and found > 3


def test_tabled_distances_are_the_numpy_products(monkeypatch):
    if not npblas.AVAILABLE:
        pytest.skip("numpy's OpenBLAS not found: only the numpy code runs")
    from mppidock.perception.lines import Line

    rng = np.random.default_rng(9)
    for n in (1, 2, 7, 30):
        lines = []
        for _ in range(n):
            a = rng.uniform(-np.pi, np.pi)
            nrm = np.array([np.cos(a), np.sin(a)])
            lines.append(Line(nrm, float(rng.uniform(-40, 40)), rng.uniform(-40, 40, (2, 2)),
                              10, 0.01, np.arange(10)))
        got = wrongu._dists(lines)
        monkeypatch.setattr(npblas, "AVAILABLE", False)
        want = wrongu._dists(lines)
        monkeypatch.setattr(npblas, "AVAILABLE", True)
        assert got == want and len(got[0]) == 3 * n


# ------------------------------------------------------------ runon.unbroken compiled
def _benchmark_scans(names, n):
    from mppidock.config import DockConfig

    hs, pa = _bench_modules()

    for name in names:
        for i in range(n):
            rng = np.random.default_rng(np.random.SeedSequence([pa.hs_seed(name), i]))
            case = hs.make_case(name, rng, DockConfig())
            yield pa._scan_obj(hs.scan_of(case, hs.CONDITIONS[name]["sensor"], rng), case.pose)


def test_unbroken_compiled_is_the_numpy_test(monkeypatch):
    if not npblas.AVAILABLE:
        pytest.skip("numpy's OpenBLAS not found: only the numpy code runs")
    from mppidock.perception import runon
    from mppidock.perception.detector import prepare_scan
    from mppidock.perception.lines import extract_lines, seeded_rng

    cfg = PerceptionConfig()
    rng = np.random.default_rng(10)
    verdicts = set()
    for scan in _benchmark_scans(("quay_0", "quay_2", "dropout_30_nan", "dropout_50",
                                  "spray_5", "harsh", "no_dock_shapes"), 4):
        ctx = prepare_scan(scan, cfg)
        if ctx is None or ctx.pts.world.shape[0] < 4:
            continue
        w = ctx.pts.world
        lines = extract_lines(w, ctx.pts.origin, cfg, seeded_rng(0))
        for _ in range(10):  # lines through two returns, most with few returns in the band
            a, b = rng.choice(w.shape[0], 2, replace=False)
            if (ln := _make_line(w[[a, b]], np.array([a, b]), ctx.pts.origin)) is not None:
                lines.append(ln)
        for ln in lines:
            for dropout in (0.0, 0.3, 0.5):
                got = runon.unbroken(ctx.pts, ln, cfg, dropout)
                monkeypatch.setattr(npblas, "AVAILABLE", False)
                want = runon.unbroken(ctx.pts, ln, cfg, dropout)
                monkeypatch.setattr(npblas, "AVAILABLE", True)
                assert type(got) is type(want) and got == want
                verdicts.add(got)
    assert verdicts == {True, False}


# ------------------------------------------------------------ the slide's checks skipped
def test_the_slide_without_checks_of_copies_it_would_not_take():
    """slide_along_axis leaves out the structure checks (``score(h, worth)``) of a copy
    whose score would not let it replace the reading: it picks the copy the slide that
    checks every copy picks, on random counts and checks (a copy the checks would refuse
    among them)."""
    from mppidock.perception import slide
    from mppidock.perception.uscore import Hypothesis

    cfg = PerceptionConfig()
    rng = np.random.default_rng(11)
    taken = 0
    for _ in range(500):
        draws = {}  # per shift: (support, contra, crossed)

        def counts(m, _d=draws):
            key = round(float(m.center[0]) * 1e6)
            if key not in _d:
                _d[key] = (int(rng.integers(0, 200)), int(rng.integers(0, 40)),
                           bool(rng.random() < 0.3))
            m.support, m.contra, crossed = _d[key]
            m.score = m.support - cfg.score_contra_weight * m.contra
            return crossed

        def lazy(m, worth=None):
            crossed = counts(m)
            if worth is None or worth(m):
                m.crossed = crossed

        def eager(m, worth=None):
            m.crossed = counts(m)

        h = Hypothesis(center=np.array([0.0, 0.0]), theta=0.0, roles=(), kind="pair",
                       covariance=np.zeros((3, 3)))
        lazy(h)
        a = slide.slide_along_axis(h, lazy, cfg)
        b = slide.slide_along_axis(h, eager, cfg)
        assert (a is h) == (b is h) and np.array_equal(a.center, b.center)
        taken += a is not h
    assert 50 < taken < 450


def test_least_gap_is_numpys():
    from mppidock.perception.across import _least_gap

    rng = np.random.default_rng(13)
    for _ in range(300):
        ea = rng.uniform(-30, 30, (int(rng.integers(1, 12)), 2))
        eb = rng.uniform(-30, 30, (int(rng.integers(1, 12)), 2))
        if rng.random() < 0.3:  # a shared end: a gap of 0
            eb[0] = ea[-1]
        want = np.min(np.hypot(*(ea[:, None, :] - eb[None, :, :]).T))
        assert _least_gap(ea, eb) == want
