"""Rig calibrations: how image pixels and depth map into the robot base frame.

Two calibrations are provided:

- :class:`PinholeRig`: camera intrinsics and the camera-optical -> base extrinsic
  (from the frame when the sensor knows them, else configured). Pixels map to the
  plate by intersecting their ray with the plate plane z = 0.
- :class:`AffineRig`: the original rig's calibration, an affine pixel -> cloud-xy map
  fitted at the plate plane plus a hand-eye cloud -> base transform with a measured z
  correction (numbers from the authors' rig, see ``ORIGINAL_*``).

Both deproject clouds with a pinhole model (the affine map read as a pinhole at the
plate depth for :class:`AffineRig`) and raise :class:`PerceptionError` on frames they
cannot interpret.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from dough_framework.errors import ConfigError, PerceptionError
from dough_framework.protocols import Rig
from dough_framework.types import BoolArray, FloatArray, Frame

#: Where the original rig's printed target lay on the plate (base frame, metres; the
#: reference README): the default centre of the sheet, the moulded dough and the camera.
TARGET_CENTER_M: tuple[float, float] = (0.172, 0.006)


def target_center() -> list[float]:
    """:data:`TARGET_CENTER_M` as a fresh list (a dataclass field default)."""
    return list(TARGET_CENTER_M)


#: Original rig: image (u, v) -> cloud xy at the plate, ``x = a*u + b``, ``y = c*v + d``.
ORIGINAL_PIXEL_TO_CLOUD: tuple[float, float, float, float] = (
    0.0009652963665596975,
    -0.32951992162237304,
    0.0009512554830209385,
    -0.22369287797508308,
)
#: Original rig: hand-eye transform cloud (camera depth-optical frame) -> wx250s/base_link.
ORIGINAL_CLOUD_TO_BASE: tuple[float, ...] = (
    0.08870469, -0.9955393, -0.03213995, 0.175572,
    -0.99605734, -0.08862224, -0.0039837, 0.0246511,
    0.00111761, 0.03236661, -0.99947544, 0.595534,
    0.0, 0.0, 0.0, 1.0,
)  # fmt: skip
#: Original rig: measured correction added to the hand-eye translation's z (metres).
ORIGINAL_Z_CORRECTION: float = 0.005468627771547538
#: Original rig: camera depth of the plate in the cloud frame (the plate sat at 0.600-0.601).
ORIGINAL_PLATE_DEPTH: float = 0.6005


@dataclass(frozen=True)
class Camera:
    """A pinhole camera (depth aligned to colour) and its optical -> base transform."""

    fx: float
    fy: float
    cx: float
    cy: float
    depth_scale: float
    to_base: FloatArray  # 4 x 4

    def project(self, points_cam: FloatArray) -> FloatArray:
        """Pixels (u, v) of camera-frame points ``(N, 3)``."""
        z = points_cam[:, 2]
        return np.stack(
            [self.fx * points_cam[:, 0] / z + self.cx, self.fy * points_cam[:, 1] / z + self.cy],
            axis=1,
        )

    def to_base_frame(self, points_cam: FloatArray) -> FloatArray:
        rot, t = self.to_base[:3, :3], self.to_base[:3, 3]
        out: FloatArray = points_cam @ rot.T + t
        return out


def as_transform(values: npt.ArrayLike, what: str) -> FloatArray:
    """A validated rigid 4x4 transform from 16 numbers (row-major) or a 4x4 array."""
    m = np.asarray(values, dtype=np.float64)
    if m.size != 16 or not np.all(np.isfinite(m)):
        raise ConfigError(f"{what} must be 16 finite numbers (a 4x4 matrix, row-major)")
    m = m.reshape(4, 4)
    rot = m[:3, :3]
    bottom_ok = np.abs(m[3] - [0.0, 0.0, 0.0, 1.0]).max() < 1e-9
    if not bottom_ok or np.abs(rot @ rot.T - np.eye(3)).max() > 1e-3:
        raise ConfigError(f"{what} is not a rigid transform (rotation block not orthonormal)")
    return m


def as_uv(values: npt.ArrayLike, what: str = "pixels") -> FloatArray:
    """``values`` as a float ``(N, 2)`` array, else raise PerceptionError."""
    a = np.asarray(values, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != 2:
        raise PerceptionError(f"{what} must be an (N, 2) array, got shape {a.shape}")
    return a


def check_frame_images(frame: Frame) -> tuple[int, int]:
    """(height, width) of the colour image; raises when colour or depth are unusable."""
    color = frame.color
    if not isinstance(color, np.ndarray) or color.ndim != 3 or color.shape[2] != 3:
        raise PerceptionError(
            f"frame {frame.index}: colour image must be H x W x 3 (BGR), "
            f"got {getattr(color, 'shape', type(color).__name__)}"
        )
    if color.dtype != np.uint8:
        raise PerceptionError(f"frame {frame.index}: colour image must be uint8, got {color.dtype}")
    h, w = int(color.shape[0]), int(color.shape[1])
    if frame.depth is not None:
        if frame.depth.ndim != 2 or frame.depth.shape != (h, w):
            raise PerceptionError(
                f"frame {frame.index}: depth image is {_size(frame.depth.shape)} but the "
                f"colour image is {w}x{h}: align depth to colour"
            )
        if not np.any(frame.depth):
            raise PerceptionError(
                f"frame {frame.index}: depth image is all zero (no depth data): "
                "check the depth stream"
            )
    if frame.intrinsics is not None and (frame.intrinsics.width, frame.intrinsics.height) != (
        w,
        h,
    ):
        raise PerceptionError(
            f"frame {frame.index}: intrinsics are for "
            f"{frame.intrinsics.width}x{frame.intrinsics.height} but the colour image is "
            f"{w}x{h}"
        )
    return h, w


def _size(shape: Sequence[int]) -> str:
    return "x".join(str(s) for s in reversed(shape)) if len(shape) == 2 else str(tuple(shape))


class CameraRig:
    """Shared cloud extraction for rigs that can describe their camera as a pinhole.

    Subclasses supply :meth:`camera` (and the plate maps); ``prefer_points`` says
    whether ``frame.points_camera`` is used before the depth image when both exist.
    """

    prefer_points = False

    def camera(self, frame: Frame) -> Camera:
        raise NotImplementedError

    def cloud_base(self, frame: Frame, pixels: BoolArray | None = None) -> FloatArray:
        """The frame's raw cloud in the base frame, optionally only through ``pixels``."""
        h, w = check_frame_images(frame)
        if pixels is not None and pixels.shape != (h, w):
            raise PerceptionError(f"pixel mask is {_size(pixels.shape)}, the image {w}x{h}")
        has_points = frame.points_camera is not None
        if frame.depth is None and not has_points:
            raise PerceptionError(
                f"frame {frame.index} has neither a depth image nor a point cloud: "
                "heights need depth (capture or pass aligned depth)"
            )
        cam = self.camera(frame)
        use_points = has_points and (self.prefer_points or frame.depth is None)
        pts = (
            self._from_points(frame, cam, pixels) if use_points else _deproject(frame, cam, pixels)
        )
        return cam.to_base_frame(pts)

    def _from_points(self, frame: Frame, cam: Camera, pixels: BoolArray | None) -> FloatArray:
        pts = np.asarray(frame.points_camera, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise PerceptionError(
                f"frame {frame.index}: points_camera must be N x 3, got shape {pts.shape}"
            )
        pts = pts[np.all(np.isfinite(pts), axis=1) & (pts[:, 2] > 0)]
        if pixels is None or len(pts) == 0:
            return pts
        uv = np.rint(cam.project(pts)).astype(np.int64)
        h, w = pixels.shape
        inside = (uv[:, 0] >= 0) & (uv[:, 0] < w) & (uv[:, 1] >= 0) & (uv[:, 1] < h)
        keep = np.zeros(len(pts), dtype=bool)
        keep[inside] = pixels[uv[inside, 1], uv[inside, 0]]
        return pts[keep]


def _deproject(frame: Frame, cam: Camera, pixels: BoolArray | None) -> FloatArray:
    """Camera-frame points of every valid depth pixel (within ``pixels``), row by row."""
    assert frame.depth is not None
    depth = frame.depth
    x0 = y0 = 0
    inside: BoolArray
    if pixels is None:
        inside = np.broadcast_to(np.True_, depth.shape)
    else:  # work in the bounding box of the selected pixels
        x0, y0, w, h = cv2.boundingRect(pixels.astype(np.uint8))
        depth = depth[y0 : y0 + h, x0 : x0 + w]
        inside = pixels[y0 : y0 + h, x0 : x0 + w]
    from dough_framework.perception.deproject import depth_points  # numba: 0.5 s to import

    camera = np.array([cam.fx, cam.fy, cam.cx, cam.cy, cam.depth_scale])
    return depth_points(depth, inside, x0, y0, camera)


class PinholeRig(CameraRig):
    """Pinhole intrinsics + extrinsic; pixels meet the plate where their ray hits z = 0.

    The frame's ``intrinsics`` and ``camera_to_base`` are used when present (unless
    ``override_frame``), else the configured ones, else the original rig's calibration
    read as a pinhole (:func:`original_camera`).
    """

    def __init__(
        self,
        intrinsics: tuple[float, float, float, float] | None = None,
        depth_scale: float | None = None,
        camera_to_base: npt.ArrayLike | None = None,
        override_frame: bool = False,
    ) -> None:
        if intrinsics is not None and (
            len(intrinsics) != 4 or intrinsics[0] <= 0 or intrinsics[1] <= 0
        ):
            raise ConfigError("pinhole intrinsics must be fx, fy, cx, cy with fx, fy > 0")
        if depth_scale is not None and depth_scale <= 0:
            raise ConfigError(f"depth_scale must be > 0 (metres per depth unit), got {depth_scale}")
        self.intrinsics = intrinsics
        self.depth_scale = depth_scale
        self.extrinsic = (
            None if camera_to_base is None else as_transform(camera_to_base, "camera_to_base")
        )
        self.override_frame = override_frame
        self._fallback = original_camera()
        self._checked: tuple[bytes, FloatArray] | None = None

    def camera(self, frame: Frame) -> Camera:
        """The camera of ``frame``: its own calibration unless missing or overridden."""
        fb = self._fallback
        k = frame.intrinsics
        configured_first = self.override_frame or k is None
        if self.intrinsics is not None and configured_first:
            fx, fy, cx, cy = self.intrinsics
        elif k is not None:
            fx, fy, cx, cy = k.fx, k.fy, k.cx, k.cy
        else:
            fx, fy, cx, cy = fb.fx, fb.fy, fb.cx, fb.cy
        if self.depth_scale is not None and configured_first:
            scale = self.depth_scale
        else:
            scale = k.depth_scale if k is not None else fb.depth_scale
        ext = frame.camera_to_base
        if self.extrinsic is not None and (self.override_frame or ext is None):
            to_base = self.extrinsic
        elif ext is not None:
            to_base = self._frame_extrinsic(ext, frame.index)
        else:
            to_base = fb.to_base
        return Camera(float(fx), float(fy), float(cx), float(cy), float(scale), to_base)

    def _frame_extrinsic(self, ext: npt.ArrayLike, index: int) -> FloatArray:
        """A frame's ``camera_to_base`` checked (the last one kept: a fixed camera sends
        the same matrix with every frame)."""
        key = np.asarray(ext, dtype=np.float64).tobytes()
        if self._checked is None or self._checked[0] != key:
            self._checked = (key, as_transform(ext, f"frame {index} camera_to_base").copy())
        return self._checked[1]

    def pixel_to_plate(self, uv: npt.ArrayLike, frame: Frame) -> FloatArray:
        """Ray-plane intersection with z = 0 (NaN for rays that miss the plate)."""
        pix = as_uv(uv)
        cam = self.camera(frame)
        rays = np.stack(
            [(pix[:, 0] - cam.cx) / cam.fx, (pix[:, 1] - cam.cy) / cam.fy, np.ones(len(pix))],
            axis=1,
        )
        rot, t = cam.to_base[:3, :3], cam.to_base[:3, 3]
        d = rays @ rot.T
        with np.errstate(divide="ignore", invalid="ignore"):
            s = np.where(d[:, 2] < 0, -t[2] / d[:, 2], np.nan)
        out: FloatArray = t[:2] + s[:, None] * d[:, :2]
        return out

    def plate_to_pixel(self, xy: npt.ArrayLike, frame: Frame) -> FloatArray:
        """Project plate points (z = 0) into the image."""
        p = as_uv(xy, "plate points")
        cam = self.camera(frame)
        rot, t = cam.to_base[:3, :3], cam.to_base[:3, 3]
        pts = np.column_stack([p, np.zeros(len(p))])
        return cam.project((pts - t) @ rot)


class AffineRig(CameraRig):
    """The original rig: affine pixel -> cloud xy at the plate, hand-eye cloud -> base.

    ``pixel_to_cloud`` is ``(a, b, c, d)`` with ``x_pc = a*u + b``, ``y_pc = c*v + d``
    at the plate depth ``plate_depth``; ``cloud_to_base`` is the hand-eye 4x4 to which
    ``z_correction`` is added on the translation's z. Clouds come from
    ``frame.points_camera`` (the original recordings), or from the depth image
    deprojected with the pinhole this affine map implies.
    """

    prefer_points = True

    def __init__(
        self,
        pixel_to_cloud: Sequence[float] = ORIGINAL_PIXEL_TO_CLOUD,
        cloud_to_base: npt.ArrayLike = ORIGINAL_CLOUD_TO_BASE,
        z_correction: float = ORIGINAL_Z_CORRECTION,
        plate_depth: float = ORIGINAL_PLATE_DEPTH,
        depth_scale: float = 0.001,
    ) -> None:
        if len(pixel_to_cloud) != 4 or pixel_to_cloud[0] == 0 or pixel_to_cloud[2] == 0:
            raise ConfigError("pixel_to_cloud must be a, b, c, d with a, c != 0")
        if plate_depth <= 0 or depth_scale <= 0:
            raise ConfigError("plate_depth_m and depth_scale must be > 0")
        a, b, c, d = (float(x) for x in pixel_to_cloud)
        to_base = as_transform(cloud_to_base, "cloud_to_base").copy()
        to_base[2, 3] += z_correction
        self.camera_model = Camera(
            fx=plate_depth / a,
            fy=plate_depth / c,
            cx=-b / a,
            cy=-d / c,
            depth_scale=depth_scale,
            to_base=to_base,
        )
        # (u, v) -> base xy is affine: xy = A @ (u, v) + offset.
        rot, t = to_base[:3, :3], to_base[:3, 3]
        self._a = rot[:2, :2] @ np.diag([a, c])
        self._offset = rot[:2, :2] @ np.array([b, d]) + rot[:2, 2] * plate_depth + t[:2]
        self._a_inv = np.linalg.inv(self._a)

    def camera(self, frame: Frame) -> Camera:
        """The pinhole equivalent of the affine calibration (frame calibration ignored)."""
        return self.camera_model

    def pixel_to_plate(self, uv: npt.ArrayLike, frame: Frame) -> FloatArray:
        out: FloatArray = as_uv(uv) @ self._a.T + self._offset
        return out

    def plate_to_pixel(self, xy: npt.ArrayLike, frame: Frame) -> FloatArray:
        out: FloatArray = (as_uv(xy, "plate points") - self._offset) @ self._a_inv.T
        return out


def original_camera() -> Camera:
    """The original rig's calibration as a pinhole camera (used when nothing else is
    known): focal lengths and principal point implied by the affine map at the plate."""
    return AffineRig().camera_model


def plate_roi(
    rig: Rig, frame: Frame, crop_min: Sequence[float], crop_max: Sequence[float]
) -> BoolArray:
    """Pixels whose plate-plane point lies inside the xy rectangle of the crop box.

    The plate maps to the image by a homography (an affine map for :class:`AffineRig`),
    so the rectangle's image is the quadrilateral of its projected corners.
    """
    h, w = check_frame_images(frame)
    (x0, y0), (x1, y1) = crop_min[:2], crop_max[:2]
    corners = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=np.float64)
    uv = rig.plate_to_pixel(corners, frame)
    return _quadrilateral(h, w, np.ascontiguousarray(uv, dtype=np.float64).tobytes())


@functools.lru_cache(maxsize=8)
def _quadrilateral(h: int, w: int, corners: bytes) -> BoolArray:
    """The (read-only) ``h x w`` mask of the convex quadrilateral with pixel corners
    ``corners`` (4 x 2 float64 bytes; none when one is not finite). A fixed camera
    gives the same corners every frame, so the mask is drawn once."""
    uv = np.frombuffer(corners, dtype=np.float64).reshape(4, 2)
    roi = np.zeros((h, w), dtype=np.uint8)
    if np.all(np.isfinite(uv)):
        shift = 4
        pts = np.rint(uv * (1 << shift)).astype(np.int32)
        cv2.fillConvexPoly(roi, pts, 1, lineType=cv2.LINE_8, shift=shift)
    mask = roi.astype(bool)
    mask.setflags(write=False)
    return mask
