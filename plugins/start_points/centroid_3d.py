"""Centroid-3D start point: the dough's centre of mass at constant density."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dough_framework import hookimpl
from dough_framework.context import RunContext
from dough_framework.errors import ConfigError
from dough_framework.protocols import StartPolicy
from dough_framework.registry import Params, Register
from dough_framework.types import FloatArray, Observation, StartChoice, Target
from dough_framework.validation import bounded

WEIGHTINGS = ("column", "point")


@dataclass
class Centroid3DParams(Params):
    """How the cloud stands for the solid.

    ``weighting="point"`` (default, the original rig's rule and the one the presets were
    fitted with): the plain mean of the points, which under-counts thick regions (one
    surface point per column) and puts z on the surface. ``weighting="column"``, the
    solid's centre of mass: the cloud is the top surface seen from above, so it is
    binned into xy cells of ``cell_m``; each cell is a column of material from the plate
    (z = 0) to its highest point h, weighted by its volume h * cell^2. The centre is
    ``(sum h x, sum h y) / sum h`` and ``z = sum h^2 / (2 sum h)`` (each column's own
    centre of mass is at h/2). ``cell_m`` only has to exceed the xy jitter of points
    stacked in one column (voxel clouds); 3 mm is twice the reference clouds' 1.5 mm
    point spacing.
    """

    name: str = "centroid_3d"
    weighting: str = "point"
    cell_m: float = bounded(0.003, ge=1e-4)


def column_heights(cloud: FloatArray, cell: float) -> tuple[FloatArray, FloatArray]:
    """Per occupied xy cell: the mean xy of its points and its top height (max z >= 0).

    Cells are centred on the lowest x and y of the cloud, so a cloud on a lattice of
    pitch ``cell`` (a voxel-grid cloud) puts every lattice column in its own cell.
    """
    keys = np.rint((cloud[:, :2] - cloud[:, :2].min(axis=0)) / cell).astype(np.int64)
    _, inverse, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.reshape(-1)
    n = counts.shape[0]
    xy = np.stack(
        [np.bincount(inverse, weights=cloud[:, i], minlength=n) / counts for i in (0, 1)], axis=1
    )
    top = np.full(n, -np.inf)
    np.maximum.at(top, inverse, cloud[:, 2])
    return xy, np.maximum(top, 0.0)


def make_centroid_3d(params: Centroid3DParams, ctx: RunContext) -> StartPolicy:
    """S = centre of mass of the dough (constant density), see ``Centroid3DParams``."""
    if params.weighting not in WEIGHTINGS:
        raise ConfigError(
            f"start_point centroid_3d: weighting {params.weighting!r} is unknown; "
            f"use one of {', '.join(WEIGHTINGS)}"
        )

    def start(obs: Observation, target: Target) -> StartChoice | None:
        if len(obs.cloud) == 0:
            return None
        if params.weighting == "point":
            x, y, z = (float(v) for v in obs.cloud.mean(axis=0))
            return StartChoice(point=(x, y, z))
        xy, h = column_heights(obs.cloud, params.cell_m)
        total = float(h.sum())
        if total <= 0.0:
            return None
        cx, cy = (float(v) for v in (h @ xy) / total)
        return StartChoice(point=(cx, cy, float(h @ h) / (2.0 * total)))

    return start


@hookimpl
def dough_register_start_points(register: Register) -> None:
    register(
        "centroid_3d",
        make_centroid_3d,
        config=Centroid3DParams,
        description="centre of mass of the dough cloud (height-weighted columns by default)",
    )
