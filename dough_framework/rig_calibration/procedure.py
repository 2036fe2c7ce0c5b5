"""The calibration procedure on any sensor and pose-capable actuator, and its outputs.

One frame in the ready pose for the plate, then per pose: move, capture, detect. The
poses are checked reachable before any is commanded; too few detections end the
procedure with one line saying what to check.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from dough_framework.errors import ConfigError, PerceptionError
from dough_framework.perception.rig import PinholeRig, target_center
from dough_framework.protocols import Sensor
from dough_framework.rig_calibration.board import BoardSpec, Detection, detect
from dough_framework.rig_calibration.hand_eye import (
    HandEye,
    Plate,
    board_mount,
    calibration_poses,
    check_image,
    fit_plate,
    predicted_corners,
    solve_hand_eye,
)
from dough_framework.robot.arm import WidowX250s
from dough_framework.types import CameraIntrinsics, FloatArray, Frame, UInt8Array
from dough_framework.validation import bounded, check_params


@runtime_checkable
class PoseActuator(Protocol):
    """An actuator that can hold the end effector at one pose (``actuator=sim``,
    ``actuator=widowx``)."""

    def move_to(self, pose: FloatArray, duration_s: float) -> None:
        """Move to ``pose`` (4x4, base frame) in ``duration_s``; raises when it cannot."""
        ...


@dataclass
class RigCalibrationParams:
    """What ``dough calibrate-rig`` does: ``poses`` poses (at least ``min_poses`` must
    show the board) with the board centre over a disc of ``radius_m`` around
    ``centre_xy`` at ``height_m`` above the plate, tilted up to ``max_tilt_deg`` and
    turned up to ``max_yaw_deg``, each reached in ``move_s``; the board hangs
    ``mount_offset_m`` below the end effector along its approach axis (nominal: the
    solve estimates the mount); ``plate_threshold_m`` is the plate fit's inlier band."""

    poses: int = bounded(12, ge=3, le=100)
    min_poses: int = bounded(6, ge=3)
    centre_xy: list[float] = field(default_factory=target_center)
    radius_m: float = bounded(0.07, ge=0.0, le=0.3)
    height_m: list[float] = bounded(factory=lambda: [0.10, 0.16], ge=0.0, le=0.4, length=2)
    max_tilt_deg: float = bounded(25.0, ge=0.0, le=45.0)
    max_yaw_deg: float = bounded(45.0, ge=0.0, le=90.0)
    move_s: float = bounded(3.0, gt=0.0, le=60.0)
    mount_offset_m: float = bounded(0.02, ge=-0.2, le=0.2)
    plate_threshold_m: float = bounded(0.002, gt=0.0)
    board: BoardSpec = field(default_factory=BoardSpec)

    def __post_init__(self) -> None:
        check_params(self)
        if self.min_poses > self.poses:
            raise ConfigError(f"min_poses = {self.min_poses} is more than poses = {self.poses}")
        if self.height_m[0] > self.height_m[1]:
            raise ConfigError(f"height_m must be [min, max], got {self.height_m}")


@dataclass(frozen=True)
class Capture:
    """One visited pose: the commanded end-effector pose, the frame, the detection."""

    pose: FloatArray
    frame: Frame
    detection: Detection | None


@dataclass(frozen=True)
class RigCalibration:
    """The result: the solve, the plate (in the camera frame, and through the solve
    its height in mm above base z = 0 at the centre and its tilt in deg), the
    intrinsics used and every capture."""

    solve: HandEye
    plate: Plate
    plate_mm: float
    plate_tilt_deg: float
    intrinsics: CameraIntrinsics
    captures: list[Capture]
    params: RigCalibrationParams

    @property
    def used(self) -> list[Capture]:
        """The captures that saw the board (the solve's residuals follow their order)."""
        return [c for c in self.captures if c.detection is not None]

    def worst(self) -> tuple[int, int]:
        """The pose with the largest residual: its index in :attr:`used` and its number
        (1-based) among all captures."""
        index = int(np.argmax(self.solve.translation_mm))
        number = next(i for i, c in enumerate(self.captures) if c is self.used[index])
        return index, number + 1


