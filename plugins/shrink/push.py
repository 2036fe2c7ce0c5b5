"""Shrink actions: push dough that lies outside the target back toward its centre.

When some dough outline vertex lies more than ``tolerance_m`` outside the target
outline, the farthest such vertex F is pushed toward the target centre C, on the plate
(end-effector z = ``press(0.0)``): the pin's pushing surface goes from F to the point
``end_inset_m`` inside the target outline on the line F -> C, so the pin centre runs
the same way ``pin_offset_m`` behind it (Forward-Shrink: the cylinder's leading side;
Side-Shrink: its end face). The plan's policy points are F and that end point at
z = 0.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from dough_framework import hookimpl
from dough_framework.context import RunContext
from dough_framework.geometry import ray_polygon_distance, signed_distance
from dough_framework.protocols import ShrinkPolicy
from dough_framework.registry import Params, Register
from dough_framework.types import ActionKind, Observation, Plan, Stroke, Target
from dough_framework.validation import bounded


@dataclass
class ShrinkParams(Params):
    """``tolerance_m``: how far (m) outside the target the dough may reach before a
    shrink fires (original: 4 px, about 4 mm, the printed outline's width);
    ``end_inset_m``: the push ends this far inside the outline (original: 4 px);
    ``pin_offset_m``: the pin centre runs this far behind the pushing surface
    (Forward-Shrink: 10 mm; Side-Shrink: 29.5 mm, the end face 1 mm ahead of F)."""

    name: str = "forward"
    tolerance_m: float = bounded(0.004, ge=0.0)
    end_inset_m: float = bounded(0.004, ge=0.0)
    pin_offset_m: float = bounded(0.010, ge=0.0)


@dataclass
class SideShrinkParams(ShrinkParams):
    name: str = "side"
    pin_offset_m: float = bounded(0.0295, ge=0.0)


@dataclass
class DisabledShrinkParams(Params):
    name: str = "disabled"


def make_disabled(params: DisabledShrinkParams, ctx: RunContext) -> ShrinkPolicy:
    """Shrink-Disabled: never shrink."""

    def never(obs: Observation, target: Target, press: Callable[[float], float]) -> None:
        return None

    return never


def make_push(
    kind: ActionKind, pin_along_motion: bool
) -> Callable[[ShrinkParams, RunContext], ShrinkPolicy]:
    """A factory for one shrink variant (the stroke kind and the pin orientation)."""

    def factory(params: ShrinkParams, ctx: RunContext) -> ShrinkPolicy:
        def shrink(
            obs: Observation, target: Target, press: Callable[[float], float]
        ) -> Plan | None:
            if len(obs.outline) < 3:
                return None
            outside = signed_distance(obs.outline, target.outline)
            i = int(np.argmax(outside))
            if not outside[i] > params.tolerance_m:
                return None
            f = np.asarray(obs.outline[i], dtype=np.float64)
            to_center = np.asarray(target.center[:2], dtype=np.float64) - f
            length = float(np.hypot(*to_center))
            if length == 0.0:
                return None
            u = to_center / length
            enter = ray_polygon_distance(f, u, target.outline, "first")
            if enter is None:
                return None  # the centre is not behind the outline seen from F
            # the pin's pushing surface travels from F to the end point; the end
            # effector (the pin centre) follows it ``pin_offset_m`` behind
            e = f + (enter + params.end_inset_m) * u
            back = params.pin_offset_m * u
            z = press(0.0)
            stroke = Stroke(
                kind=kind,
                start=(float(f[0] - back[0]), float(f[1] - back[1]), z),
                end=(float(e[0] - back[0]), float(e[1] - back[1]), z),
                yaw=math.atan2(float(u[1]), float(u[0])),
                pin_along_motion=pin_along_motion,
            )
            return Plan(
                start=(float(f[0]), float(f[1]), 0.0),
                end=(float(e[0]), float(e[1]), 0.0),
                stroke=stroke,
            )

        return shrink

    return factory


@hookimpl
def dough_register_shrink(register: Register) -> None:
    register("disabled", make_disabled, config=DisabledShrinkParams, description="never shrink")
    register(
        "forward",
        make_push("shrink_forward", pin_along_motion=False),
        config=ShrinkParams,
        description="push outside dough back with the pin across the motion",
    )
    register(
        "side",
        make_push("shrink_side", pin_along_motion=True),
        config=SideShrinkParams,
        description="push outside dough back with the pin's end face",
    )
