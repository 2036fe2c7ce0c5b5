"""The dough's height field on the plate grid, estimated from one observation.

The filtered cloud (base frame, voxel averages of ``perception.voxel_size_m``) gives
heights at scattered points; the outline gives where the dough ends. Per voxel column
the highest point is the top surface (lower ones are wall points). Inside the outline
the field is the linear interpolation of those tops and of the outline itself at zero
height (so a thin rim below the cloud's plate threshold ramps down to the edge, and
cells under the parked pin or in a shadow are bridged by their neighbours; the nearest
top where nothing surrounds a cell), outside it zero, and no wall is steeper than
``wall_angle_deg`` from the outline. When the dough's
volume is known (it is conserved: the first estimate's), the cells no point vouches
for (farther than ``support_m`` from every top) are scaled so the total matches it.
The grid follows :class:`~dough_framework.sim.heightfield.HeightField`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage
from scipy.interpolate import LinearNDInterpolator, NearestNDInterpolator
from scipy.spatial import cKDTree

from dough_framework.errors import ConfigError
from dough_framework.perception.polygons import fill
from dough_framework.sim.heightfield import HeightField
from dough_framework.types import BoolArray, FloatArray, Observation

#: Scale limits of the volume correction of unsupported cells.
_SCALE_RANGE = (0.5, 2.0)


@dataclass(frozen=True)
class GridSpec:
    """A square plate grid: ``size_m`` side, ``cell_m`` cells, centred on ``center``."""

    center: tuple[float, float]
    cell_m: float = 0.001
    size_m: float = 0.24

    def __post_init__(self) -> None:
        if not (0.0 < self.cell_m <= 0.002 and self.size_m >= 20 * self.cell_m):
            raise ConfigError(
                f"lookahead grid: cell_m must be in (0, 0.002] m and size_m >= 20 cells, "
                f"got cell_m={self.cell_m}, size_m={self.size_m}"
            )

    def empty(self) -> HeightField:
        """An all-zero field on this grid."""
        n = int(round(self.size_m / self.cell_m))
        half = (n - 1) * self.cell_m / 2
        origin = (self.center[0] - half, self.center[1] - half)
        return HeightField(np.zeros((n, n)), self.cell_m, origin)


def outline_mask(outline: FloatArray, like: HeightField) -> BoolArray:
    """Cells of ``like`` whose centres lie inside ``outline``."""
    if len(outline) < 3:
        return np.zeros(like.shape, dtype=bool)
    return fill(like.shape, (outline - np.asarray(like.origin)) / like.cell)


@dataclass(frozen=True)
class EstimateParams:
    """``voxel_m``: the cloud's voxel size (perception.voxel_size_m); ``support_m``: a
    cell farther than this from every surface point is not observed; ``wall_angle_deg``:
    the steepest wall from the outline inward."""

    voxel_m: float = 0.004
    support_m: float = 0.006
    wall_angle_deg: float = 80.0


def surface_points(cloud: FloatArray, voxel_m: float) -> FloatArray:
    """The highest cloud point of every ``voxel_m`` xy column (the top surface)."""
    if len(cloud) == 0:
        return cloud.reshape(0, 3)
    key = np.floor(cloud[:, :2] / voxel_m).astype(np.int64)
    order = np.lexsort((-cloud[:, 2], key[:, 1], key[:, 0]))
    k = key[order]
    first = np.ones(len(k), dtype=bool)
    first[1:] = np.any(k[1:] != k[:-1], axis=1)
    out: FloatArray = cloud[order][first]
    return out


@dataclass
class Estimate:
    """The estimated field and which of its cells the cloud observed."""

    field: HeightField
    observed: BoolArray
    mask: BoolArray


def estimate_field(
    obs: Observation,
    grid: GridSpec,
    params: EstimateParams | None = None,
    volume_m3: float | None = None,
) -> Estimate:
    """The height field under ``obs`` on ``grid`` (see the module docstring)."""
    p = params or EstimateParams()
    field = grid.empty()
    mask = outline_mask(obs.outline, field)
    observed = np.zeros(field.shape, dtype=bool)
    tops = surface_points(obs.cloud, p.voxel_m)
    if not mask.any() or len(tops) == 0:
        return Estimate(field, observed, mask)
    xx, yy = field.xy()
    qx, qy = xx[mask], yy[mask]
    rim = _resample(obs.outline, p.voxel_m / 2)
    known = np.vstack([tops, np.column_stack([rim, np.zeros(len(rim))])])
    if len(tops) >= 3 and np.ptp(tops[:, 0]) > 0 and np.ptp(tops[:, 1]) > 0:
        h = LinearNDInterpolator(known[:, :2], known[:, 2])(qx, qy)
    else:
        h = np.full(qx.shape, np.nan)
    gaps = np.isnan(h)
    if gaps.any():
        h[gaps] = NearestNDInterpolator(tops[:, :2], tops[:, 2])(qx[gaps], qy[gaps])
    near, _ = cKDTree(tops[:, :2]).query(np.column_stack([qx, qy]))
    observed[mask] = near <= p.support_m
    field.h[mask] = h
    inside = ndimage.distance_transform_edt(mask) * field.cell
    np.minimum(field.h, math.tan(math.radians(p.wall_angle_deg)) * inside, out=field.h)
    if volume_m3 is not None:
        _match_volume(field, mask & ~observed, volume_m3)
    return Estimate(field, observed, mask)


def _resample(outline: FloatArray, step: float) -> FloatArray:
    """Points every ``step`` (at most) along the closed ``outline``."""
    closed = np.vstack([outline, outline[:1]])
    seg = np.diff(closed, axis=0)
    n = np.maximum(np.ceil(np.hypot(seg[:, 0], seg[:, 1]) / step).astype(np.int64), 1)
    t = np.concatenate([np.arange(k) / k for k in n])
    base = np.repeat(np.arange(len(seg)), n)
    out: FloatArray = closed[base] + t[:, None] * seg[base]
    return out


def _match_volume(field: HeightField, unsupported: BoolArray, volume_m3: float) -> None:
    """Scale the unsupported cells so that the field holds ``volume_m3`` (bounded)."""
    area = field.cell * field.cell
    free = float(field.h[unsupported].sum()) * area
    if free <= 0.0:
        return
    fixed = field.volume() - free
    scale = float(np.clip((volume_m3 - fixed) / free, *_SCALE_RANGE))
    field.h[unsupported] *= scale
