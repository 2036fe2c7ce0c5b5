"""Metrics of a dough observation against a target (metres, base frame).

- :func:`iou_masks`: intersection over union of two boolean images (the paper's IoU).
- :func:`iou_outlines`: the same on a metric top-view grid: both outlines rasterised in
  base xy at ``cell`` metres on a square of half-size ``half_size`` around a centre.
- :func:`max_height`, :func:`height_at`: heights from the filtered dough cloud.
- :func:`chamfer`: symmetric mean nearest-neighbour distance between two point sets,
  used between the dough cloud and the target disc (:func:`disc_points`).
All IoUs lie in [0, 1]; two empty shapes have IoU 0.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from dough_framework.errors import PerceptionError
from dough_framework.perception.polygons import rasterize
from dough_framework.types import BoolArray, FloatArray


def iou_masks(a: BoolArray, b: BoolArray) -> float:
    """|a & b| / |a | b| of two same-sized masks (0 when both are empty)."""
    if a.shape != b.shape:
        raise PerceptionError(
            f"cannot compare masks of shapes {a.shape} and {b.shape}: "
            "detect the target in the same camera image size"
        )
    union = int(np.count_nonzero(a | b))
    return 0.0 if union == 0 else int(np.count_nonzero(a & b)) / union


def grid_origin(center: npt.ArrayLike, cell: float, half_size: float) -> tuple[FloatArray, int]:
    """Centre of cell (0, 0) and the number of cells per side of the metric grid."""
    size = max(1, int(round(2 * half_size / cell)))
    origin = np.asarray(center, dtype=np.float64)[:2] - (size / 2 - 0.5) * cell
    return origin, size


def iou_outlines(
    a: FloatArray, b: FloatArray, center: npt.ArrayLike, cell: float, half_size: float
) -> float:
    """IoU of two base-frame outlines rasterised on the metric grid around ``center``."""
    origin, size = grid_origin(center, cell, half_size)
    return iou_masks(rasterize(a, origin, cell, size), rasterize(b, origin, cell, size))


def max_height(cloud: FloatArray) -> float:
    """Highest z of the (filtered) dough cloud; raises for an empty cloud."""
    if len(cloud) == 0:
        raise PerceptionError("empty dough cloud: no height to measure")
    return float(np.max(cloud[:, 2]))


def height_at(cloud: FloatArray, xy: npt.ArrayLike, k: int = 3) -> float:
    """Mean z of the ``k`` cloud points nearest to ``xy`` in the plate plane."""
    if len(cloud) == 0:
        raise PerceptionError("empty dough cloud: no height to measure")
    if k < 1:
        raise PerceptionError(f"height_at needs k >= 1 neighbours, got {k}")
    p = np.asarray(xy, dtype=np.float64).reshape(2)
    d2 = np.sum((cloud[:, :2] - p) ** 2, axis=1)
    k = min(k, len(cloud))
    nearest = np.argpartition(d2, k - 1)[:k]
    return float(np.mean(cloud[nearest, 2]))


def disc_points(outline: FloatArray, spacing: float) -> FloatArray:
    """The filled outline sampled on a square lattice of ``spacing``, at z = 0."""
    lo, hi = outline.min(axis=0), outline.max(axis=0)
    half = float(np.max(hi - lo)) / 2 + spacing
    origin, size = grid_origin((lo + hi) / 2, spacing, half)
    inside = rasterize(outline, origin, spacing, size)
    i, j = np.nonzero(inside)
    if len(i) == 0:
        raise PerceptionError("target outline encloses no sample point: it is too small")
    return np.column_stack([origin[0] + j * spacing, origin[1] + i * spacing, np.zeros(len(i))])


def chamfer(a: FloatArray, b: FloatArray) -> float:
    """Symmetric Chamfer distance (metres): half the sum of the mean distance from each
    point of one set to the nearest point of the other."""
    from dough_framework.perception.neighbours import distances  # numba: 0.5 s to import

    if len(a) == 0 or len(b) == 0:
        raise PerceptionError("Chamfer distance needs two non-empty point sets")
    d_ab, d_ba = distances(b, a)[:, 0], distances(a, b)[:, 0]
    return 0.5 * (float(np.mean(d_ab)) + float(np.mean(d_ba)))
