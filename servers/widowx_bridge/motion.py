"""Checking and executing a stroke on any backend: every waypoint's IK and speed and
every streamed set-point's position are checked before anything moves, then the joints
are streamed at a fixed period so a stop takes effect within one period.

Standard library only (Python 3.8+).
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable, Iterator, Sequence
from typing import Any, List, Protocol, Tuple

Joints = List[float]
#: The rotation (3x3, row-major) and translation of a rigid transform.
Rigid = Tuple[Tuple[float, ...], Tuple[float, float, float]]

#: The most set-points one stroke may stream (bounds the check before motion).
MAX_SETPOINTS = 12000
#: Length of the text of one failure in a reply (keeps the reply under MAX_BODY).
MAX_REASON = 160


class Backend(Protocol):
    """What the bridge needs from an arm (real or simulated).

    ``clock`` is ``"monotonic"`` (real time) or ``"simulated"``; ``now()`` reads it.
    ``ik`` returns joints or None and a reason; ``fk`` the ``ee_gripper`` position in
    ``base_link`` for joints; ``command`` sends one set-point to be reached in ``dt``
    seconds (False when the driver refuses it); ``wait`` lets ``dt`` seconds of arm time
    pass and returns True when ``stop`` was set meanwhile; ``hold`` stops the arm where
    it is; ``finish`` is called after a stroke (completed or not) and returns extra
    result fields.
    """

    name: str
    robot: str
    clock: str

    def now(self) -> float: ...
    def joints(self) -> Joints: ...
    def velocity_limits(self) -> Joints: ...
    def ik(self, pose: list[float], seed: Joints) -> tuple[Joints | None, str]: ...
    def fk(self, joints: Joints) -> list[float]: ...
    def command(self, joints: Joints, dt: float) -> bool: ...
    def wait(self, dt: float, stop: threading.Event) -> bool: ...
    def hold(self) -> None: ...
    def finish(self, request: dict[str, Any], completed: bool) -> dict[str, Any]: ...
    def close(self) -> None: ...


class Box:
    """An axis-aligned box in the base frame (metres)."""

    def __init__(self, lo: Sequence[float], hi: Sequence[float]) -> None:
        if len(lo) != 3 or len(hi) != 3 or not all(map(math.isfinite, [*lo, *hi])):
            raise ValueError("a box needs 3 finite minima and 3 finite maxima in metres")
        if any(a >= b for a, b in zip(lo, hi)):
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


# ---------------------------------------------------------------------------- kinematics
def _compose(a: Rigid, b: Rigid) -> Rigid:
    (a0, a1, a2, a3, a4, a5, a6, a7, a8), (ax, ay, az) = a
    (b0, b1, b2, b3, b4, b5, b6, b7, b8), (bx, by, bz) = b
    return (
        (
            a0 * b0 + a1 * b3 + a2 * b6,
            a0 * b1 + a1 * b4 + a2 * b7,
            a0 * b2 + a1 * b5 + a2 * b8,
            a3 * b0 + a4 * b3 + a5 * b6,
            a3 * b1 + a4 * b4 + a5 * b7,
            a3 * b2 + a4 * b5 + a5 * b8,
            a6 * b0 + a7 * b3 + a8 * b6,
            a6 * b1 + a7 * b4 + a8 * b7,
            a6 * b2 + a7 * b5 + a8 * b8,
        ),
        (
            a0 * bx + a1 * by + a2 * bz + ax,
            a3 * bx + a4 * by + a5 * bz + ay,
            a6 * bx + a7 * by + a8 * bz + az,
        ),
    )


def _screw_exp(screw: Sequence[float], theta: float) -> Rigid:
    """exp([S] theta) of a revolute (unit w) or prismatic (w = 0) screw axis."""
    wx, wy, wz, vx, vy, vz = screw
    if wx == wy == wz == 0.0:
        return (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0), (vx * theta, vy * theta, vz * theta)
    s, c = math.sin(theta), math.cos(theta)
    k = 1.0 - c
    # Rodrigues: R = I + s [w] + (1 - c) [w]^2, with [w]^2 = w w^T - I for a unit w
    r = (
        1.0 + k * (wx * wx - 1.0),
        -s * wz + k * wx * wy,
        s * wy + k * wx * wz,
        s * wz + k * wx * wy,
        1.0 + k * (wy * wy - 1.0),
        -s * wx + k * wy * wz,
        -s * wy + k * wx * wz,
        s * wx + k * wy * wz,
        1.0 + k * (wz * wz - 1.0),
    )
    # p = (I theta + (1 - c) [w] + (theta - s) [w]^2) v
    t = theta - s
    wv = wx * vx + wy * vy + wz * vz
    cross = (wy * vz - wz * vy, wz * vx - wx * vz, wx * vy - wy * vx)
    p = (
        theta * vx + k * cross[0] + t * (wx * wv - vx),
        theta * vy + k * cross[1] + t * (wy * wv - vy),
        theta * vz + k * cross[2] + t * (wz * wv - vz),
    )
    return r, p


class Chain:
    """Forward kinematics by the product of exponentials in the space frame (the
    Interbotix / modern_robotics description): ``screws`` one (w, v) 6-vector per joint,
    ``home`` the row-major 4x4 end-effector pose at zero joints."""

    def __init__(self, screws: Sequence[Sequence[float]], home: Sequence[Sequence[float]]) -> None:
        if any(len(s) != 6 for s in screws) or len(home) < 3 or any(len(r) != 4 for r in home):
            raise ValueError("a chain needs 6-vector screw axes and a 4x4 home pose")
        self.screws = [tuple(float(v) for v in s) for s in screws]
        self.home: Rigid = (
            tuple(float(home[i][j]) for i in range(3) for j in range(3)),
            (float(home[0][3]), float(home[1][3]), float(home[2][3])),
        )

    def position(self, joints: Sequence[float]) -> list[float]:
        """The end-effector position (metres) for ``joints`` (radians)."""
        if len(joints) != len(self.screws):
            raise ValueError(f"expected {len(self.screws)} joint angles, got {len(joints)}")
        pose: Rigid = ((1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0), (0.0, 0.0, 0.0))
        for screw, theta in zip(self.screws, joints):
            pose = _compose(pose, _screw_exp(screw, theta))
        return list(_compose(pose, self.home)[1])


# ---------------------------------------------------------------------------- plans
class Plan:
    """The joint motion of a stroke: from ``start``, one (joints, duration, label) per
    waypoint, streamed linearly in joint space at ``period_s``.

    :meth:`setpoints` is the one definition of what is streamed: the check before motion
    and the motion itself both iterate it.
    """

    def __init__(self, start: Joints, period_s: float) -> None:
        self.start = list(start)
        self.period_s = period_s
        self.segments: list[tuple[Joints, float, str]] = []

    def steps(self, duration: float) -> int:
        """Set-points streamed for a segment of ``duration`` seconds."""
        return max(1, int(math.ceil(duration / self.period_s - 1e-9)))

    def count(self) -> int:
        """How many set-points the plan streams."""
        return sum(self.steps(duration) for _, duration, _ in self.segments)

    def setpoints(self) -> Iterator[tuple[int, Joints, float]]:
        """(segment index, joints, dt) of every set-point, in streaming order."""
        previous = self.start
        for index, (joints, duration, _) in enumerate(self.segments):
            steps = self.steps(duration)
            dt = duration / steps
            for k in range(1, steps + 1):
                f = k / steps
                yield index, [a + f * (b - a) for a, b in zip(previous, joints)], dt
            previous = joints


def _brief(text: str) -> str:
    return text if len(text) <= MAX_REASON else text[: MAX_REASON - 3] + "..."


def solve(
    backend: Backend, waypoints: list[dict[str, Any]], box: Box, period_s: float
) -> tuple[bool, list[dict[str, Any]], Plan]:
    """IK, box and speed check of every waypoint, chained from the current joints, then
    the box check of every set-point the plan would stream (forward kinematics).

    Returns (all ok, one result per waypoint, the plan). Every waypoint is reported,
    also after a failure (later ones are seeded from the last good solution); a path
    that leaves the box fails the waypoint it leads to.
    """
    seed = backend.joints()
    limits = backend.velocity_limits()
    results: list[dict[str, Any]] = []
    plan = Plan(seed, period_s)
    ok = True
    for waypoint in waypoints:
        pose, duration = waypoint["pose"], float(waypoint["duration_s"])
        result: dict[str, Any] = {"label": waypoint["label"], "xyz": _rounded(position(pose))}
        reason = box.outside(position(pose))
        joints: Joints | None = None
        if not reason:
            joints, reason = backend.ik(pose, seed)
        if joints is not None:
            reason = _too_fast(seed, joints, duration, limits)
        if joints is None or reason:
            ok = False
            result.update(ok=False, joints=None, reason=_brief(reason or "no IK solution"))
        else:
            result.update(ok=True, joints=_rounded(joints), reason="")
            plan.segments.append((joints, duration, waypoint["label"]))
            seed = joints
        results.append(result)
    if ok:
        ok = _check_path(backend, plan, box, results)
    return ok, results, plan


def _check_path(backend: Backend, plan: Plan, box: Box, results: list[dict[str, Any]]) -> bool:
    """Whether every set-point lies in ``box``; marks the waypoints whose path leaves it."""
    total = plan.count()
    if total > MAX_SETPOINTS:
        results[-1].update(
            ok=False,
            reason=f"the stroke streams {total} set-points, more than {MAX_SETPOINTS}",
        )
        return False
    outside: dict[int, tuple[int, str]] = {}  # segment -> (set-points outside, first why)
    for index, joints, _ in plan.setpoints():
        why = box.outside(backend.fk(joints))
        if why:
            count, first = outside.get(index, (0, why))
            outside[index] = (count + 1, first)
    if not outside:
        return True
    for index, (count, why) in outside.items():
        steps = plan.steps(plan.segments[index][1])
        came_from = plan.segments[index - 1][2] if index else "the current pose"
        results[index].update(
            ok=False,
            reason=_brief(
                f"the joint-space path from {came_from} leaves the box at {count} of "
                f"{steps} set-points, first: {why}"
            ),
        )
    return False


def _rounded(values: Sequence[float]) -> list[float]:
    return [round(float(v), 6) for v in values]


def _too_fast(start: Joints, end: Joints, duration: float, limits: Joints) -> str:
    for k, (a, b) in enumerate(zip(start, end)):
        needed = abs(b - a) / limits[k]
        if needed > duration * (1.0 + 1e-6):
            return f"joint {k} needs {needed:.2f} s at its velocity limit, planned {duration:.2f} s"
    return ""


def run(backend: Backend, plan: Plan, stop: threading.Event, alive: Callable[[], bool]) -> str:
    """Stream the plan's set-points while ``alive()`` holds and ``stop`` is not set.

    Returns '' when it completed, else why it stopped; the arm is held on any stop.
    ``alive`` is the watchdog: the session's link is still read.
    """
    for _, target, dt in plan.setpoints():
        if stop.is_set():
            backend.hold()
            return "stopped"
        if not alive():
            backend.hold()
            return "stopped: the link is no longer read (watchdog)"
        if not backend.command(target, dt):
            backend.hold()
            return "the arm driver refused a set-point"
        if backend.wait(dt, stop):
            backend.hold()
            return "stopped"
    return ""
