"""Point-cloud filtering in the base frame: workspace crop, plate removal, voxel grid
and statistical outlier removal (open3d), as the original pipeline did."""

from __future__ import annotations

import numpy as np
import open3d as o3d

from dough_framework.perception.params import PerceptionParams
from dough_framework.types import FloatArray

o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)


def crop(points: FloatArray, params: PerceptionParams, min_z: float | None = None) -> FloatArray:
    """Points inside the workspace box and at least ``min_z`` (default: the plate
    threshold ``plate_height_m``) above the plate."""
    lo = np.asarray(params.crop_min, dtype=np.float64)
    hi = np.asarray(params.crop_max, dtype=np.float64)
    keep = np.all((points >= lo) & (points <= hi), axis=1)
    keep &= points[:, 2] >= (params.plate_height_m if min_z is None else min_z)
    out: FloatArray = points[keep]
    return out


def downsample(points: FloatArray, params: PerceptionParams) -> FloatArray:
    """Voxel-grid average (``voxel_size_m``), then statistical outlier removal."""
    if len(points) == 0:
        return points.reshape(0, 3)
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    if params.voxel_size_m > 0:
        pcd = pcd.voxel_down_sample(params.voxel_size_m)
    n = len(pcd.points)
    if params.outlier_neighbors > 0 and n > params.outlier_neighbors:
        pcd, _ = pcd.remove_statistical_outlier(
            nb_neighbors=params.outlier_neighbors, std_ratio=params.outlier_std_ratio
        )
    out: FloatArray = np.asarray(pcd.points, dtype=np.float64)
    # open3d's voxel order depends on hashing; sort so the cloud is reproducible.
    return out[np.lexsort((out[:, 2], out[:, 1], out[:, 0]))]


def filter_cloud(points: FloatArray, params: PerceptionParams) -> FloatArray:
    """The dough cloud: crop + plate removal, then voxel grid and outlier removal."""
    return downsample(crop(points, params), params)
