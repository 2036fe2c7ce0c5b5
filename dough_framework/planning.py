"""One plan per iteration from the selected shrink, start-point and end-point policies."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from dough_framework.errors import PluginError
from dough_framework.protocols import EndPolicy, ShrinkPolicy, StartPolicy
from dough_framework.types import Observation, Plan, StartChoice, Stroke, Target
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


def _expect(value: Any, kind: type, who: str) -> Any:
    """``value`` when it is None or a ``kind``; else a PluginError naming ``who``."""
    if value is None or isinstance(value, kind):
        return value
    raise PluginError(
        f"{who} returned {type(value).__name__} {repr(value)[:60]}; expected "
        f"{kind.__name__} or None"
    )


def _xy(value: Any, who: str) -> tuple[float, float] | None:
    """An end point: None or two finite numbers (x, y); else a PluginError naming ``who``."""
    if value is None:
        return None
    try:
        x, y = (float(v) for v in value)
    except (TypeError, ValueError):
        x = y = math.nan
    if not (math.isfinite(x) and math.isfinite(y)):
        raise PluginError(
            f"{who} returned {type(value).__name__} {repr(value)[:60]}; expected (x, y), "
            "two finite numbers (m), or None"
        )
    return x, y


class Planner:
    """Shrink first (when the policy fires), else roll from S to E. ``names`` (config
    section -> plugin name) name a policy that returns the wrong type."""

    def __init__(
        self,
        start: StartPolicy,
        end: EndPolicy,
        shrink: ShrinkPolicy,
        press: PressParams,
        names: Mapping[str, str] | None = None,
    ) -> None:
        self.start = start
        self.end = end
        self.shrink = shrink
        self.press = press
        names = names or {}
        self._who = {
            k: f"{k} {names.get(k, '?')!r}" for k in ("start_point", "end_point", "shrink")
        }

    def plan(self, obs: Observation, target: Target) -> Plan | None:
        """The stroke for this observation, or None when no plan exists."""
        who = self._who
        shrink = _expect(self.shrink(obs, target, self.press.z_for), Plan, who["shrink"])
        if shrink is not None:
            return shrink
        choice = _expect(self.start(obs, target), StartChoice, who["start_point"])
        if choice is None:
            return None
        end_xy = _xy(self.end(obs, target, choice), who["end_point"])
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
