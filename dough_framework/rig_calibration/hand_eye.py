"""Eye-to-hand calibration: the poses to visit, the solve, the plate and the residuals.

The board is fixed to the end effector (``ee_to_board``), the camera to the world
(``camera_to_base``); every pose gives ``base <- ee`` (the arm's kinematics) and
``camera <- board`` (the detection). OpenCV's ``calibrateHandEye`` solves the
eye-to-hand case when given the inverted arm poses; the mount is then the mean of
what each pose implies. The plate is fitted in the cloud (open3d RANSAC, refined by
least squares on its inliers) as an independent check: in the base frame it should
be the plane z = 0.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from dough_framework.errors import ConfigError, PerceptionError
from dough_framework.rig_calibration.board import BoardSpec, Detection, project
from dough_framework.robot.arm import Unreachable, WidowX250s, pose_for
from dough_framework.types import CameraIntrinsics, FloatArray, UInt8Array

#: OpenCV's eye-to-hand solvers, tried in turn; the one with the smallest residual wins.
METHODS: dict[str, int] = {
    "tsai": cv2.CALIB_HAND_EYE_TSAI,
    "park": cv2.CALIB_HAND_EYE_PARK,
    "horaud": cv2.CALIB_HAND_EYE_HORAUD,
    "andreff": cv2.CALIB_HAND_EYE_ANDREFF,
    "daniilidis": cv2.CALIB_HAND_EYE_DANIILIDIS,
}
#: Draws per pose before giving up on finding a reachable one.
_ATTEMPTS = 50
_GOLDEN = math.pi * (3.0 - math.sqrt(5.0))


def board_mount(spec: BoardSpec, offset_m: float) -> FloatArray:
    """``ee -> board`` of a board on the pin holder: its centre ``offset_m`` along the
    end effector's approach (x) axis, printed side facing back along it (up, toward
    the camera, when the end effector points down), board x along the pin (ee y)."""
    mount = np.eye(4)
    mount[:3, :3] = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    mount[:3, 3] = np.array([offset_m, 0.0, 0.0]) - mount[:3, :3] @ spec.centre_m()
    return mount


def _tilted(yaw: float, tilt: float, azimuth: float) -> FloatArray:
    """The rotation of a down-pointing end effector (heading ``yaw``) tilted by
    ``tilt`` (rad) toward the base-frame direction ``azimuth``."""
    axis = np.array([-math.sin(azimuth), math.cos(azimuth), 0.0])
    out: FloatArray = cv2.Rodrigues(axis * tilt)[0] @ pose_for(0.0, 0.0, 0.0, yaw)[:3, :3]
    return out


def calibration_poses(
    n: int,
    rng: np.random.Generator,
    arm: WidowX250s,
    board_centre_ee: FloatArray,
    centre_xy: Sequence[float],
    radius_m: float,
    height_m: tuple[float, float],
    max_tilt_deg: float,
    max_yaw_deg: float,
    violation: Callable[[float, float, float], str | None] | None = None,
) -> list[FloatArray]:
    """``n`` end-effector poses that put the board centre (``board_centre_ee`` in the
    end-effector frame) over a disc of ``radius_m`` around ``centre_xy``, ``height_m``
    (min, max) above the plate, the board tilted up to ``max_tilt_deg`` from level in
    spread directions and the heading within ``max_yaw_deg``: spread by the golden
    angle, jittered by ``rng``. Each is checked reachable (IK inside the joint limits,
    seeded from the previous pose) and inside ``violation``'s box, else redrawn;
    raises ConfigError naming the last reason when no draw is."""
    if n < 3:
        raise ConfigError(f"the hand-eye solve needs at least 3 poses, got {n}")
    poses: list[FloatArray] = []
    seed: FloatArray | None = None
    for i in range(n):
        why = "no pose tried"
        for _ in range(_ATTEMPTS):
            r = radius_m * math.sqrt((i + rng.uniform(0.2, 0.8)) / n)
            angle = i * _GOLDEN + rng.uniform(-0.3, 0.3)
            board = np.array(
                [
                    centre_xy[0] + r * math.cos(angle),
                    centre_xy[1] + r * math.sin(angle),
                    rng.uniform(*height_m),
                ]
            )
            tilt = math.radians(max_tilt_deg) * (1.0 if i % 2 else 0.6) * rng.uniform(0.8, 1.0)
            yaw = math.radians(max_yaw_deg) * rng.uniform(-1.0, 1.0)
            rotation = _tilted(yaw, tilt, 2.0 * i * _GOLDEN)
            pose = _rigid(rotation, board - rotation @ board_centre_ee)
            x, y, z = (float(v) for v in pose[:3, 3])
            why = (violation and violation(x, y, z)) or ""
            if not why:
                try:
                    seed = arm.ik(pose, seed_joints=seed)
                except Unreachable as exc:
                    why = str(exc)
            if not why:
                poses.append(pose)
                break
        else:
            raise ConfigError(
                f"found no reachable calibration pose {i + 1} of {n} in {_ATTEMPTS} draws "
                f"(last: {why}): move the centre, or lower the radius, height or tilt"
            )
    return poses


def _rigid(rotation: npt.ArrayLike, translation: npt.ArrayLike) -> FloatArray:
    pose = np.eye(4)
    pose[:3, :3] = np.asarray(rotation, dtype=np.float64)
    pose[:3, 3] = np.reshape(np.asarray(translation, dtype=np.float64), 3)
    return pose


def _mean_rotation(rotations: Sequence[FloatArray]) -> FloatArray:
    """The rotation nearest (Frobenius) to the mean of ``rotations``."""
    u, _, vt = np.linalg.svd(np.sum(rotations, axis=0))
    out: FloatArray = u @ np.diag([1.0, 1.0, np.linalg.det(u @ vt)]) @ vt
    return out


def _angle_deg(a: FloatArray, b: FloatArray) -> float:
    """The angle (degrees) of the rotation between two rotation matrices."""
    cos = (np.trace(a.T @ b) - 1.0) / 2.0
    return math.degrees(math.acos(min(max(cos, -1.0), 1.0)))


@dataclass(frozen=True)
class HandEye:
    """The solve: ``camera_to_base`` and ``ee_to_board`` (4x4 each), the method and
    the per-pose residuals of the board pose the arm predicts against the detected
    one: its centre (mm), its rotation (deg), its corners' reprojection (rms px)."""

    camera_to_base: FloatArray
    ee_to_board: FloatArray
    method: str
    translation_mm: FloatArray
    rotation_deg: FloatArray
    reprojection_px: FloatArray


