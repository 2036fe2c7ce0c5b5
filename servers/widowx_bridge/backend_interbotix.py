"""The real WidowX-250s through the Interbotix Python API (ROS 1 Noetic or ROS 2 Humble).

Imported only when ``--backend interbotix`` is selected. The driver must already run:
ROS 1 ``roslaunch interbotix_xsarm_control xsarm_control.launch robot_model:=wx250s``,
ROS 2 ``ros2 launch interbotix_xsarm_control xsarm_control.launch.py
robot_model:=wx250s``. IK is the Interbotix one (``set_ee_pose_matrix(...,
execute=False)``); motion is streamed as joint set-points with
``set_joint_positions(..., blocking=False)``, so stopping the stream stops the arm within
one period; ``hold`` re-commands the measured joint positions. Forward kinematics (the
box check of every streamed set-point) is the product of exponentials of the model's
own modern_robotics description (``arm.robot_des``: ``M``, ``Slist``).

Python 3.8+ and numpy 1.x (what the ROS distributions ship).
"""

from __future__ import annotations

import threading
import time
from typing import Any, List

import numpy as np

from .motion import Chain

Joints = List[float]


def _import_api() -> tuple[Any, Any, str]:
    """(InterbotixManipulatorXS, startup function or None, ROS generation)."""
    try:  # ROS 2 Humble
        from interbotix_common_modules.common_robot.robot import robot_startup
        from interbotix_xs_modules.xs_robot.arm import InterbotixManipulatorXS

        return InterbotixManipulatorXS, robot_startup, "ros2"
    except ImportError:
        pass
    try:  # ROS 1 Noetic
        from interbotix_xs_modules.arm import InterbotixManipulatorXS

        return InterbotixManipulatorXS, None, "ros1"
    except ImportError as exc:
        raise RuntimeError(
            "backend interbotix needs the Interbotix Python API: source the ROS workspace "
            "(ROS 1 Noetic: interbotix_ros_manipulators with interbotix_xs_modules; ROS 2 "
            f"Humble: interbotix_xs_modules.xs_robot) before starting the bridge ({exc})"
        ) from None


class InterbotixBackend:
    """The arm group of an Interbotix X-series arm (default the 6-DoF wx250s)."""

    name = "interbotix"
    clock = "monotonic"

    def __init__(self, robot_model: str = "wx250s", moving_time_s: float = 0.2) -> None:
        manipulator, startup, self.ros = _import_api()
        self.robot = robot_model
        self.bot = manipulator(robot_model=robot_model, group_name="arm", gripper_name="gripper")
        if startup is not None:
            startup()
        self.arm = self.bot.arm
        self._core = getattr(self.bot, "core", None) or self.bot.dxl  # ROS 2 / ROS 1
        description = self.arm.robot_des  # the modern_robotics description of the model
        self.chain = Chain(
            np.asarray(description.Slist).T.tolist(), np.asarray(description.M).tolist()
        )
        self._moving_time = moving_time_s
        self._t0 = time.monotonic()
        self._lock = threading.Lock()

    def now(self) -> float:
        return time.monotonic() - self._t0

    def joints(self) -> Joints:
        with self._lock:
            return [float(q) for q in self.arm.get_joint_commands()]

    def velocity_limits(self) -> Joints:
        return [float(v) for v in self.arm.group_info.joint_velocity_limits]

    def ik(self, pose: list[float], seed: Joints) -> tuple[Joints | None, str]:
        matrix = np.array(pose, dtype=float).reshape(4, 4)
        with self._lock:
            joints, ok = self.arm.set_ee_pose_matrix(matrix, custom_guess=seed, execute=False)
        if not ok or joints is None:
            return None, "no IK solution inside the joint limits (Interbotix)"
        return [float(q) for q in joints], ""

    def fk(self, joints: Joints) -> list[float]:
        return self.chain.position(joints)

    def command(self, joints: Joints, dt: float) -> bool:
        with self._lock:
            ok = self.arm.set_joint_positions(
                joints,
                moving_time=max(self._moving_time, dt),
                accel_time=max(self._moving_time, dt) / 2.0,
                blocking=False,
            )
        return ok is not False

    def wait(self, dt: float, stop: threading.Event) -> bool:
        return stop.wait(dt)

    def measured(self) -> Joints:
        """The joint positions the servos report now (arm group order)."""
        states = self._core.joint_states
        index = self._core.js_index_map
        return [float(states.position[index[name]]) for name in self.arm.group_info.joint_names]

    def hold(self) -> None:
        with self._lock:
            self.arm.set_joint_positions(
                self.measured(), moving_time=0.3, accel_time=0.1, blocking=False
            )

    def finish(self, request: dict[str, Any], completed: bool) -> dict[str, Any]:
        if completed:
            time.sleep(self._moving_time)  # the servos trail the last set-point by this much
        return {}

    def close(self) -> None:
        self.hold()
        if self.ros == "ros2":
            from interbotix_common_modules.common_robot.robot import robot_shutdown

            robot_shutdown()
