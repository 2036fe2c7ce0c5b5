"""One plan per iteration from the selected shrink, start-point and end-point policies."""

from __future__ import annotations

import math
from dataclasses import dataclass

from dough_framework.protocols import EndPolicy, ShrinkPolicy, StartPolicy
from dough_framework.types import Observation, Plan, Stroke, Target
from dough_framework.validation import bounded, check_params


@dataclass
class PressParams:
    """The pin-height law: commanded end-effector z = ``z_contact - gain * h_S``.

    The original rig used ``z_contact = 0.06`` (end-effector z with the pin on the
    plate) and ``gain = 0.4``: it commanded the pin below the dough surface and the press
    force came from the servos' compliance.
    """

    z_contact: float = 0.06
    gain: float = bounded(0.4, ge=0.0)

    def __post_init__(self) -> None:
        check_params(self, "press.")

    def z_for(self, height_at_s: float) -> float:
        """Commanded end-effector z for a dough height (m) at the start point."""
        return self.z_contact - self.gain * height_at_s


class Planner:
    """Shrink first (when the policy fires), else roll from S to E."""

    def __init__(
        self, start: StartPolicy, end: EndPolicy, shrink: ShrinkPolicy, press: PressParams
    ) -> None:
        self.start = start
        self.end = end
        self.shrink = shrink
        self.press = press

    def plan(self, obs: Observation, target: Target) -> Plan | None:
        """The stroke for this observation, or None when no plan exists."""
        shrink = self.shrink(obs, target, self.press.z_for)
        if shrink is not None:
            return shrink
        choice = self.start(obs, target)
        if choice is None:
            return None
        end_xy = self.end(obs, target, choice)
        if end_xy is None:
            return None
        sx, sy, sz = choice.point
        ex, ey = end_xy
        z_ee = self.press.z_for(sz)
        stroke = Stroke(
            kind="roll",
            start=(sx, sy, z_ee),
            end=(ex, ey, z_ee),
            yaw=math.atan2(ey - sy, ex - sx),
        )
        return Plan(start=(sx, sy, sz), end=(ex, ey, sz), stroke=stroke)