def solve_hand_eye(
    ee_poses: Sequence[FloatArray],
    detections: Sequence[Detection],
    spec: BoardSpec,
    k: CameraIntrinsics,
) -> HandEye:
    """Eye-to-hand ``calibrateHandEye`` over paired arm poses (``base <- ee``) and
    detections; of OpenCV's methods the one with the smallest rms centre residual."""
    if len(ee_poses) != len(detections) or len(ee_poses) < 3:
        raise ConfigError("the hand-eye solve needs at least 3 paired poses and detections")
    base_to_ee = [np.linalg.inv(p) for p in ee_poses]
    board_cam = [d.board_to_camera for d in detections]
    best: HandEye | None = None
    for name, method in METHODS.items():
        rotation, translation = cv2.calibrateHandEye(
            [p[:3, :3] for p in base_to_ee],
            [p[:3, 3] for p in base_to_ee],
            [p[:3, :3] for p in board_cam],
            [p[:3, 3] for p in board_cam],
            method=method,
        )
        camera_to_base = _rigid(rotation, translation)
        if not np.all(np.isfinite(camera_to_base)):
            continue
        implied = [b @ camera_to_base @ c for b, c in zip(base_to_ee, board_cam, strict=True)]
        mount = _rigid(
            _mean_rotation([m[:3, :3] for m in implied]), np.mean([m[:3, 3] for m in implied], 0)
        )
        candidate = _with_residuals(camera_to_base, mount, name, ee_poses, detections, spec, k)
        if best is None or _rms(candidate.translation_mm) < _rms(best.translation_mm):
            best = candidate
    if best is None:
        raise PerceptionError("the hand-eye solve failed for every method: vary the poses more")
    camera_to_base, mount = _refined(best, ee_poses, detections, spec, k)
    return _with_residuals(
        camera_to_base, mount, f"{best.method}, refined", ee_poses, detections, spec, k
    )


def _refined(
    start: HandEye,
    ee_poses: Sequence[FloatArray],
    detections: Sequence[Detection],
    spec: BoardSpec,
    k: CameraIntrinsics,
) -> tuple[FloatArray, FloatArray]:
    """``camera_to_base`` and ``ee_to_board`` minimising the reprojection error of every
    detected corner (Levenberg-Marquardt from ``start``): the pixels are what was
    measured, the per-pose board poses only an intermediate."""
    from scipy.optimize import least_squares

    corners = [spec.corners_m()[d.ids] for d in detections]

    def unpack(x: FloatArray) -> tuple[FloatArray, FloatArray]:
        return (
            _rigid(cv2.Rodrigues(x[0:3])[0], x[3:6]),
            _rigid(cv2.Rodrigues(x[6:9])[0], x[9:12]),
        )

    def residuals(x: FloatArray) -> FloatArray:
        camera_to_base, mount = unpack(x)
        base_to_camera = np.linalg.inv(camera_to_base)
        errors = [
            project(c, base_to_camera @ pose @ mount, k) - d.corners_px
            for pose, d, c in zip(ee_poses, detections, corners, strict=True)
        ]
        return np.concatenate(errors).ravel()

    x0 = np.concatenate(
        [
            cv2.Rodrigues(start.camera_to_base[:3, :3])[0].ravel(),
            start.camera_to_base[:3, 3],
            cv2.Rodrigues(start.ee_to_board[:3, :3])[0].ravel(),
            start.ee_to_board[:3, 3],
        ]
    )
    return unpack(least_squares(residuals, x0, method="lm").x)


