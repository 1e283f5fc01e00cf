"""The fourth speed round's paths give the code they replace exactly: a wall's free-end
shortfall found without sorting its returns (``shape._shortfall``, ``shape._sorted_ends``)
and with the cosines summed only where the bound can fail, column-wise extents
(``segmentation.column_extents``) and the wrong-width U's distances on Python floats
(``wrongu._min_abs`` / ``_argmax_abs`` / ``_argmin_abs``), and a beam's nearest model edge
with the position along it divided out only for a nearer hit
(``world.rays.nearest_segment_from``) and its bearing wrapped without ``fmod``
(``uscore_kernels._mod_two_pi``)."""

import math

import numba
import numpy as np

from mppidock.npsum import pairwise_sum
from mppidock.perception import wrongu
from mppidock.perception.segmentation import column_extents
from mppidock.perception.shape import _free_ends, _shortfall, _sorted_ends, _wall_returns
from mppidock.perception.uscore_kernels import _mod_two_pi
from mppidock.world.rays import nearest_segment_from, segment_terms


@numba.njit(cache=True)
def _shortfall_sorted(beam, ranges, off, along, near, lo, hi, band, sens_along, sens_off,
                      sigma, lmi, lml, steps, end_margin):  # pragma: no cover - compiled
    """``shape._shortfall`` as it was before this round: every cosine summed, the wall's
    returns sorted by ``np.argsort(kind="mergesort")`` (the sum over the ends, unchanged,
    is ``shape._free_ends``, the wall's returns ``shape._wall_returns``)."""
    idx = _wall_returns(near, along, lo, hi, end_margin)
    n = idx.shape[0]
    if n < lmi:
        return 0.0
    if abs(sens_off) <= 2.0 * band:
        return 0.0
    cos_along = np.empty(n)
    vals = np.empty(n)
    b_first, b_last = beam[idx[0]], beam[idx[0]]
    for k in range(n):
        i = idx[k]
        da, do = along[i] - sens_along, off[i] - sens_off
        cos_along[k] = abs(da) / max(np.hypot(da, do), 1e-9)
        vals[k] = along[i]
        b_first = min(b_first, beam[i])
        b_last = max(b_last, beam[i])
    order = idx[np.argsort(vals, kind="mergesort")]
    if along[order[-1]] - along[order[0]] < lml + 6.0 * sigma * (pairwise_sum(cos_along, 0, n)
                                                                  / n):
        return 0.0
    return _free_ends(beam, ranges, off, along, order[0], order[1], order[-1], order[-2],
                      b_first, b_last, lo, hi, band, sens_off, sigma, steps)


def test_sorted_ends_match_a_stable_sort():
    rng = np.random.default_rng(11)
    for case in range(3000):
        n = int(rng.integers(2, 40))
        v = rng.normal(size=n)
        if case % 3 == 0:
            v = np.round(v, 1)  # ties
        if case % 7 == 0:
            v[rng.integers(0, n, 2)] = np.nan
        if case % 11 == 0:
            v[:] = 0.0
            v[rng.integers(0, n)] = -0.0
        o = np.argsort(v, kind="mergesort")
        assert _sorted_ends(v) == (o[0], o[1], o[-2], o[-1])


