"""Candidate strokes of one iteration: rolls from several starts, directions, lengths
and pin heights, and the pushes the shrink policies propose.

Starts: the highest point of the estimated field (smoothed over ``smooth_m``), its
four neighbours ``neighbour_m`` away, and the highest other crests (local maxima
``crest_m`` apart, at least half the top's height). Directions from each start: the
``n_directions`` rays (of ``n_rays``) with the largest gap to the target, at least
``separation_deg`` apart (as the end-point policies measure it: the dough's last
crossing P to the target's exit Q). Lengths: to Q, to P and half-way. Pin heights: the
paper's law ``z = z_contact - gain h_S`` and ``n_heights`` steps down to ``band_m``
lower. Every roll is a :class:`~dough_framework.types.Plan` with S at the estimated
height, as the heuristic logs it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from dough_framework.geometry import ray_polygon_distances, unit_directions
from dough_framework.planning import PressParams
from dough_framework.sim.heightfield import HeightField
from dough_framework.types import FloatArray, Plan, Stroke


@dataclass(frozen=True)
class CandidateParams:
    """How many of each kind of candidate (see the module docstring)."""

    n_rays: int = 72
    n_directions: int = 3
    separation_deg: float = 30.0
    n_crests: int = 3
    neighbour_m: float = 0.008
    crest_m: float = 0.012
    smooth_m: float = 0.002
    n_heights: int = 3
    band_m: float = 0.005
    fractions: tuple[float, ...] = (1.0, 0.5, 0.0)  # of the way from P to Q


def start_points(field: HeightField, p: CandidateParams) -> list[tuple[float, float, float]]:
    """The highest point, its neighbours and the other crests (x, y, estimated h)."""
    smooth = ndimage.gaussian_filter(field.h, p.smooth_m / field.cell)
    top = float(smooth.max())
    if top <= 0.0:
        return []
    xx, yy = field.xy()

    def at(i: int, j: int) -> tuple[float, float, float]:
        return float(xx[i, j]), float(yy[i, j]), float(field.h[i, j])

    i0, j0 = np.unravel_index(int(np.argmax(smooth)), smooth.shape)
    points = [at(int(i0), int(j0))]
    step = int(round(p.neighbour_m / field.cell))
    ny, nx = field.shape
    for di, dj in ((step, 0), (-step, 0), (0, step), (0, -step)):
        i, j = int(i0) + di, int(j0) + dj
        if 0 <= i < ny and 0 <= j < nx and field.h[i, j] > 0.0:
            points.append(at(i, j))
    size = 2 * int(round(p.crest_m / field.cell)) + 1
    crest = (smooth == ndimage.maximum_filter(smooth, size=size)) & (smooth >= 0.5 * top)
    ci, cj = np.nonzero(crest)
    order = np.argsort(-smooth[ci, cj], kind="stable")
    kept = 0
    for k in order:
        x, y = float(xx[ci[k], cj[k]]), float(yy[ci[k], cj[k]])
        if kept == p.n_crests:
            break
        if all(math.hypot(x - q[0], y - q[1]) >= p.crest_m for q in points):
            points.append(at(int(ci[k]), int(cj[k])))
            kept += 1
    return points


def gap_rays(
    s: FloatArray, directions: FloatArray, dough: FloatArray, target: FloatArray, p: CandidateParams
) -> list[tuple[FloatArray, float, float]]:
    """(direction, |SP|, |SQ|) of the largest positive gaps, ``separation_deg`` apart."""
    to_dough = ray_polygon_distances(s, directions, dough, "last")
    to_target = ray_polygon_distances(s, directions, target, "exit")
    gap = to_target - to_dough
    valid = np.isfinite(gap) & (gap > 0.0)
    chosen: list[int] = []
    cos_sep = math.cos(math.radians(p.separation_deg))
    for i in np.argsort(-np.where(valid, gap, -np.inf), kind="stable"):
        if not valid[i] or len(chosen) == p.n_directions:
            break
        if all(float(directions[i] @ directions[c]) < cos_sep for c in chosen):
            chosen.append(int(i))
    return [(directions[i], float(to_dough[i]), float(to_target[i])) for i in chosen]


def rolls(
    field: HeightField,
    dough: FloatArray,
    target: FloatArray,
    press: PressParams,
    p: CandidateParams,
) -> list[Plan]:
    """Every roll candidate (starts x directions x lengths x pin heights)."""
    if len(dough) < 3:
        return []
    directions = unit_directions(p.n_rays)
    offsets = np.linspace(0.0, p.band_m, p.n_heights) if p.n_heights > 1 else np.zeros(1)
    out = []
    for sx, sy, sz in start_points(field, p):
        s = np.array([sx, sy])
        for d, to_p, to_q in gap_rays(s, directions, dough, target, p):
            for f in p.fractions:
                e = s + (to_p + f * (to_q - to_p)) * d
                if not math.hypot(*(e - s)) > 0.0:
                    continue
                for dz in offsets:
                    z = press.z_for(sz) - float(dz)
                    stroke = Stroke(
                        "roll", (sx, sy, z), (float(e[0]), float(e[1]), z), math.atan2(d[1], d[0])
                    )
                    out.append(Plan((sx, sy, sz), (float(e[0]), float(e[1]), sz), stroke))
    return out


PushSource = Callable[[], Plan | None]


def pushes(sources: list[PushSource]) -> list[Plan]:
    """The pushes the shrink policies propose now (those that fire)."""
    return [plan for plan in (source() for source in sources) if plan is not None]
