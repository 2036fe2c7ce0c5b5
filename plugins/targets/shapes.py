"""Built-in target shapes: ``circle`` (the paper's printed circle), ``ellipse`` and
``mask`` (any shape drawn in an image file). Each factory returns a callable
``(frame, rig) -> Target``."""

from __future__ import annotations

from collections.abc import Callable

from dough_framework import hookimpl
from dough_framework.context import RunContext
from dough_framework.perception.params import PerceptionParams
from dough_framework.perception.rig import Rig
from dough_framework.perception.targets import (
    CircleTargetParams,
    EllipseTargetParams,
    MaskTargetParams,
    design_outline,
    find_circle,
    find_ellipse,
    find_mask,
)
from dough_framework.registry import Register
from dough_framework.types import Frame, Target

FindTarget = Callable[[Frame, Rig], Target]


def _perception(ctx: RunContext) -> PerceptionParams:
    return PerceptionParams(**ctx.section("perception"))


def make_circle(params: CircleTargetParams, ctx: RunContext) -> FindTarget:
    """Printed circle: HoughCircles (largest) or the designed circle."""
    design_outline(params)  # validates the design before the run starts
    pp = _perception(ctx)
    return lambda frame, rig: find_circle(frame, rig, params, pp)


def make_ellipse(params: EllipseTargetParams, ctx: RunContext) -> FindTarget:
    """Printed ellipse: fitEllipse on the printed outline, or the designed ellipse."""
    design_outline(params)
    pp = _perception(ctx)
    return lambda frame, rig: find_ellipse(frame, rig, params, pp)


def make_mask(params: MaskTargetParams, ctx: RunContext) -> FindTarget:
    """A shape from a mask image, placed on the plate by config."""
    outline = design_outline(params)
    return lambda frame, rig: find_mask(frame, rig, outline, params)


@hookimpl
def dough_register_targets(register: Register) -> None:
    register("circle", make_circle, config=CircleTargetParams)
    register("ellipse", make_ellipse, config=EllipseTargetParams)
    register("mask", make_mask, config=MaskTargetParams)