def test_shortfall_matches_the_sorting_version():
    rng = np.random.default_rng(5)
    nonzero = 0
    for case in range(4000):
        n_beams = int(rng.integers(20, 160))
        beam = np.sort(rng.choice(n_beams, size=int(rng.integers(5, n_beams)), replace=False))
        ranges = rng.uniform(1.0, 30.0, n_beams)
        ranges[rng.random(n_beams) < 0.2] = np.inf
        ranges[rng.random(n_beams) < 0.05] = np.nan
        m = beam.size
        band = float(rng.uniform(0.2, 0.5))
        # returns spread along the wall in beam order (an end of the sweep is an end along
        # it), some off the line, positions rounded for ties
        along = np.sort(rng.uniform(-6.0, 6.0, m)) * rng.choice([-1.0, 1.0])
        along = np.round(along, int(rng.integers(1, 4)))
        if case % 5 == 0:
            along[rng.integers(0, m, 3)] = rng.uniform(-6.0, 6.0, 3)
        off = rng.normal(0.0, band, m)
        near = np.abs(off) <= band
        lo, hi = float(rng.uniform(-8.0, -2.0)), float(rng.uniform(2.0, 8.0))
        sigma = float(rng.choice([rng.uniform(0.0, 0.3), 0.0, -0.1, np.nan, 1e-3]))
        sens_along = float(rng.uniform(-10.0, 10.0))
        sens_off = float(rng.choice([rng.uniform(-30.0, 30.0), 0.1 * band]))
        lml = float(rng.uniform(0.5, 10.0))
        args = (beam, ranges, off, along, near, lo, hi, band, sens_along, sens_off, sigma,
                int(rng.integers(2, 8)), lml, int(rng.integers(1, 4)), 0.3)
        got, want = _shortfall(*args), _shortfall_sorted(*args)
        assert got == want or (math.isnan(got) and math.isnan(want)), case
        nonzero += want > 0.0
    assert nonzero > 100  # the cases reach the free-end sums, not only the early returns


def test_column_extents_match_the_axis_reductions():
    rng = np.random.default_rng(2)
    for case in range(300):
        a = rng.normal(size=(int(rng.integers(1, 300)), int(rng.integers(1, 5)))) * 50.0
        if case % 4 == 0:
            a[rng.integers(0, a.shape[0]), rng.integers(0, a.shape[1])] = np.nan
        want = a.max(axis=0) - a.min(axis=0)
        got = np.array(column_extents(a))
        assert np.array_equal(got, want, equal_nan=True)
        assert float(np.max(got)) == float(np.max(want)) or np.isnan(np.max(want))


def test_wrongu_pair_helpers_match_numpy():
    rng = np.random.default_rng(9)
    vals = [0.0, -0.0, 1.0, -1.0, 2.5, -2.5, np.nan, np.inf, -np.inf]
    pairs = [(a, b) for a in vals for b in vals]
    pairs += [tuple(rng.normal(size=2)) for _ in range(500)]
    for a, b in pairs:
        d = np.array([a, b])
        m, want_min = wrongu._min_abs((a, b)), np.abs(d).min()
        assert m == want_min or (math.isnan(m) and math.isnan(want_min))
        assert wrongu._argmax_abs((a, b)) == int(np.argmax(np.abs(d)))
        assert wrongu._argmin_abs((a, b)) == int(np.argmin(np.abs(d)))


@numba.njit(cache=True, inline="always")
def ray_segment_from(terms, j, dx, dy):  # pragma: no cover - compiled
    """``world.rays.ray_segment`` of segment ``j`` from ``segment_terms``' ``terms``, as
    the scoring cast it one segment at a time before this round."""
    px, py, ex, ey = terms[j, 0], terms[j, 1], terms[j, 2], terms[j, 3]
    den = dx * ey - dy * ex
    if den == 0.0:
        return -1.0, -1.0
    return terms[j, 4] / den, (px * dy - py * dx) / den


@numba.njit(cache=True)
def _nearest_by_loop(terms, dx, dy):  # pragma: no cover - compiled
    """The loop ``uscore_kernels._score_kernel`` made before this round."""
    best, bj, bs = np.inf, -1, 0.0
    for j in range(terms.shape[0]):
        t, s = ray_segment_from(terms, j, dx, dy)
        if t >= 0.0 and 0.0 <= s <= 1.0 and t < best:
            best, bj, bs = t, j, s
    return best, bj, bs


