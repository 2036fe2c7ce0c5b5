"""Shrink ``gated``: push only when the model predicts the push gains more IoU than
the roll the policy would make instead (the paper's proposed gate), and optionally
only once the IoU reached ``after_iou`` ("towards the end of the run").

The push is the ``push`` shrink policy's (``side`` by default; it fires only when
dough lies more than its tolerance outside the target). The competing roll is the one
the run's own ``start_point`` and ``end_point`` policies and pin-height law give
(:class:`~dough_framework.planning.Planner` without a shrink). Both are rolled on a
copy of the height field estimated from the observation with the look-ahead model
(:mod:`dough_framework.lookahead`, the run's configured material); the push wins when
its predicted IoU exceeds the roll's by more than ``margin``. When the policies plan no
roll (the run would stop), the push must predict more than the IoU the field has now.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from dough_framework import hookimpl
from dough_framework.context import RunContext
from dough_framework.errors import ConfigError
from dough_framework.perception import metrics
from dough_framework.perception.params import PerceptionParams
from dough_framework.planning import Planner, PressParams
from dough_framework.registry import Params, Register
from dough_framework.types import Observation, Plan, Target

ShrinkPolicy = Callable[[Observation, Target, Callable[[float], float]], Plan | None]


@dataclass
class GatedShrinkParams(Params):
    """``push``: the shrink policy whose push is gated; ``after_iou``: no push below
    this metric IoU; ``margin``: the push must predict this much more IoU than the
    roll; ``material``: the model's preset ("" = the run's); ``grid_cell_m``: the
    model's grid."""

    name: str = "gated"
    push: str = "side"
    after_iou: float = 0.0
    margin: float = 0.0
    material: str = ""
    grid_cell_m: float = 0.002


def make_gated(params: GatedShrinkParams, ctx: RunContext) -> ShrinkPolicy:
    """The gate around the ``push`` policy (see the module docstring)."""
    # the model runs the sim's physics (numba, scipy): imported when a gate is made
    from dough_framework.lookahead.estimate import (
        EstimateParams,
        GridSpec,
        estimate_field,
        outline_mask,
    )
    from dough_framework.lookahead.model import grid_iou, model_for_run

    if params.push == "gated":
        raise ConfigError("shrink gated: push must name another shrink policy, e.g. side")
    if not 0.0 <= params.after_iou <= 1.0:
        raise ConfigError(f"shrink gated: after_iou must be in [0, 1], got {params.after_iou}")
    push = ctx.create("shrink", {"name": params.push})
    roll = Planner(
        start=ctx.create("start_points", ctx.section("start_point")),
        end=ctx.create("end_points", ctx.section("end_point")),
        shrink=lambda obs, target, press: None,
        press=PressParams(**ctx.section("press")),
    )
    model = model_for_run(ctx, params.material)
    perception = PerceptionParams(**ctx.section("perception"))
    estimate = EstimateParams(voxel_m=perception.voxel_size_m)

    def gated(obs: Observation, target: Target, press: Callable[[float], float]) -> Plan | None:
        pushed = push(obs, target, press)
        if pushed is None:
            return None
        if params.after_iou > 0.0:
            iou = metrics.iou_outlines(
                obs.outline,
                target.outline,
                target.center,
                perception.iou_cell_m,
                perception.iou_half_size_m,
            )
            if iou < params.after_iou:
                return None
        rolled = roll.plan(obs, target)
        centre = (float(target.center[0]), float(target.center[1]))
        field = estimate_field(obs, GridSpec(centre, params.grid_cell_m), estimate).field
        mask = outline_mask(target.outline, field)
        # the alternative to the push: the roll, or, when there is none, stopping here
        if rolled is None:
            instead = grid_iou(field, mask)
        else:
            instead = model.predict(field, rolled.stroke, mask).iou
        if model.predict(field, pushed.stroke, mask).iou <= instead + params.margin:
            return None
        return pushed

    return gated


@hookimpl
def dough_register_shrink(register: Register) -> None:
    register(
        "gated",
        make_gated,
        config=GatedShrinkParams,
        description="push only when the model predicts it beats the roll",
    )
