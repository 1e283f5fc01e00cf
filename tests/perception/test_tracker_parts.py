"""The tracker's parts in their own modules (perception/modes.py, perception/approach.py):
the shortcuts taken for speed give the same numbers as the plain computations."""

from __future__ import annotations

import math

import numpy as np

from mppidock.config import DockConfig
from mppidock.perception.approach import approach_length
from mppidock.perception.estimate import DockEstimate
from mppidock.perception.modes import Mode, _clearly_positive, sanitize, wrap_scalar
from mppidock.perception.tracker import approach_length as tracker_approach_length
from mppidock.world.frames import wrap_angle


def _sanitize_always_eigh(cov):
    """The covariance clean-up without the Gershgorin shortcut (oracle)."""
    c = np.array(cov, dtype=float)
    if not np.all(np.isfinite(c)):
        c = np.where(np.isfinite(c), c, 0.0)
        bad = ~np.isfinite(np.diag(np.asarray(cov, float)))
        c[np.diag_indices(3)] = np.where(bad, 1.0e4, np.diag(c))
    c = 0.5 * (c + c.T)
    c[np.diag_indices(3)] = np.clip(np.diag(c), [1e-4, 1e-4, math.radians(0.1) ** 2], 1.0e4)
    w, v = np.linalg.eigh(c)
    if w.min() <= 0:
        c = (v * np.maximum(w, 1e-12)) @ v.T
    return c


def test_scalar_wrap_gives_the_array_wraps_numbers():
    rng = np.random.default_rng(3)
    edge = [-math.pi, math.pi, np.nextafter(-math.pi, -4.0), np.nextafter(math.pi, 4.0),
            0.0, -0.0, 2 * math.pi, -2 * math.pi, 1e-17, -1e-17, 7.0 * math.pi]
    for a in edge + list(rng.uniform(-20.0, 20.0, 5000)):
        w = wrap_scalar(float(a))
        assert w == float(wrap_angle(a)) and -math.pi <= w < math.pi


def test_sanitize_shortcut_gives_the_same_matrix_as_always_repairing():
    rng = np.random.default_rng(4)
    n_short = n_repair = 0
    for k in range(3000):
        scale = 10.0 ** rng.uniform(-6, 4, 3)
        a = rng.normal(size=(3, 3)) * np.sqrt(np.outer(scale, scale))
        cov = a @ a.T if k % 3 else a + a.T  # positive semi-definite or indefinite
        if k % 4 == 0:  # near-diagonal, as the detector's covariances
            cov = np.diag(scale) + 0.1 * rng.uniform(-1, 1) * a @ a.T / np.abs(a @ a.T).max() \
                * scale.min()
        if k % 7 == 0:
            cov[0, 1] = cov[1, 0] = math.sqrt(abs(cov[0, 0] * cov[1, 1]))  # singular pair
        if k % 11 == 0:
            cov[2, 2] = np.nan
        n_short += _clearly_positive(_sanitize_always_eigh(cov))
        if np.all(np.isfinite(cov)):
            n_repair += np.linalg.eigvalsh(0.5 * (cov + cov.T)).min() <= 0
        assert np.array_equal(sanitize(cov), _sanitize_always_eigh(cov))
    assert n_short > 500 and n_repair > 500  # both paths were taken


def test_clearly_positive_never_claims_an_indefinite_matrix():
    rng = np.random.default_rng(5)
    for _ in range(3000):
        v = np.linalg.qr(rng.normal(size=(3, 3)))[0]
        w = np.array([1.0, 10.0 ** rng.uniform(-14, 0), rng.choice([-1.0, 0.0, 1e-13])])
        c = (v * w) @ v.T
        c = 0.5 * (c + c.T)
        if _clearly_positive(c):
            assert np.linalg.eigvalsh(c).min() > 0


def test_mode_correct_is_the_kalman_update():
    p = np.diag([0.04, 0.09, 0.01])
    r = np.diag([0.01, 0.01, 0.0004])
    m = Mode(x=np.array([1.0, 2.0, 3.1]), p=p.copy(), last=DockEstimate.none(), t_update=0.0)
    z = np.array([1.2, 1.9, -3.1])  # heading across +-pi
    y = np.array([z[0] - 1.0, z[1] - 2.0, wrap_scalar(z[2] - 3.1)])
    s_inv = np.linalg.inv(p + r)
    meas = DockEstimate.none()
    m.correct(y, s_inv, meas, 5.0, True)
    k = p @ np.linalg.inv(p + r)
    x = np.array([1.0, 2.0, 3.1]) + k @ y
    assert np.allclose(m.x[:2], x[:2]) and math.isclose(m.x[2], wrap_angle(x[2]))
    assert -math.pi <= m.x[2] < math.pi
    assert np.allclose(m.p, (np.eye(3) - k) @ p) and np.array_equal(m.p, m.p.T)
    assert m.confirmed and m.t_update == 5.0 and m.last is meas and not m.full


def test_approach_outline_kept_per_dock_size_and_margin():
    assert tracker_approach_length is approach_length  # re-exported where callers look
    small, big = DockConfig(width=3.0, depth=4.0), DockConfig(width=6.0, depth=8.0)
    o, c = (6.0, 0.0), (0.0, 0.0)
    ls = approach_length(o, c, 0.0, small, 0.6)
    lb = approach_length(o, c, 0.0, big, 0.6)
    lm = approach_length(o, c, 0.0, small, 1.0)
    assert lb > ls and lm > ls
    assert approach_length(o, c, 0.0, small, 0.6) == ls  # cached outline, same number
    assert approach_length((math.nan, 0.0), c, 0.0, small, 0.6) == math.inf


def test_evidence_compares_rival_readings_only():
    from mppidock.perception.modes import add_evidence

    def mode(x, y):
        return Mode(x=np.array([x, y, 0.0]), p=np.eye(3), last=None, t_update=0.0)

    near_a, near_b, far = mode(0.0, 0.0), mode(3.0, 2.0), mode(20.0, 0.0)
    keep = math.exp(-1.0 / 25.0)
    # the far reading scores most, but it is no rival of the other two: between those two
    # near_a leads; far is compared with nothing
    add_evidence([(near_a, 300.0), (near_b, 290.0), (far, 500.0)], lambda best: 1.0, keep,
                 5.9)
    assert (near_a.compared, near_a.top) == (1.0, 1.0)
    assert (near_b.compared, near_b.top) == (1.0, 0.0)
    assert (far.compared, far.top) == (0.0, 0.0)
    # all rivals: the rule as it was (one best, one leader, every reading compared)
    add_evidence([(near_a, 300.0), (near_b, 301.5)], lambda best: 1.0, keep, 5.9)
    assert (near_a.compared, near_a.top) == (keep + 1.0, keep)
    assert (near_b.compared, near_b.top) == (keep + 1.0, 1.0)
    # a tie within the lead adds nothing
    add_evidence([(near_a, 300.0), (near_b, 300.5)], lambda best: 1.0, keep, 5.9)
    assert (near_a.compared, near_a.top) == (keep + 1.0, keep)
