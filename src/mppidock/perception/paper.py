"""The paper's published chain (``method="paper"``), kept as the baseline.

Paper section "Lidar Scan Processing", as printed: range filter; DBSCAN, the dock is the
densest (largest) cluster and its centroid is the dock center; a Gaussian mixture of ``M = 3``
components splits it into walls; scikit-learn ``RANSACRegressor`` fits ``y = m x + c`` to each;
the two walls with the closest slopes are the parallel ones and
``theta_dock = (arctan m1 + arctan m2) / 2``; entry point
``C + d_entry [cos(theta + pi), sin(theta + pi)]``. All in the vessel frame, then transformed to
the world frame. Known weaknesses (docs/perception.md): vertical walls cannot be fitted,
``theta`` is only defined modulo pi (its sign is never resolved), the centroid is biased toward
the walls in view, and grazing walls become DBSCAN noise.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
from sklearn.cluster import DBSCAN
from sklearn.linear_model import RANSACRegressor
from sklearn.mixture import GaussianMixture

from mppidock.config import DockConfig
from mppidock.perception.config import PerceptionConfig
from mppidock.perception.estimate import DockEstimate, entry_point, wrap_angle
from mppidock.perception.segmentation import scan_points
from mppidock.world.frames import rotation


def _fit_line(pts: np.ndarray, seed: int):
    """``(m, c, inlier mask)`` of ``y = m x + c`` by RANSACRegressor, or ``None``."""
    if pts.shape[0] < 3:
        return None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            reg = RANSACRegressor(random_state=seed).fit(pts[:, :1], pts[:, 1])
    except ValueError:  # no consensus set (e.g. a vertical wall's points)
        return None
    m = float(reg.estimator_.coef_[0])
    c = float(reg.estimator_.intercept_)
    if not (math.isfinite(m) and math.isfinite(c)):
        return None
    return m, c, np.asarray(reg.inlier_mask_, dtype=bool)


def detect_dock_paper(scan, dock: DockConfig, config: PerceptionConfig) -> DockEstimate:
    """The paper's estimate from one scan (world frame); ``none`` below three points / walls.

    ``status`` is ``"full"`` with three fitted walls, ``"partial"`` with two; labels are
    ``"side"`` for the parallel pair and ``"back"`` for the third. ``covariance`` is the fixed
    nominal ``diag(paper_sigma_pos^2, paper_sigma_pos^2, paper_sigma_theta^2)`` (the chain has
    no error model).
    """
    stamp = float(scan.stamp)
    pts = scan_points(scan, config)
    if pts is None or pts.vessel.shape[0] < max(config.min_points, config.paper_gmm_components):
        return DockEstimate.none(stamp)
    local = pts.vessel
    labels = DBSCAN(eps=config.paper_dbscan_eps,
                    min_samples=config.paper_dbscan_min_samples).fit_predict(local)
    ids, counts = np.unique(labels[labels >= 0], return_counts=True)
    if ids.size == 0:
        return DockEstimate.none(stamp)
    dock_pts = local[labels == ids[np.argmax(counts)]]
    if dock_pts.shape[0] < max(config.min_points, config.paper_gmm_components):
        return DockEstimate.none(stamp)
    center_l = dock_pts.mean(axis=0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        comp = GaussianMixture(config.paper_gmm_components,
                               random_state=config.paper_seed).fit_predict(dock_pts)
    fits = []
    for k in range(config.paper_gmm_components):
        f = _fit_line(dock_pts[comp == k], config.paper_seed)
        if f is not None:
            fits.append((f, dock_pts[comp == k]))
    if len(fits) < 2:
        return DockEstimate.none(stamp)
    ang = [math.atan(f[0][0]) for f in fits]
    best = None
    for i in range(len(fits)):
        for j in range(i + 1, len(fits)):
            diff = abs(ang[i] - ang[j])
            if best is None or diff < best[0]:
                best = (diff, i, j)
    _, i, j = best
    theta_l = 0.5 * (ang[i] + ang[j])
    # vessel -> world (paper "Transformation to World Frame")
    psi = pts.psi
    rot = rotation(psi)
    center = rot @ center_l + pts.origin
    theta = float(wrap_angle(theta_l + psi))
    walls, normals, wl, inl = [], [], [], []
    for k, ((m, cc, mask), p) in enumerate(fits):
        xs = p[mask, 0] if mask.any() else p[:, 0]
        x0, x1 = float(xs.min()), float(xs.max())
        seg = np.array([[x0, m * x0 + cc], [x1, m * x1 + cc]]) @ rot.T + pts.origin
        walls.append(seg.reshape(4))
        nrm = np.array([-m, 1.0]) / math.hypot(m, 1.0)
        nw = rot @ nrm
        normals.append([nw[0], nw[1], float(nw @ seg[0])])
        wl.append("side" if k in (i, j) else "back")
        inl.append(int(mask.sum()))
    cov = np.diag([config.paper_sigma_pos ** 2, config.paper_sigma_pos ** 2,
                   config.paper_sigma_theta ** 2])
    return DockEstimate(
        status="full" if len(fits) >= 3 else "partial", center=center, theta=theta,
        entry=entry_point(center, theta, dock.entry_offset),
        walls=np.array(walls).reshape(-1, 4), wall_normals=np.array(normals).reshape(-1, 3),
        wall_labels=tuple(wl), inliers=np.array(inl, dtype=int), covariance=cov,
        quality=len(fits) / config.paper_gmm_components, stamp=stamp)


__all__ = ["detect_dock_paper"]
