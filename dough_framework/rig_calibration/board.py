"""The calibration board (a ChArUco board), its printed texture and its detection.

Board frame (OpenCV's): origin at the outer corner of the first square, x along the
rows of squares, y along the columns, z into the board (away from a camera that
sees its face); metres.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from dough_framework.errors import ConfigError
from dough_framework.types import CameraIntrinsics, FloatArray, UInt8Array

IntArray = npt.NDArray[np.int32]


@dataclass(frozen=True)
class BoardSpec:
    """A ChArUco board: ``squares_x`` x ``squares_y`` squares of ``square_m``, ArUco
    markers of ``marker_m`` from ``dictionary`` (an OpenCV ``DICT_*`` name) in the white
    squares, a white border of ``margin_m`` around them."""

    squares_x: int = 5
    squares_y: int = 4
    square_m: float = 0.025
    marker_m: float = 0.018
    dictionary: str = "DICT_4X4_50"
    margin_m: float = 0.006

    def __post_init__(self) -> None:
        if self.squares_x < 2 or self.squares_y < 2:
            raise ConfigError("the board needs at least 2 x 2 squares")
        if not 0 < self.marker_m < self.square_m:
            raise ConfigError(
                f"board marker size {self.marker_m} m must be > 0 and smaller than the "
                f"square {self.square_m} m"
            )
        if self.margin_m < 0:
            raise ConfigError(f"board margin must be >= 0 m, got {self.margin_m}")
        if not isinstance(getattr(cv2.aruco, self.dictionary, None), int):
            raise ConfigError(
                f"unknown ArUco dictionary {self.dictionary!r}: use an OpenCV name such as "
                "DICT_4X4_50"
            )

    @property
    def size_m(self) -> tuple[float, float]:
        """Width (x) and height (y) of the squares."""
        return self.squares_x * self.square_m, self.squares_y * self.square_m

    def cv_board(self) -> cv2.aruco.CharucoBoard:
        dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.dictionary))
        return cv2.aruco.CharucoBoard(
            (self.squares_x, self.squares_y), self.square_m, self.marker_m, dictionary
        )

    def corners_m(self) -> FloatArray:
        """The inner chessboard corners (N x 3, board frame), indexed by ChArUco id."""
        return np.asarray(self.cv_board().getChessboardCorners(), dtype=np.float64)

    def centre_m(self) -> FloatArray:
        """The centre of the squares (board frame)."""
        w, h = self.size_m
        return np.array([w / 2.0, h / 2.0, 0.0])

    def texture(self, px_per_m: float) -> tuple[UInt8Array, float]:
        """The printed board (grey, white border included) at ``px_per_m``, and the
        texture coordinate of board x = y = 0 (pixel centres at integers)."""
        margin = round(self.margin_m * px_per_m)
        w, h = (round(s * px_per_m) for s in self.size_m)
        image = self.cv_board().generateImage((w + 2 * margin, h + 2 * margin), marginSize=margin)
        return np.asarray(image, dtype=np.uint8), margin - 0.5


@dataclass(frozen=True)
class Detection:
    """The board seen in one image: ChArUco corner ids and pixels, the board pose in
    the camera frame (``board_to_camera``, 4x4) and the rms reprojection error (px)."""

    ids: IntArray
    corners_px: FloatArray
    board_to_camera: FloatArray
    reprojection_px: float


def project(points: FloatArray, to_camera: FloatArray, k: CameraIntrinsics) -> FloatArray:
    """Pixels (N x 2) of points (N x 3) given in a frame whose pose in the camera
    frame is ``to_camera``."""
    cam = points @ to_camera[:3, :3].T + to_camera[:3, 3]
    return np.stack([k.fx * cam[:, 0] / cam[:, 2] + k.cx, k.fy * cam[:, 1] / cam[:, 2] + k.cy], 1)


def detect(
    color: UInt8Array, spec: BoardSpec, k: CameraIntrinsics, min_corners: int = 6
) -> Detection | None:
    """The board in a BGR image (None when fewer than ``min_corners`` corners are seen
    or they are collinear): ChArUco corners, then the planar pose (IPPE, refined by
    Levenberg-Marquardt; no lens distortion, as the RealSense colour stream reports)."""
    board = spec.cv_board()
    grey = cv2.cvtColor(color, cv2.COLOR_BGR2GRAY)
    corners, ids, _, _ = cv2.aruco.CharucoDetector(board).detectBoard(grey)
    if ids is None or len(ids) < max(min_corners, 4):
        return None
    ids = np.asarray(ids, dtype=np.int32).reshape(-1)
    if board.checkCharucoCornersCollinear(ids):
        return None
    image_pts = np.asarray(corners, dtype=np.float64).reshape(-1, 2)
    object_pts = spec.corners_m()[ids]
    matrix, no_distortion = k.as_matrix(), np.zeros(5)
    ok, rvec, tvec = cv2.solvePnP(
        object_pts, image_pts, matrix, no_distortion, flags=cv2.SOLVEPNP_IPPE
    )
    if not ok:
        return None
    rvec, tvec = cv2.solvePnPRefineLM(object_pts, image_pts, matrix, no_distortion, rvec, tvec)
    pose = np.eye(4)
    pose[:3, :3] = cv2.Rodrigues(rvec)[0]
    pose[:3, 3] = tvec.reshape(3)
    error = project(object_pts, pose, k) - image_pts
    rms = float(np.sqrt(np.mean(np.sum(error * error, axis=1))))
    return Detection(ids, image_pts, pose, rms)
