"""Differentiable start point: the steepest point of the density-aware Chamfer distance.

The target outline is filled with a square lattice of points at z = 0 (``spacing_m``),
the DCD between that disc and the dough cloud is differentiated w.r.t. every cloud
point (``dough_framework.dcd``), and S is the cloud point with the largest xy gradient;
the roll direction is its descent direction (minus the xy gradient, normalised).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from dough_framework import hookimpl
from dough_framework.context import RunContext
from dough_framework.geometry import equivalent_radius, fill_polygon
from dough_framework.registry import Params, Register
from dough_framework.types import FloatArray, Observation, StartChoice, Target
from dough_framework.validation import bounded

if TYPE_CHECKING:  # scipy.spatial (0.4-0.9 s to import) loads with the policy
    from scipy.spatial import cKDTree


@dataclass
class DCDStartParams(Params):
    """``alpha`` multiplies squared distances in units of ``scale_m`` (metres; None =
    the target's equivalent radius, so the target is unit-scale as the paper's
    ``alpha = 1000`` assumes). ``spacing_m``: lattice pitch of the target disc; match
    it to the cloud's xy point spacing (1.5 mm in the reference captures) so the two
    densities are comparable."""

    name: str = "dcd"
    alpha: float = bounded(1000.0, gt=0.0)
    spacing_m: float = bounded(0.0015, ge=1e-4)
    scale_m: float | None = bounded(None, gt=0.0)


class DCDStart:
    """The policy; it caches the discretised target between calls."""

    def __init__(self, params: DCDStartParams) -> None:
        self.params = params
        self._key: bytes | None = None
        self._disc: FloatArray = np.empty((0, 3))
        self._tree: cKDTree | None = None
        self._scale = 1.0

    def _prepare(self, target: Target) -> None:
        from scipy.spatial import cKDTree

        key = np.ascontiguousarray(target.outline, dtype=np.float64).tobytes()
        if key == self._key:
            return
        xy = fill_polygon(target.outline, self.params.spacing_m)
        self._disc = np.column_stack([xy, np.zeros(len(xy))])
        self._tree = cKDTree(self._disc) if len(xy) else None
        self._scale = self.params.scale_m or equivalent_radius(target.outline)
        self._key = key

    def __call__(self, obs: Observation, target: Target) -> StartChoice | None:
        if len(obs.cloud) == 0:
            return None
        self._prepare(target)
        if self._tree is None:
            return None
        from dough_framework.dcd import dcd

        result = dcd(
            obs.cloud, self._disc, self.params.alpha, scale=self._scale, target_tree=self._tree
        )
        g_xy = result.grad[:, :2]
        mag = np.hypot(g_xy[:, 0], g_xy[:, 1])
        i = int(np.argmax(mag))
        if not mag[i] > 0.0:
            return None  # every gradient underflowed: the dough is far from the target
        d = -g_xy[i] / mag[i]
        x, y, z = (float(v) for v in obs.cloud[i])
        return StartChoice(point=(x, y, z), direction=(float(d[0]), float(d[1])))


def make_dcd(params: DCDStartParams, ctx: RunContext) -> DCDStart:
    """S = cloud point of largest DCD xy gradient; direction = its descent direction."""
    return DCDStart(params)


@hookimpl
def dough_register_start_points(register: Register) -> None:
    register(
        "dcd",
        make_dcd,
        config=DCDStartParams,
        description="largest density-aware Chamfer gradient; rolls down the gradient",
    )
