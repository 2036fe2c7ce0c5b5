"""The cloud filters compute open3d's voxel grid and statistical outlier removal to
the bit (the original pipeline used open3d; recordings and fixtures hold its clouds)."""

from __future__ import annotations

import subprocess
import sys
from typing import Any

import numpy as np
import pytest

from dough_framework.perception.cloud import crop, downsample, inliers, voxel_average
from dough_framework.perception.params import PerceptionParams


@pytest.fixture(scope="module")
def o3d() -> Any:
    """open3d, the reference (the tests that need it skip without it)."""
    return pytest.importorskip("open3d")


def _sorted(points: np.ndarray) -> np.ndarray:
    return points[np.lexsort((points[:, 2], points[:, 1], points[:, 0]))]


def _clouds(seed: int, count: int) -> list[np.ndarray]:
    """Random blobs of every size, some on a 1 mm lattice (points on voxel faces,
    duplicates, ties between neighbours)."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(count):
        n = int(rng.integers(30, 12000))
        pts = rng.normal(size=(n, 3)) * rng.uniform(0.002, 0.05, 3) + rng.uniform(-0.3, 0.3, 3)
        out.append(np.round(pts, 3) if k % 3 == 0 else pts)
    return out


@pytest.mark.parametrize("size", [0.004, 0.0015, 0.001])
def test_voxel_average_is_open3d_voxel_down_sample(o3d: Any, size: float) -> None:
    for pts in _clouds(1, 25) + [np.random.default_rng(9).uniform(-1, 1, (3000, 3))]:
        theirs = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts)).voxel_down_sample(size)
        np.testing.assert_array_equal(
            _sorted(voxel_average(pts, size)), _sorted(np.asarray(theirs.points))
        )


@pytest.mark.parametrize(("neighbors", "ratio"), [(20, 2.0), (5, 1.0), (30, 0.5)])
def test_inliers_are_open3d_remove_statistical_outlier(
    o3d: Any, neighbors: int, ratio: float
) -> None:
    for pts in _clouds(2, 25):
        cloud = voxel_average(pts, 0.004)
        if len(cloud) <= neighbors:
            continue
        pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(cloud))
        _, kept = pcd.remove_statistical_outlier(nb_neighbors=neighbors, std_ratio=ratio)
        np.testing.assert_array_equal(np.flatnonzero(inliers(cloud, neighbors, ratio)), kept)


def test_duplicates_are_outliers_as_in_open3d(o3d: Any) -> None:
    """A point whose neighbours all sit on it has mean distance 0: open3d drops it."""
    rng = np.random.default_rng(3)
    cloud = np.vstack([np.repeat([[0.1, 0.0, 0.01]], 25, axis=0), rng.normal(size=(60, 3)) * 0.01])
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(cloud))
    _, kept = pcd.remove_statistical_outlier(nb_neighbors=20, std_ratio=2.0)
    keep = inliers(cloud, 20, 2.0)
    np.testing.assert_array_equal(np.flatnonzero(keep), kept)
    assert not keep[:25].any()


def test_downsample_is_the_open3d_pipeline_sorted(o3d: Any) -> None:
    params = PerceptionParams()
    for pts in _clouds(4, 20):
        pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
        pcd = pcd.voxel_down_sample(params.voxel_size_m)
        if len(pcd.points) > params.outlier_neighbors:
            pcd, _ = pcd.remove_statistical_outlier(
                nb_neighbors=params.outlier_neighbors, std_ratio=params.outlier_std_ratio
            )
        np.testing.assert_array_equal(downsample(pts, params), _sorted(np.asarray(pcd.points)))


def test_crop_keeps_the_box_and_drops_nan() -> None:
    params = PerceptionParams()
    rng = np.random.default_rng(5)
    pts = rng.uniform(-0.2, 0.5, (5000, 3))
    pts[::97] = np.nan
    lo, hi = np.array(params.crop_min), np.array(params.crop_max)
    inside = np.all((pts >= lo) & (pts <= hi), axis=1)
    np.testing.assert_array_equal(crop(pts, params, min_z=-np.inf), pts[inside])
    high = inside & (pts[:, 2] >= params.plate_height_m)
    np.testing.assert_array_equal(crop(pts, params), pts[high])


def test_perception_does_not_import_open3d() -> None:
    """open3d costs ~0.7 s to import; a run's perception needs none of it."""
    code = "import sys, dough_framework.perception.pipeline; print('open3d' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
