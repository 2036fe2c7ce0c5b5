"""Point-cloud filtering in the base frame: workspace crop, plate removal, voxel grid
and statistical outlier removal, as the original pipeline did with open3d.

The voxel grid and the outlier removal compute what open3d's ``voxel_down_sample`` and
``remove_statistical_outlier`` compute, in the same floating-point order (sums taken
one term after another, as open3d's loops do), so their clouds are the same numbers
(``tests/test_perception_cloud.py`` compares them with open3d's where it is installed);
compiled loops (numba) and numpy do it without importing open3d (0.7 s) into every run.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from dough_framework.perception.neighbours import distances
from dough_framework.perception.params import PerceptionParams
from dough_framework.types import BoolArray, FloatArray


def crop(points: FloatArray, params: PerceptionParams, min_z: float | None = None) -> FloatArray:
    """Points inside the workspace box and at least ``min_z`` (default: the plate
    threshold ``plate_height_m``) above the plate."""
    floor = params.plate_height_m if min_z is None else min_z
    low = [*params.crop_min[:2], max(params.crop_min[2], floor)]
    # in the dtype numpy compares the points with a Python float in
    bounds = np.array([low, params.crop_max], dtype=np.result_type(points, 0.0))
    return _in_box(points, bounds)


@njit(cache=True, nogil=True)
def _in_box(points: FloatArray, bounds: FloatArray) -> FloatArray:  # pragma: no cover (compiled)
    """The rows of ``points`` with ``bounds[0] <= point <= bounds[1]`` (NaN is outside),
    in order (numpy's boolean indexing of rows is slow)."""
    keep = np.empty(points.shape[0], np.bool_)
    for i in range(points.shape[0]):
        inside = True
        for d in range(3):
            inside &= bounds[0, d] <= points[i, d] <= bounds[1, d]
        keep[i] = inside
    out = np.empty((keep.sum(), points.shape[1]), points.dtype)
    for n, j in enumerate(np.flatnonzero(keep)):
        out[n] = points[j]
    return out


def voxel_average(points: FloatArray, size: float) -> FloatArray:
    """The mean of the points in each occupied cube of edge ``size`` (cubes counted
    from half a cube below the smallest coordinates, as open3d does), in cube order."""
    # half a cube and the cube in the dtype numpy subtracts and divides the points in
    step = np.array([size * 0.5, size], dtype=np.result_type(points, 0.0))
    return _voxel_average(points, step[0], step[1])


@njit(cache=True, nogil=True)
def _voxel_average(points: FloatArray, half: float, size: float) -> FloatArray:  # pragma: no cover
    """:func:`voxel_average` (``half``: half of ``size``), compiled: cube numbers rank
    the occupied cubes' keys (counted in the grid when it is small, else sorted), and
    the sums add the points in input order, as open3d's accumulation does."""
    n = points.shape[0]
    cell = np.empty((n, 3), np.int64)
    for d in range(3):
        lo = points[:, d].min() - half
        for i in range(n):
            cell[i, d] = int(np.floor((points[i, d] - lo) / size))
    span = [cell[:, d].max() + 1 for d in range(3)]
    key = (cell[:, 0] * span[1] + cell[:, 1]) * span[2] + cell[:, 2]
    cubes = span[0] * span[1] * span[2]
    if cubes <= 8 * n + 4096:  # a small grid: count in it, no sort
        occupied = np.zeros(cubes, np.int64)
        occupied[key] = 1
        rank = np.cumsum(occupied)
        voxel = rank[key] - 1
        m = rank[-1]
    else:
        order = np.argsort(key, kind="mergesort")
        voxel = np.empty(n, np.int64)
        m = 0
        for j in range(n):
            m += j == 0 or key[order[j]] != key[order[j - 1]]
            voxel[order[j]] = m - 1
    sums = np.zeros((m, 3))
    counts = np.zeros(m, np.int64)
    for i in range(n):
        counts[voxel[i]] += 1
        for d in range(3):
            sums[voxel[i], d] += points[i, d]
    out = np.empty((m, 3))
    for v in range(m):
        for d in range(3):
            out[v, d] = sums[v, d] / counts[v]
    return out


def inliers(points: FloatArray, neighbors: int, std_ratio: float) -> BoolArray:
    """Statistical outlier test: a point is kept when the mean distance to its
    ``neighbors`` nearest points (itself included) is positive and below the mean of
    those means plus ``std_ratio`` standard deviations (Bessel-corrected)."""
    dist = distances(points, points, neighbors)
    total = np.zeros(len(points))
    for k in range(neighbors):  # nearest first, one term at a time
        total = total + dist[:, k]
    mean = total / neighbors
    positive = mean > 0
    cloud_mean = np.cumsum(np.where(positive, mean, 0.0))[-1] / len(points)
    square = np.where(positive, (mean - cloud_mean) * (mean - cloud_mean), 0.0)
    std = np.sqrt(np.cumsum(square)[-1] / (len(points) - 1))
    keep: BoolArray = positive & (mean < cloud_mean + std_ratio * std)
    return keep


def downsample(points: FloatArray, params: PerceptionParams) -> FloatArray:
    """Voxel-grid average (``voxel_size_m``), then statistical outlier removal; the
    points sorted by x, then y, then z."""
    if len(points) == 0:
        return points.reshape(0, 3)
    if params.voxel_size_m > 0:
        points = voxel_average(points, params.voxel_size_m)
    if params.outlier_neighbors > 0 and len(points) > params.outlier_neighbors:
        points = points[inliers(points, params.outlier_neighbors, params.outlier_std_ratio)]
    out: FloatArray = points[np.lexsort((points[:, 2], points[:, 1], points[:, 0]))]
    return out


def filter_cloud(points: FloatArray, params: PerceptionParams) -> FloatArray:
    """The dough cloud: crop + plate removal, then voxel grid and outlier removal."""
    return downsample(crop(points, params), params)
