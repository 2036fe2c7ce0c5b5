"""Checking and executing a stroke on any backend: every waypoint's IK and speed is
checked before anything moves, then the joints are streamed at a fixed period so a stop
takes effect within one period.

Standard library only (Python 3.8+).
"""

from __future__ import annotations

import math
import threading
from collections.abc import Sequence
from typing import Any, List, Protocol

Joints = List[float]


class Backend(Protocol):
    """What the bridge needs from an arm (real or simulated).

    ``clock`` is ``"monotonic"`` (real time) or ``"simulated"``; ``now()`` reads it.
    ``ik`` returns joints or None and a reason; ``command`` sends one set-point to be
    reached in ``dt`` seconds (False when the driver refuses it); ``wait`` lets ``dt``
    seconds of arm time pass and returns True when ``stop`` was set meanwhile; ``hold``
    stops the arm where it is; ``finish`` is called after a stroke (completed or not) and
    returns extra result fields.
    """

    name: str
    robot: str
    clock: str

    def now(self) -> float: ...
    def joints(self) -> Joints: ...
    def velocity_limits(self) -> Joints: ...
    def ik(self, pose: list[float], seed: Joints) -> tuple[Joints | None, str]: ...
    def command(self, joints: Joints, dt: float) -> bool: ...
    def wait(self, dt: float, stop: threading.Event) -> bool: ...
    def hold(self) -> None: ...
    def finish(self, request: dict[str, Any], completed: bool) -> dict[str, Any]: ...
    def close(self) -> None: ...


class Box:
    """An axis-aligned box in the base frame (metres)."""

    def __init__(self, lo: Sequence[float], hi: Sequence[float]) -> None:
        if len(lo) != 3 or len(hi) != 3 or any(a >= b for a, b in zip(lo, hi)):
            raise ValueError("a box needs x, y, z minima below their maxima")
        self.lo = [float(v) for v in lo]
        self.hi = [float(v) for v in hi]

    def outside(self, xyz: Sequence[float]) -> str:
        """Why ``xyz`` is outside ('' when inside)."""
        for axis, value, lo, hi in zip("xyz", xyz, self.lo, self.hi):
            if not lo <= value <= hi:
                return f"{axis} = {value:.4f} m is outside the bridge's box [{lo:.3f}, {hi:.3f}] m"
        return ""

    def as_list(self) -> list[float]:
        return [self.lo[0], self.hi[0], self.lo[1], self.hi[1], self.lo[2], self.hi[2]]


#: The bridge's own box: in front of the arm, above the plate (overridable).
DEFAULT_BOX = Box((0.05, -0.30, 0.03), (0.45, 0.30, 0.40))


def position(pose: Sequence[float]) -> list[float]:
    """The translation of a row-major 4x4 pose."""
    return [pose[3], pose[7], pose[11]]


def solve(
    backend: Backend, waypoints: list[dict[str, Any]], box: Box
) -> tuple[bool, list[dict[str, Any]], list[tuple[Joints, float]]]:
    """IK, box and speed check of every waypoint, chained from the current joints.

    Returns (all ok, one result per waypoint, the joint plan). Every waypoint is
    reported, also after a failure (later ones are seeded from the last good solution).
    """
    seed = backend.joints()
    limits = backend.velocity_limits()
    results: list[dict[str, Any]] = []
    plan: list[tuple[Joints, float]] = []
    ok = True
    for waypoint in waypoints:
        pose, duration = waypoint["pose"], float(waypoint["duration_s"])
        result: dict[str, Any] = {"label": waypoint["label"], "xyz": position(pose)}
        reason = box.outside(position(pose))
        joints: Joints | None = None
        if not reason:
            joints, reason = backend.ik(pose, seed)
        if joints is not None:
            reason = _too_fast(seed, joints, duration, limits)
        if joints is None or reason:
            ok = False
            result.update(ok=False, joints=None, reason=reason or "no IK solution")
        else:
            result.update(ok=True, joints=joints, reason="")
            plan.append((joints, duration))
            seed = joints
        results.append(result)
    return ok, results, plan


def _too_fast(start: Joints, end: Joints, duration: float, limits: Joints) -> str:
    for k, (a, b) in enumerate(zip(start, end)):
        needed = abs(b - a) / limits[k]
        if needed > duration * (1.0 + 1e-6):
            return f"joint {k} needs {needed:.2f} s at its velocity limit, planned {duration:.2f} s"
    return ""


def run(
    backend: Backend, plan: list[tuple[Joints, float]], stop: threading.Event, period_s: float
) -> str:
    """Stream the plan (linear in joints between waypoints, one set-point per period).

    Returns '' when it completed, else why it stopped; the arm is held on any stop.
    """
    previous = backend.joints()
    for joints, duration in plan:
        steps = max(1, int(math.ceil(duration / period_s - 1e-9)))
        dt = duration / steps
        for k in range(1, steps + 1):
            if stop.is_set():
                backend.hold()
                return "stopped"
            f = k / steps
            target = [a + f * (b - a) for a, b in zip(previous, joints)]
            if not backend.command(target, dt):
                backend.hold()
                return "the arm driver refused a set-point"
            if backend.wait(dt, stop):
                backend.hold()
                return "stopped"
        previous = joints
    return ""
