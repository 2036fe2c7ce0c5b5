"""Built-in target shapes: ``circle`` (the paper's printed circle), ``ellipse`` and
``mask`` (any shape drawn in an image file). Each factory returns a callable
``(frame, rig) -> Target``."""

from __future__ import annotations

from dough_framework import hookimpl
from dough_framework.context import RunContext
from dough_framework.perception.params import PerceptionParams
from dough_framework.perception.targets import (
    CircleTargetParams,
    EllipseTargetParams,
    MaskTargetParams,
    design_outline,
    find_circle,
    find_ellipse,
    find_mask,
)
from dough_framework.protocols import TargetFinder
from dough_framework.registry import Register


def _perception(ctx: RunContext) -> PerceptionParams:
    return ctx.run.perception


def make_circle(params: CircleTargetParams, ctx: RunContext) -> TargetFinder:
    """Printed circle: HoughCircles (largest) or the designed circle."""
    design_outline(params)  # validates the design before the run starts
    pp = _perception(ctx)
    return lambda frame, rig: find_circle(frame, rig, params, pp)


def make_ellipse(params: EllipseTargetParams, ctx: RunContext) -> TargetFinder:
    """Printed ellipse: fitEllipse on the printed outline, or the designed ellipse."""
    design_outline(params)
    pp = _perception(ctx)
    return lambda frame, rig: find_ellipse(frame, rig, params, pp)


def make_mask(params: MaskTargetParams, ctx: RunContext) -> TargetFinder:
    """A shape from a mask image, placed on the plate by config."""
    outline = design_outline(params)
    return lambda frame, rig: find_mask(frame, rig, outline, params)


@hookimpl
def dough_register_targets(register: Register) -> None:
    register("circle", make_circle, config=CircleTargetParams)
    register("ellipse", make_ellipse, config=EllipseTargetParams)
    register("mask", make_mask, config=MaskTargetParams)
