"""A whole-plan policy for dough_framework: roll outward from the highest point, turning
the direction by a fixed angle after every roll (``dough run policy=turning``).

The pattern of a policy plugin: a params dataclass, a factory ``(params, ctx)`` that
returns an object with ``plan(observation, target, history) -> Plan | None``, and the
registration hook. The policy keeps no state of its own: the number of rolls so far
comes from ``history``, the records of the earlier iterations.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from dough_framework import hookimpl
from dough_framework.context import RunContext
from dough_framework.geometry import ray_polygon_distance
from dough_framework.registry import Params, Register
from dough_framework.types import IterationRecord, Observation, Plan, Stroke, Target


@dataclass
class TurningParams(Params):
    """``turn_deg``: turn after each roll (the golden angle spreads the rolls evenly);
    ``z_contact``/``gain``: the pin-height law z = z_contact - gain * h_S."""

    turn_deg: float = 137.5
    z_contact: float = 0.06
    gain: float = 0.4


class TurningPolicy:
    """Highest point -> target outline, in a direction that turns every roll."""

    def __init__(self, params: TurningParams) -> None:
        self.params = params

    def plan(
        self, observation: Observation, target: Target, history: Sequence[IterationRecord]
    ) -> Plan | None:
        if len(observation.cloud) == 0:
            return None
        x, y, h = (float(v) for v in observation.cloud[int(np.argmax(observation.cloud[:, 2]))])
        rolls = sum(1 for r in history if r.roll is not None and r.roll.ok)
        angle = math.radians(self.params.turn_deg) * rolls
        direction = (math.cos(angle), math.sin(angle))
        reach = ray_polygon_distance((x, y), direction, target.outline)
        if reach is None or reach <= 0.0:
            return None
        ex, ey = x + reach * direction[0], y + reach * direction[1]
        z = self.params.z_contact - self.params.gain * h
        stroke = Stroke(kind="roll", start=(x, y, z), end=(ex, ey, z), yaw=angle)
        return Plan(start=(x, y, h), end=(ex, ey, h), stroke=stroke)


def make_turning(params: TurningParams, ctx: RunContext) -> TurningPolicy:
    """Roll outward from the highest point, turning by turn_deg after every roll."""
    return TurningPolicy(params)


@hookimpl
def dough_register_policies(register: Register) -> None:
    register("turning", make_turning, config=TurningParams)