def _with_residuals(
    camera_to_base: FloatArray,
    ee_to_board: FloatArray,
    method: str,
    ee_poses: Sequence[FloatArray],
    detections: Sequence[Detection],
    spec: BoardSpec,
    k: CameraIntrinsics,
) -> HandEye:
    base_to_camera = np.linalg.inv(camera_to_base)
    centre = spec.centre_m()
    moved, turned, reprojected = [], [], []
    for pose, det in zip(ee_poses, detections, strict=True):
        predicted = base_to_camera @ pose @ ee_to_board
        seen = det.board_to_camera
        moved.append(1000.0 * np.linalg.norm(_apply(predicted, centre) - _apply(seen, centre)))
        turned.append(_angle_deg(predicted[:3, :3], seen[:3, :3]))
        error = project(spec.corners_m()[det.ids], predicted, k) - det.corners_px
        reprojected.append(math.sqrt(float(np.mean(np.sum(error * error, axis=1)))))
    return HandEye(
        camera_to_base,
        ee_to_board,
        method,
        np.array(moved),
        np.array(turned),
        np.array(reprojected),
    )


def _apply(pose: FloatArray, point: FloatArray) -> FloatArray:
    out: FloatArray = pose[:3, :3] @ point + pose[:3, 3]
    return out


def _rms(values: FloatArray) -> float:
    return math.sqrt(float(np.mean(values * values)))


def predicted_corners(
    solve: HandEye, ee_pose: FloatArray, spec: BoardSpec, k: CameraIntrinsics
) -> FloatArray:
    """Pixels of every board corner at ``ee_pose`` as the solve predicts them."""
    to_camera = np.linalg.inv(solve.camera_to_base) @ ee_pose @ solve.ee_to_board
    return project(spec.corners_m(), to_camera, k)


@dataclass(frozen=True)
class Plate:
    """The plate plane in the camera frame, ``normal . p = offset`` (unit normal toward
    the camera), and how many cloud points support it."""

    normal: FloatArray
    offset: float
    inliers: int

    def in_base(self, camera_to_base: FloatArray, xy: Sequence[float]) -> tuple[float, float]:
        """Through ``camera_to_base``: the plate's height (mm) above base z = 0 at
        ``xy`` and its tilt (deg) from level."""
        rotation, t = camera_to_base[:3, :3], camera_to_base[:3, 3]
        n = rotation @ self.normal
        d = self.offset + float(n @ t)  # n . p_base = d
        if abs(n[2]) < 1e-6:
            raise PerceptionError("the fitted plate is vertical in the base frame")
        z = (d - n[0] * xy[0] - n[1] * xy[1]) / n[2]
        return 1000.0 * z, math.degrees(math.acos(min(abs(float(n[2])), 1.0)))


def fit_plate(points: FloatArray, seed: int, threshold_m: float = 0.002) -> Plate:
    """The dominant plane of a camera-frame cloud (N x 3): open3d's RANSAC plane
    segmentation (seeded), then a least-squares plane through its inliers."""
    import open3d as o3d

    if len(points) < 100:
        raise PerceptionError(
            f"the plate fit needs a depth image with at least 100 valid points, got {len(points)}"
        )
    o3d.utility.random.seed(seed)
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    _, inliers = cloud.segment_plane(threshold_m, 3, 1000)
    support = points[np.asarray(inliers, dtype=np.int64)]
    centroid = support.mean(axis=0)
    normal = np.linalg.svd(support - centroid, full_matrices=False)[2][2]
    if normal[2] > 0:  # toward the camera
        normal = -normal
    return Plate(normal, float(normal @ centroid), len(support))


def check_image(
    color: UInt8Array, detection: Detection, predicted_px: FloatArray, caption: str
) -> UInt8Array:
    """``color`` with the detected corners (green circles), the corners the solve
    predicts (red crosses) and ``caption``."""
    out = color.copy()
    for u, v in detection.corners_px:
        cv2.circle(out, (round(u * 16), round(v * 16)), 6 * 16, (0, 200, 0), 1, cv2.LINE_AA, 4)
    for u, v in predicted_px[detection.ids]:
        cv2.drawMarker(out, (round(u), round(v)), (0, 0, 230), cv2.MARKER_CROSS, 9, 1, cv2.LINE_AA)
    lines = caption.splitlines()
    cv2.rectangle(out, (0, 0), (out.shape[1] - 1, 8 + 18 * len(lines)), (40, 40, 40), -1)
    for row, text in enumerate(lines):
        origin = (8, 19 + 18 * row)
        cv2.putText(
            out, text, origin, cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA
        )
    return out
