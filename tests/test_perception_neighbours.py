"""The compiled nearest-neighbour search returns cKDTree's distances and neighbours."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from dough_framework.errors import PerceptionError
from dough_framework.perception.neighbours import distances, nearest


@pytest.mark.parametrize("seed", range(6))
def test_same_as_ckdtree_bit_for_bit(seed: int) -> None:
    rng = np.random.default_rng(seed)
    dim, n, k = 2 + seed % 2, int(rng.integers(1, 400)), int(rng.integers(1, 25))
    k = min(k, n)
    points = rng.normal(size=(n, dim)) * rng.uniform(0.001, 1.0, dim)
    queries = np.concatenate([points, 3 * rng.normal(size=(50, dim))])
    want_d, want_i = cKDTree(points).query(queries, k=k)
    got_d, got_i = nearest(points, queries, k)
    np.testing.assert_array_equal(got_d, want_d.reshape(got_d.shape))
    np.testing.assert_array_equal(got_i, want_i.reshape(got_i.shape))
    np.testing.assert_array_equal(distances(points, queries, k), got_d)


@pytest.mark.parametrize("seed", range(4))
def test_points_above_the_queries_plane_same_as_ckdtree(seed: int) -> None:
    """Chamfer's case: a cloud a gap above (or below) flat queries spread farther than
    it, so the search stops on the bound that adds the gap in z to the one in xy."""
    rng = np.random.default_rng(seed)
    cloud = rng.uniform([0.0, 0.0, 0.002], [0.06, 0.06, 0.02], (int(rng.integers(5, 400)), 3))
    cloud[:, 2] *= 1 - 2 * (seed % 2)
    disc = np.column_stack([rng.uniform(-0.02, 0.08, (300, 2)), np.zeros(300)])
    for points, queries in ((cloud, disc), (disc, cloud)):
        k = int(rng.integers(1, 10))
        want_d, want_i = cKDTree(points).query(queries, k=k)
        got_d, got_i = nearest(points, queries, k)
        np.testing.assert_array_equal(got_d, want_d.reshape(got_d.shape))
        np.testing.assert_array_equal(got_i, want_i.reshape(got_i.shape))


def test_ties_give_ckdtree_neighbours() -> None:
    grid = np.stack(np.meshgrid(np.arange(12.0), np.arange(9.0)), axis=-1).reshape(-1, 2)
    queries = grid + 0.5  # four equidistant lattice points around each
    for k in (1, 4, 9):
        want_d, want_i = cKDTree(grid).query(queries, k=k)
        got_d, got_i = nearest(grid, queries, k)
        np.testing.assert_array_equal(got_d, want_d.reshape(got_d.shape))
        np.testing.assert_array_equal(got_i, want_i.reshape(got_i.shape))


def test_too_few_points_is_refused() -> None:
    with pytest.raises(PerceptionError, match="cannot find 3 nearest of 2 points"):
        distances(np.zeros((2, 3)), np.zeros((1, 3)), 3)
