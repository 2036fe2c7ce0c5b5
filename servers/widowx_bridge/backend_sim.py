"""The simulated backend: dough_framework's WidowX-250s model and simulated rig.

It lets CI run the client and the bridge end to end over a real socket. IK is the sim
arm's; the joints are streamed like on the real arm (``time_scale`` wall seconds per
arm second, 0 = as fast as possible); when a stroke completes, the simulated world
rolls the dough along it (from the ``touch`` waypoint to the last ``roll`` waypoint,
with the request's ``stroke`` for kind and pin orientation) and its clock is the arm
clock. A stroke stopped early leaves the dough untouched.

Needs dough_framework (our Python, not the ROS side).
"""

from __future__ import annotations

import math
import threading
from typing import Any

import numpy as np
from dough_framework.robot.arm import (
    M_HOME,
    SLIST,
    MotionTiming,
    Unreachable,
    WidowX250s,
    ready_pose,
)
from dough_framework.types import Stroke

from .motion import Chain, Joints, position


def default_world(seed: int = 0, material: str = "play_doh") -> Any:
    """A simulated rig of its own (for a bridge process): the moulded dough of
    ``material``, no printed target."""
    from dough_framework.sim.materials import load_material
    from dough_framework.sim.world import SimWorld

    world_seq, camera_seq = np.random.SeedSequence(seed).spawn(2)
    return SimWorld(
        load_material(material),
        None,
        np.random.default_rng(world_seq),
        np.random.default_rng(camera_seq),
    )


def stroke_of(request: dict[str, Any]) -> Stroke:
    """The stroke the request's waypoints realise (positions from the poses)."""
    meta = request["stroke"]
    waypoints = request["waypoints"]
    touch = [w for w in waypoints if w["label"] == "touch"]
    rolls = [w for w in waypoints if w["label"] == "roll"]
    if not touch or not rolls:
        raise ValueError("the sim backend needs 'touch' and 'roll' waypoints")
    sx, sy, sz = position(touch[0]["pose"])
    ex, ey, ez = position(rolls[-1]["pose"])
    return Stroke(
        kind=meta["kind"],
        start=(sx, sy, sz),
        end=(ex, ey, ez),
        yaw=float(meta["yaw"]),
        pin_along_motion=bool(meta.get("pin_along_motion", False)),
    )


class SimBackend:
    """The simulated arm acting on ``world`` (an object with ``execute(stroke)`` and
    ``now()``, e.g. ``dough_framework.sim.world.SimWorld``)."""

    name = "sim"
    robot = "wx250s"
    clock = "simulated"

    def __init__(self, world: Any, time_scale: float = 0.0) -> None:
        self.world = world
        self.time_scale = time_scale
        self.arm = WidowX250s()
        self.chain = Chain(SLIST.T.tolist(), M_HOME.tolist())
        self._joints = [float(q) for q in self.arm.ik(ready_pose(MotionTiming()))]
        self.commands = 0
        self.holds = 0
        self.strokes_rolled = 0

    def now(self) -> float:
        return float(self.world.now())

    def joints(self) -> Joints:
        return list(self._joints)

    def velocity_limits(self) -> Joints:
        return [self.arm.velocity_limit] * 6

    def ik(self, pose: list[float], seed: Joints) -> tuple[Joints | None, str]:
        try:
            joints = self.arm.ik(np.array(pose).reshape(4, 4), seed_joints=np.array(seed))
        except Unreachable as exc:
            return None, str(exc)
        return [float(q) for q in joints], ""

    def fk(self, joints: Joints) -> list[float]:
        return self.chain.position(joints)

    def command(self, joints: Joints, dt: float) -> bool:
        if not all(math.isfinite(q) for q in joints):
            return False
        self._joints = list(joints)
        self.commands += 1
        return True

    def wait(self, dt: float, stop: threading.Event) -> bool:
        if self.time_scale > 0:
            return stop.wait(dt * self.time_scale)
        return stop.is_set()

    def hold(self) -> None:
        self.holds += 1

    def finish(self, request: dict[str, Any], completed: bool) -> dict[str, Any]:
        if not completed or request.get("stroke") is None:  # stopped, or only a move
            return {}
        result = self.world.execute(stroke_of(request))
        self.strokes_rolled += 1
        return {
            "ok": bool(result.ok),
            "reason": result.reason,
            "duration_s": float(result.duration_s),
            "press_force_n": result.press_force_n,
            "pin_bottom_z": result.pin_bottom_z,
        }

    def close(self) -> None:
        self.hold()