def calibrate(
    sensor: Sensor,
    actuator: PoseActuator,
    params: RigCalibrationParams,
    rng: np.random.Generator,
    violation: Callable[[float, float, float], str | None] | None = None,
    park: FloatArray | None = None,
) -> RigCalibration:
    """Run the procedure (module docstring); ``violation(x, y, z)`` is the workspace
    box check of every pose, ``park`` the pose to return to at the end."""
    p = params
    spec = p.board
    mount = board_mount(spec, p.mount_offset_m)
    centre_ee = mount[:3, :3] @ spec.centre_m() + mount[:3, 3]
    poses = calibration_poses(
        p.poses,
        rng,
        WidowX250s(),
        centre_ee,
        p.centre_xy,
        p.radius_m,
        (p.height_m[0], p.height_m[1]),
        p.max_tilt_deg,
        p.max_yaw_deg,
        violation,
    )
    plate_frame = sensor.capture()
    k = _intrinsics(plate_frame)
    captures = []
    for pose in poses:
        actuator.move_to(pose, p.move_s)
        frame = sensor.capture()
        captures.append(Capture(pose, frame, detect(frame.color, spec, _intrinsics(frame))))
    if park is not None:
        actuator.move_to(park, p.move_s)
    used = [c for c in captures if c.detection is not None]
    if len(used) < p.min_poses:
        raise PerceptionError(
            f"the board was detected in {len(used)} of {len(captures)} poses, fewer than "
            f"min_poses = {p.min_poses}: check that the camera sees the board at every pose "
            "(lighting, focus, the board's size and dictionary) or lower the radius"
        )
    solve = solve_hand_eye(
        [c.pose for c in used], [c.detection for c in used if c.detection is not None], spec, k
    )
    # the frame's cloud in the camera frame: a pinhole rig whose extrinsic is the identity
    camera_cloud = PinholeRig(camera_to_base=np.eye(4), override_frame=True).cloud_base
    plate = fit_plate(camera_cloud(plate_frame), int(rng.integers(2**31)), p.plate_threshold_m)
    height, tilt = plate.in_base(solve.camera_to_base, p.centre_xy)
    return RigCalibration(solve, plate, height, tilt, k, captures, p)


def _intrinsics(frame: Frame) -> CameraIntrinsics:
    if frame.intrinsics is None:
        raise PerceptionError(
            f"frame {frame.index} has no camera intrinsics: the sensor must report them"
        )
    return frame.intrinsics


def summary(result: RigCalibration) -> str:
    """The residuals in one line each (what the command prints and the YAML keeps)."""
    s = result.solve
    _, worst = result.worst()
    return "\n".join(
        [
            f"poses: {len(result.used)} of {len(result.captures)} with the board detected;"
            f" solver: {s.method}",
            f"board pose residual: {_rms(s.translation_mm):.2f} mm rms "
            f"({s.translation_mm.max():.2f} max, pose {worst}), "
            f"{_rms(s.rotation_deg):.2f} deg rms ({s.rotation_deg.max():.2f} max)",
            f"corner reprojection: {_rms(s.reprojection_px):.2f} px rms",
            f"plate: {result.plate_mm:+.2f} mm from base z = 0 at "
            f"({result.params.centre_xy[0]:.3f}, {result.params.centre_xy[1]:.3f}), "
            f"tilted {result.plate_tilt_deg:.2f} deg ({result.plate.inliers} points)",
        ]
    )


def _rms(values: FloatArray) -> float:
    return math.sqrt(float(np.mean(values * values)))


def rig_yaml(result: RigCalibration, note: str = "") -> str:
    """The ``rig`` group preset: the pinhole rig with the solved extrinsic (which wins
    over a frame's own), the residuals as comments."""
    values = [float(v) for v in result.solve.camera_to_base.ravel()]
    lines = [
        "# camera colour optical frame -> wx250s/base_link, by dough calibrate-rig"
        + (f" ({note})" if note else ""),
        *(f"# {line}" for line in summary(result).splitlines()),
        "# plate plane in the camera frame (n . p = d): "
        f"n = {np.round(result.plate.normal, 6).tolist()}, d = {result.plate.offset:.6f} m",
    ]
    rows = (", ".join(f"{v:.9f}" for v in values[r : r + 4]) for r in range(0, 16, 4))
    body = [
        "defaults:",
        "  - pinhole",
        "  - _self_",
        "camera_to_base: [" + ",\n                 ".join(rows) + "]",
        "override_frame: true  # this extrinsic wins over one the sensor reports",
    ]
    return "\n".join(lines + body) + "\n"


def report(result: RigCalibration) -> dict[str, Any]:
    """Every number of the calibration as plain data (the command's JSON)."""
    s = result.solve
    return {
        "camera_to_base": s.camera_to_base.ravel().tolist(),
        "ee_to_board": s.ee_to_board.ravel().tolist(),
        "solver": s.method,
        "poses": [
            {
                "ee_pose": c.pose.ravel().tolist(),
                "corners": None if c.detection is None else len(c.detection.ids),
            }
            for c in result.captures
        ],
        "residual_mm": s.translation_mm.tolist(),
        "residual_deg": s.rotation_deg.tolist(),
        "reprojection_px": s.reprojection_px.tolist(),
        "plate": {
            "normal_camera": result.plate.normal.tolist(),
            "offset_camera_m": result.plate.offset,
            "inliers": result.plate.inliers,
            "height_mm": result.plate_mm,
            "tilt_deg": result.plate_tilt_deg,
        },
        "params": dataclasses.asdict(result.params),
    }


def worst_check_image(result: RigCalibration) -> UInt8Array:
    """The check image of the pose with the largest residual."""
    s = result.solve
    worst, number = result.worst()
    capture = result.used[worst]
    assert capture.detection is not None
    predicted = predicted_corners(s, capture.pose, result.params.board, result.intrinsics)
    caption = (
        f"pose {number} (largest residual: {s.translation_mm[worst]:.2f} mm, "
        f"{s.reprojection_px[worst]:.2f} px)\ngreen: detected corners, red: the solve's"
    )
    return check_image(capture.frame.color, capture.detection, predicted, caption)
