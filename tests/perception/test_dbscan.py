"""The compiled DBSCAN of the robust chain gives scikit-learn's labels."""

import numpy as np
import pytest
from sklearn.cluster import DBSCAN

from mppidock.perception.segmentation import dbscan


@pytest.mark.parametrize("seed", range(6))
def test_labels_equal_sklearn(seed):
    rng = np.random.default_rng(seed)
    for _ in range(40):
        n = int(rng.integers(1, 300))
        scale = float(rng.uniform(0.2, 4.0))
        # clumps and lines, like voxel centroids of walls and boats, plus scattered points
        k = int(rng.integers(1, 6))
        centers = rng.uniform(-10, 10, (k, 2))
        pts = centers[rng.integers(k, size=n)] + rng.normal(0, scale, (n, 2))
        eps = float(rng.uniform(0.1, 1.2))
        ms = int(rng.integers(1, 7))
        want = DBSCAN(eps=eps, min_samples=ms).fit_predict(pts)
        got = dbscan(pts, eps, ms)
        np.testing.assert_array_equal(got, want)


def test_degenerate_inputs():
    assert dbscan(np.zeros((0, 2)), 0.5, 3).shape == (0,)
    np.testing.assert_array_equal(dbscan(np.zeros((1, 2)), 0.5, 3), [-1])
    np.testing.assert_array_equal(dbscan(np.zeros((1, 2)), 0.5, 1), [0])
    # duplicates are each other's neighbours; far coordinates do not overflow the grid
    pts = np.array([[1e6, -1e6]] * 4 + [[0.0, 0.0]])
    np.testing.assert_array_equal(dbscan(pts, 0.5, 3),
                                  DBSCAN(eps=0.5, min_samples=3).fit_predict(pts))


def test_huge_spread_falls_back_to_all_pairs():
    pts = np.array([[0.0, 0.0], [0.1, 0.0], [0.2, 0.0], [1e300, 0.0], [-1e300, 5.0]])
    np.testing.assert_array_equal(dbscan(pts, 0.5, 3), [0, 0, 0, -1, -1])