def test_nearest_segment_matches_the_loop_over_segments():
    rng = np.random.default_rng(8)
    hits = 0
    for case in range(400):
        segs = rng.uniform(-10.0, 10.0, (12, 4))
        if case % 4 == 0:
            segs = np.round(segs)  # shared ends, parallel edges, rays through corners
        ox, oy = (0.0, 0.0) if case % 5 == 0 else tuple(rng.uniform(-12.0, 12.0, 2))
        terms = segment_terms(segs, ox, oy)
        for a in np.concatenate([rng.uniform(-np.pi, np.pi, 60), np.arange(-4, 5) * np.pi / 4]):
            dx, dy = math.cos(a), math.sin(a)
            got, want = nearest_segment_from(terms, dx, dy), _nearest_by_loop(terms, dx, dy)
            assert got == want
            hits += got[1] >= 0
    assert hits > 1000


def test_unchecked_estimates_pass_the_checks():
    """The detector's and the tracker's estimates, made by ``DockEstimate.unchecked``, are
    what the checked constructor makes of the same fields, and pass its checks."""
    import dataclasses

    from _perception_helpers import nominal, view

    from mppidock.config import DockConfig
    from mppidock.perception import DockEstimate, DockPerception, detect_dock

    berth = DockConfig(x=30.0, y=-12.0, yaw=0.9)
    tracker = DockPerception(nominal(berth))
    made = 0
    for n, local in enumerate([(-12.0, 0.5), (-8.0, 3.0), (-6.0, -2.0), (-3.0, 0.1),
                               (-20.0, 9.0), (2.0, -7.0)]):
        scan = view(berth, local, seed=n)
        for est in (detect_dock(scan, nominal(berth)), tracker.update(scan)):
            fields = {f.name: getattr(est, f.name) for f in dataclasses.fields(est)}
            checked = DockEstimate(**fields)
            assert set(vars(checked)) == set(vars(est))
            made += est.status != "none"
    assert made >= 8
    bare = DockEstimate.unchecked(status="none", center=np.full(2, np.nan), theta=np.nan,
                                  entry=np.full(2, np.nan))
    ref = DockEstimate(status="none", center=np.full(2, np.nan), theta=np.nan,
                       entry=np.full(2, np.nan))
    for f in dataclasses.fields(ref):
        a, b = getattr(bare, f.name), getattr(ref, f.name)
        if isinstance(b, np.ndarray):
            assert a.shape == b.shape and np.array_equal(a, b, equal_nan=True)
        else:
            assert a == b or (a != a and b != b)


@numba.njit(cache=True)
def _mod_mismatches(xs):  # pragma: no cover - compiled
    """How many of ``xs`` ``uscore_kernels._mod_two_pi`` gives otherwise than numba's
    ``x % (2.0 * math.pi)`` (sign of zero included, NaN equal to NaN)."""
    bad = 0
    for x in xs:
        a, b = _mod_two_pi(x), x % (2.0 * math.pi)
        if a != a and b != b:
            continue
        if not (a == b and math.copysign(1.0, a) == math.copysign(1.0, b)):
            bad += 1
    return bad


def test_mod_two_pi_is_the_float_modulo():
    rng = np.random.default_rng(6)
    y = 2.0 * math.pi
    edges = [0.0, -0.0, y, -y, 2 * y, -2 * y, 3 * y, 4 * y, np.nextafter(y, 0.0),
             np.nextafter(-y, 0.0), np.nextafter(2 * y, 0.0), np.nextafter(-y, -10.0),
             -1e-300, 1e-300, -1e-17, 5e-324, -5e-324, np.inf, -np.inf, np.nan]
    xs = np.concatenate([rng.uniform(-20.0, 20.0, 200_000), rng.uniform(-7.0, 13.0, 200_000),
                         rng.normal(0.0, 1e-12, 1000), np.array(edges)])
    assert _mod_mismatches(xs) == 0
    # and Python's own float modulo, on the finite ones
    for x in xs[::997].tolist() + [e for e in edges if math.isfinite(e)]:
        got, want = _mod_two_pi(x), x % y
        assert got == want and math.copysign(1.0, got) == math.copysign(1.0, want)
