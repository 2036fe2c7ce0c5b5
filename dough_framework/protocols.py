"""The typed interfaces of every kind of plugin: what a registered factory returns.

``hookspecs.py`` says when each is built and called; this module says what it is. The
kernel and the built-ins are typed against these protocols and mypy checks them;
``Registry.create`` checks at run time that a factory returned something of its kind
(the structural ``isinstance`` of :func:`typing.runtime_checkable` for the objects, a
callable for the function-like policies).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Protocol, runtime_checkable

import numpy.typing as npt

from dough_framework.types import (
    BoolArray,
    FloatArray,
    Frame,
    IterationRecord,
    Observation,
    Plan,
    RollResult,
    StartChoice,
    Stroke,
    Target,
)

#: The pin-height law handed to shrink policies: dough height at S -> end-effector z.
PressLaw = Callable[[float], float]


@runtime_checkable
class Sensor(Protocol):
    """A source of frames (simulated rig, replay, RealSense)."""

    def capture(self) -> Frame:
        """The next frame; raises ``DoughError`` (or a subclass) when none can be had."""
        ...

    def close(self) -> None:
        """Release the device (called once, also after errors)."""
        ...


@runtime_checkable
class Actuator(Protocol):
    """What executes strokes (simulated arm, WidowX, replay) and keeps the run's clock."""

    def now(self) -> float:
        """Seconds on the actuator's clock (simulated or real, never the wall clock)."""
        ...

    def execute(self, stroke: Stroke) -> RollResult:
        """Run one stroke; ``RollResult.ok`` False when the actuator refused it."""
        ...

    def close(self) -> None:
        """Release the device; must leave a real arm stopped."""
        ...


@runtime_checkable
class Rig(Protocol):
    """A calibration of the overhead camera in the robot base frame."""

    def pixel_to_plate(self, uv: npt.ArrayLike, frame: Frame) -> FloatArray:
        """Base-frame xy ``(N, 2)`` where the pixels ``uv`` ``(N, 2)`` see the plate."""
        ...

    def plate_to_pixel(self, xy: npt.ArrayLike, frame: Frame) -> FloatArray:
        """Pixels ``(N, 2)`` (u, v) that see the plate points ``xy`` ``(N, 2)``."""
        ...

    def cloud_base(self, frame: Frame, pixels: BoolArray | None = None) -> FloatArray:
        """The frame's raw cloud ``(N, 3)`` in the base frame (before filtering),
        restricted to points seen through ``pixels`` (an image-sized mask) if given."""
        ...


class TargetFinder(Protocol):
    """Finds the goal shape in a frame; raises ``PerceptionError`` when there is none."""

    def __call__(self, frame: Frame, rig: Rig, /) -> Target: ...


class StartPolicy(Protocol):
    """Chooses the start point S (and optionally the roll direction); None: no start."""

    def __call__(self, observation: Observation, target: Target, /) -> StartChoice | None: ...


class EndPolicy(Protocol):
    """Chooses E's xy (base frame) for a start point; None: no direction has a gap."""

    def __call__(
        self, observation: Observation, target: Target, start: StartChoice, /
    ) -> tuple[float, float] | None: ...


class ShrinkPolicy(Protocol):
    """A push that replaces this iteration's roll, or None to let the roll happen."""

    def __call__(
        self, observation: Observation, target: Target, press: PressLaw, /
    ) -> Plan | None: ...


@runtime_checkable
class Policy(Protocol):
    """A whole-plan policy: one :class:`Plan` per iteration from what a real rig gives.

    ``history`` holds the records of the previous iterations of the run, oldest first
    (metrics, plan, roll result with the press force), each complete and frozen. A
    policy may keep state across calls; it never sees the simulator.
    """

    def plan(
        self, observation: Observation, target: Target, history: Sequence[IterationRecord]
    ) -> Plan | None:
        """The stroke for this iteration, or None when no plan exists (the run stops)."""
        ...


#: What each registry kind's factory must return: a protocol class (checked with
#: ``isinstance``) or ``callable`` for the function-like policies. Observers implement
#: any subset of the observation hooks, so anything goes.
KIND_PROTOCOLS: dict[str, type | Callable[[object], bool]] = {
    "sensors": Sensor,
    "actuators": Actuator,
    "rigs": Rig,
    "targets": callable,
    "start_points": callable,
    "end_points": callable,
    "shrink": callable,
    "policies": Policy,
}
