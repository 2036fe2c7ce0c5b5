"""Online refit of the model's flow stress on the rolls seen so far.

The flow stress is searched on a fixed log grid of scales of the preset's value. After
each roll the stroke is replayed on the field estimated before it, once per scale, and
the squared difference to the field estimated after it (over the stroke's box,
``noise_m`` per ``voxel_cells`` cells, the estimate's independent samples) is added to
that scale's cost; a tactile press force adds ``((F_pred - F_read) / force_noise_n)^2``
(the first press alone fixes a first value). The estimate is the parabola vertex
through the cheapest scale and its neighbours (in log scale), so it is continuous.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dough_framework.lookahead.model import DoughModel
from dough_framework.sim.heightfield import HeightField
from dough_framework.types import FloatArray, Stroke


@dataclass(frozen=True)
class AdaptParams:
    """The scale grid (``lo``..``hi``, ``n`` log-spaced values) and the noise levels."""

    lo: float = 0.4
    hi: float = 2.5
    n: int = 9
    noise_m: float = 0.0015
    voxel_cells: float = 16.0
    force_noise_n: float = 1.0
    margin_m: float = 0.035


class FlowStressFit:
    """The running cost of every scale and the current estimate."""

    def __init__(self, params: AdaptParams | None = None) -> None:
        self.params = p = params or AdaptParams()
        self.scales: FloatArray = np.geomspace(p.lo, p.hi, p.n)
        self.cost: FloatArray = np.zeros(p.n)
        self.rolls = 0

    def observe(
        self,
        model: DoughModel,
        before: HeightField,
        stroke: Stroke,
        after: HeightField,
        force_n: float | None,
    ) -> None:
        """Add one roll's evidence: ``before`` -> ``after`` (estimates) under ``stroke``."""
        p = self.params
        box = _box(before, stroke, p.margin_m)
        keep = model.scale
        try:
            for k, scale in enumerate(self.scales):
                model.scale = float(scale)
                predicted, report = model.roll(before, stroke)
                diff = (predicted.h[box] - after.h[box]).ravel()
                self.cost[k] += float(diff @ diff) / (p.noise_m**2 * p.voxel_cells)
                if force_n is not None and math.isfinite(force_n):
                    self.cost[k] += ((report.press_force_n - force_n) / p.force_noise_n) ** 2
        finally:
            model.scale = keep
        self.rolls += 1

    def estimate(self) -> float:
        """The best scale so far (1.0 before any evidence)."""
        if self.rolls == 0:
            return 1.0
        k = int(np.argmin(self.cost))
        logs = np.log(self.scales)
        if 0 < k < len(self.scales) - 1:
            c0, c1, c2 = self.cost[k - 1 : k + 2]
            curv = c0 - 2 * c1 + c2
            if curv > 0:
                shift = 0.5 * (c0 - c2) / curv
                return float(np.exp(logs[k] + shift * (logs[k + 1] - logs[k])))
        return float(self.scales[k])


def _box(field: HeightField, stroke: Stroke, margin_m: float) -> tuple[slice, slice]:
    """Cells of ``field`` within ``margin_m`` of the stroke's bounding box."""
    xs = (stroke.start[0], stroke.end[0])
    ys = (stroke.start[1], stroke.end[1])
    ny, nx = field.shape
    c0 = max(int((min(xs) - margin_m - field.origin[0]) / field.cell), 0)
    c1 = min(int((max(xs) + margin_m - field.origin[0]) / field.cell) + 1, nx)
    r0 = max(int((min(ys) - margin_m - field.origin[1]) / field.cell), 0)
    r1 = min(int((max(ys) + margin_m - field.origin[1]) / field.cell) + 1, ny)
    return slice(r0, r1), slice(c0, c1)
