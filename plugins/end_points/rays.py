"""End points by evenly spaced rays: roll where the gap to the target is largest.

From S, ``n_rays`` evenly spaced directions (angle 2 pi k / n from +x) are cast. Along
each ray, P is the farthest crossing of the dough outline (where the dough finally
ends) and Q the first crossing that leaves the target outline; the gap is |SQ| - |SP|.
Rays without both crossings, or with gap <= 0 (the dough already reaches or passes the
target there), are ignored. The largest gap wins; gaps within 1e-9 m of it tie and the
lowest ray index wins. When the start policy fixed a direction (``StartChoice.direction``)
only that ray is examined, with the same rule. ``target`` returns Q, ``current`` P.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from dough_framework import hookimpl
from dough_framework.context import RunContext
from dough_framework.geometry import ray_polygon_distances, unit_directions
from dough_framework.protocols import EndPolicy
from dough_framework.registry import Params, Register
from dough_framework.types import FloatArray, Observation, StartChoice, Target
from dough_framework.validation import bounded

TIE_M = 1e-9


@dataclass
class RaysParams(Params):
    """``n_rays``: candidate directions, evenly spaced over 360 degrees."""

    name: str = ""
    n_rays: int = bounded(72, ge=1, le=3600)


@dataclass
class TargetRaysParams(RaysParams):
    name: str = "target"


@dataclass
class CurrentRaysParams(RaysParams):
    name: str = "current"


def largest_gap(
    start_xy: FloatArray, directions: FloatArray, dough: FloatArray, target: FloatArray
) -> tuple[int, float, float] | None:
    """(ray index, |SP|, |SQ|) of the ray with the largest positive gap, None if none."""
    to_dough = ray_polygon_distances(start_xy, directions, dough, "last")
    to_target = ray_polygon_distances(start_xy, directions, target, "exit")
    gap = to_target - to_dough
    valid = np.isfinite(gap) & (gap > 0.0)
    if not valid.any():
        return None
    best = float(gap[valid].max())
    i = int(np.flatnonzero(valid & (gap >= best - TIE_M))[0])
    return i, float(to_dough[i]), float(to_target[i])


def make_rays(on_target: bool) -> Callable[[RaysParams, RunContext], EndPolicy]:
    """A factory for the ``target`` (E on the target outline) or ``current`` variant."""

    def factory(params: RaysParams, ctx: RunContext) -> EndPolicy:
        candidates = unit_directions(params.n_rays)

        def end(obs: Observation, target: Target, start: StartChoice) -> tuple[float, float] | None:
            if len(obs.outline) < 3:
                return None
            s = np.asarray(start.point[:2], dtype=np.float64)
            hit = None
            if start.direction is not None:  # the start policy's own direction first (DCD)
                directions = np.asarray([start.direction], dtype=np.float64)
                hit = largest_gap(s, directions, obs.outline, target.outline)
            if hit is None:  # no gap that way (or none given): the largest gap of all rays
                directions = candidates
                hit = largest_gap(s, directions, obs.outline, target.outline)
            if hit is None:
                return None
            i, to_dough, to_target = hit
            d = directions[i] / np.linalg.norm(directions[i])
            e = s + (to_target if on_target else to_dough) * d
            return float(e[0]), float(e[1])

        return end

    return factory


@hookimpl
def dough_register_end_points(register: Register) -> None:
    register(
        "target",
        make_rays(on_target=True),
        config=TargetRaysParams,
        description="roll along the largest gap up to the target outline",
    )
    register(
        "current",
        make_rays(on_target=False),
        config=CurrentRaysParams,
        description="roll along the largest gap up to the current dough outline",
    )
