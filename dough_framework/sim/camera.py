"""The simulated overhead RGB-D camera: renders the height field like a RealSense D435i.

Depth is the z-depth along the optical axis in millimetres (RealSense z16, aligned to
colour), computed by intersecting every pixel's ray with the height field and passed
through the D435 artefact model of :mod:`dough_framework.sim.sensor_noise`. Colour is a white
sheet with the printed target outline under a Lambertian-shaded dough (and pin), the
lens blur and sensor noise. All randomness comes from the generator given to
:class:`SimCamera`; the same seed gives bit-identical frames.

Frames: the camera optical frame is OpenCV's (x right = image u, y down = image v,
z forward). The default mount looks straight down from ``mount_height_m`` over
``look_at`` with image u along base -y and v along base -x, like the original rig.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import cv2
import numpy as np
import numpy.typing as npt
from numba import njit

from dough_framework.errors import ConfigError, DoughError
from dough_framework.robot.arm import PinPose
from dough_framework.sim.camera_params import CameraParams
from dough_framework.sim.heightfield import HeightField
from dough_framework.sim.sensor_noise import SensorNoise
from dough_framework.types import CameraIntrinsics, FloatArray, UInt8Array, UInt16Array

F32 = np.float32
Float32Array = npt.NDArray[np.float32]
_Box = tuple[int, int, int, int]  # image rows v0:v1, columns u0:u1
#: Draws into a frame's ideal depth (m) and colour in place; returns the box it touched.
Overlay = Callable[[Float32Array, UInt8Array], tuple[int, int, int, int] | None]

# Nominal camera-to-base rotation: optical x -> base -y, y -> base -x, z -> base -z.
_NOMINAL = np.array([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])


#: March step toward the light for cast shadows (soft shadows need no finer).
_SHADOW_STEP_M = 0.001


#: The pin drawn alone: image box, pixels on it, their z-depth (m) and shaded colour.
_PinImage = tuple[tuple[int, int, int, int], npt.NDArray[np.bool_], FloatArray, UInt8Array]


class RenderError(DoughError):
    """The simulated camera was given something it cannot draw."""


def mount_extrinsic(params: CameraParams) -> FloatArray:
    """The 4x4 camera-optical -> base transform the params describe."""
    if params.extrinsic is not None:
        if len(params.extrinsic) != 16:
            raise ConfigError(
                f"camera extrinsic needs 16 numbers (row-major 4x4), got {len(params.extrinsic)}"
            )
        pose = np.asarray(params.extrinsic, dtype=np.float64).reshape(4, 4)
        rotation = pose[:3, :3]
        if (
            np.abs(rotation.T @ rotation - np.eye(3)).max() > 1e-3
            or np.linalg.det(rotation) < 0
            or np.abs(pose[3] - (0, 0, 0, 1)).max() > 1e-9
        ):
            raise ConfigError("camera extrinsic is not a rigid transform: check the matrix")
        return pose
    if len(params.look_at) != 2:
        raise ConfigError(f"camera look_at must be [x, y], got {params.look_at}")
    roll, tilt = math.radians(params.roll_deg), math.radians(params.tilt_deg)
    cr, sr, ct, st = math.cos(roll), math.sin(roll), math.cos(tilt), math.sin(tilt)
    about_axis = np.array([[cr, -sr, 0.0], [sr, cr, 0.0], [0.0, 0.0, 1.0]])
    tilt_toward_v = np.array([[1.0, 0.0, 0.0], [0.0, ct, st], [0.0, -st, ct]])
    rotation = _NOMINAL @ about_axis @ tilt_toward_v
    axis = rotation[:, 2]
    pose = np.eye(4)
    pose[:3, :3] = rotation
    pose[:3, 3] = np.array([*params.look_at, 0.0]) - axis * (params.mount_height_m / -axis[2])
    return pose


def _unit(vector: list[float], what: str) -> FloatArray:
    v = np.asarray(vector, dtype=np.float64)
    if v.shape != (3,) or not np.all(np.isfinite(v)) or np.linalg.norm(v) == 0:
        raise ConfigError(f"{what} must be three finite numbers, not all zero; got {vector}")
    unit: FloatArray = v / np.linalg.norm(v)
    return unit


def _bgr(values: list[float] | tuple[int, int, int], what: str) -> FloatArray:
    v = np.asarray(values, dtype=np.float64)
    if v.shape != (3,) or not np.all((v >= 0) & (v <= 255)):
        raise RenderError(f"{what} must be three numbers in 0..255 (B, G, R); got {values}")
    return v


class SimCamera:
    """Renders (colour BGR uint8, depth uint16 mm) frames of the simulated plate."""

    def __init__(self, params: CameraParams, rng: np.random.Generator) -> None:
        p = params
        if p.width <= 0 or p.height <= 0 or p.fx <= 0 or p.fy <= 0:
            raise ConfigError("camera width, height, fx and fy must be positive")
        self.params = p
        self.rng = rng
        self.intrinsics = CameraIntrinsics(p.width, p.height, p.fx, p.fy, p.cx, p.cy, 0.001)
        self.camera_to_base = mount_extrinsic(p)
        self._light = _unit(p.light_dir, "camera light_dir")
        if self._light[2] <= 0:
            raise ConfigError("camera light_dir must point up (positive z)")
        self._sheet = _bgr(p.sheet_bgr, "camera sheet_bgr")
        self._ink = _bgr(p.outline_bgr, "camera outline_bgr")
        self._steel = _bgr(p.pin_bgr, "camera pin_bgr")
        self._flat_shade = p.ambient + (1.0 - p.ambient) * float(self._light[2])

        # Per-pixel rays in the base frame, scaled to unit optical-axis component, so
        # the ray parameter is the z-depth.
        u, v = np.meshgrid(np.arange(p.width, dtype=np.float64), np.arange(p.height))
        rays_cam = np.stack([(u - p.cx) / p.fx, (v - p.cy) / p.fy, np.ones_like(u)])
        rays = np.einsum("ij,jhw->ihw", self.camera_to_base[:3, :3], rays_cam)
        if rays[2].max() >= -1e-6:
            raise ConfigError("the camera must look down at the plate with every pixel")
        centre = self.camera_to_base[:3, 3]
        if centre[2] <= 0:
            raise ConfigError("the camera must be above the plate (z > 0)")
        self._centre = centre
        self._rays = rays.astype(F32)
        self._plate_depth = (centre[2] / -rays[2]).astype(F32)  # z-depth of the plate
        self._plate_far = float(self._plate_depth.max())
        self._plate_x = (centre[0] + self._plate_depth * rays[0]).astype(F32)
        self._plate_y = (centre[1] + self._plate_depth * rays[1]).astype(F32)
        self._slope_x = (rays[0] / rays[2]).astype(F32)  # xy(z) = plate_xy + z * slope
        self._slope_y = (rays[1] / rays[2]).astype(F32)
        self._depth_per_z = (1.0 / rays[2]).astype(F32)  # z-depth(z) = plate + z / d_z
        self._noise = SensorNoise(p, rng) if p.enable_noise else None
        self._background: tuple[bytes, UInt8Array] | None = None
        self._blurred_sheet: tuple[tuple[bytes, float], UInt8Array] | None = None
        self._pin: tuple[PinPose, _PinImage | None] | None = None
        # the last frame's boxes, ideal depth and (sheet, colour canvas) if still ours
        self._drawn: tuple[list[_Box], np.ndarray, tuple[UInt8Array, UInt8Array] | None] | None
        self._drawn = None

    # ------------------------------------------------------------------ geometry
    def project(self, points: FloatArray) -> FloatArray:
        """Pixel (u, v) and z-depth (m) of base-frame points (N x 3) -> (N x 3)."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        cam = (pts - self.camera_to_base[:3, 3]) @ self.camera_to_base[:3, :3]
        z = cam[:, 2]
        k = self.intrinsics
        out: FloatArray = np.stack([k.fx * cam[:, 0] / z + k.cx, k.fy * cam[:, 1] / z + k.cy, z], 1)
        return out

    def _pixel_box(self, corners: FloatArray, margin: int) -> tuple[int, int, int, int] | None:
        """Image rows v0:v1 and columns u0:u1 covering the projection of some points."""
        uvz = self.project(corners)
        if np.any(uvz[:, 2] <= 0):
            return None
        p = self.params
        u0 = max(int(math.floor(uvz[:, 0].min())) - margin, 0)
        u1 = min(int(math.ceil(uvz[:, 0].max())) + margin + 1, p.width)
        v0 = max(int(math.floor(uvz[:, 1].min())) - margin, 0)
        v1 = min(int(math.ceil(uvz[:, 1].max())) + margin + 1, p.height)
        if u0 >= u1 or v0 >= v1:
            return None
        return v0, v1, u0, u1

    # ------------------------------------------------------------------ render
    def render(
        self,
        field: HeightField,
        albedo_bgr: tuple[int, int, int],
        printed_outline: FloatArray | None,
        pin: PinPose | None = None,
        overlay: Overlay | None = None,
    ) -> tuple[UInt8Array, UInt16Array]:
        """One frame: colour (H, W, 3) uint8 BGR and depth (H, W) uint16 millimetres
        (0 = no data) of the dough ``field`` on the sheet with ``printed_outline`` (base
        xy polygon, N x 2) and, when given, the ``pin`` and what ``overlay`` draws into
        the ideal depth (m) and colour (it returns the image box it touched)."""
        h = np.asarray(field.h)
        extent = _extent(h) if h.ndim == 2 else None
        if extent is None:
            raise RenderError("the height field must be a finite 2-D array")
        albedo = _bgr(albedo_bgr, "albedo_bgr")
        sheet = self._sheet_with_outline(printed_outline)
        depth, canvas = self._canvas(sheet)
        color = canvas
        boxes = []
        dough_box = self._draw_dough(field, extent, albedo, depth, color)
        if dough_box is not None:
            boxes.append(dough_box)
        if pin is not None:
            pin_box = self._draw_pin(pin, depth, color)
            if pin_box is not None:
                boxes.append(pin_box)
        if overlay is not None and (overlay_box := overlay(depth, color)) is not None:
            boxes.append(overlay_box)
        if self.params.blur_sigma_px > 0:
            color = self._blurred(canvas, printed_outline, boxes)
        if self._noise is None:
            depth_mm: UInt16Array = np.rint(depth * 1000.0).astype(np.uint16)
        else:
            color, depth_mm = self._noise.color_frame(color), self._noise.depth_frame(depth, boxes)
        # the colour canvas is the frame itself without the blur
        self._drawn = (boxes, depth, None if color is canvas else (sheet, canvas))
        return color, depth_mm

    def _canvas(self, sheet: UInt8Array) -> tuple[np.ndarray, UInt8Array]:
        """The plate's ideal depth and the empty ``sheet`` to draw a frame into: the last
        frame's buffers with the boxes it drew into put back where it left them to
        the camera, fresh copies otherwise (a full-frame copy costs more)."""
        drawn, self._drawn = self._drawn, None  # a frame that fails leaves nothing
        if drawn is None:
            return self._plate_depth.copy(), sheet.copy()
        boxes, depth, last = drawn
        reuse = last is not None and last[0] is sheet
        color = last[1] if last is not None and reuse else sheet.copy()
        for v0, v1, u0, u1 in boxes:
            depth[v0:v1, u0:u1] = self._plate_depth[v0:v1, u0:u1]
            if reuse:
                color[v0:v1, u0:u1] = sheet[v0:v1, u0:u1]
        return depth, color

    def _blurred(
        self, color: UInt8Array, outline: FloatArray | None, boxes: list[tuple[int, int, int, int]]
    ) -> UInt8Array:
        """The lens blur of ``color``: the blurred sheet (cached with the sheet) outside the
        boxes drawn into, a blur of the boxes and the kernel's reach around them inside.

        OpenCV's 8-bit Gaussian blur is bit-exact and each output pixel depends only on
        the input within the kernel radius, so this is the blur of the whole frame."""
        sigma = self.params.blur_sigma_px
        key = (self._background[0] if self._background else b"", sigma)
        if self._blurred_sheet is None or self._blurred_sheet[0] != key:
            sheet = self._sheet_with_outline(outline)
            self._blurred_sheet = (key, np.asarray(cv2.GaussianBlur(sheet, (0, 0), sigma)))
        out = self._blurred_sheet[1].copy()
        if not boxes:
            return out
        reach = math.ceil(4.0 * sigma) + 1  # beyond OpenCV's kernel radius for 8-bit images
        height, width = color.shape[:2]
        v0 = min(b[0] for b in boxes)
        v1 = max(b[1] for b in boxes)
        u0 = min(b[2] for b in boxes)
        u1 = max(b[3] for b in boxes)
        # Output rows/columns the drawing changes, then the input they read.
        a0, a1 = max(v0 - reach, 0), min(v1 + reach, height)
        b0, b1 = max(u0 - reach, 0), min(u1 + reach, width)
        c0, c1 = max(a0 - reach, 0), min(a1 + reach, height)
        d0, d1 = max(b0 - reach, 0), min(b1 + reach, width)
        part = cv2.GaussianBlur(np.ascontiguousarray(color[c0:c1, d0:d1]), (0, 0), sigma)
        out[a0:a1, b0:b1] = part[a0 - c0 : a1 - c0, b0 - d0 : b1 - d0]
        return out

    def _sheet_with_outline(self, outline: FloatArray | None) -> UInt8Array:
        """The empty sheet with the printed outline (cached for the last outline)."""
        poly = np.zeros((0, 2)) if outline is None else np.asarray(outline, dtype=np.float64)
        if poly.ndim != 2 or poly.shape[1] != 2 or not np.all(np.isfinite(poly)):
            raise RenderError("printed_outline must be a finite N x 2 array of base xy (m)")
        key = poly.tobytes()
        if self._background is not None and self._background[0] == key:
            return self._background[1]
        p = self.params
        ink = np.zeros((p.height, p.width), np.uint8)
        if len(poly) >= 2:
            uvz = self.project(np.column_stack([poly, np.zeros(len(poly))]))
            width_px = p.outline_width_m * 0.5 * (p.fx + p.fy) / float(np.median(uvz[:, 2]))
            pts = np.rint(uvz[:, :2] * 16.0).astype(np.int32).reshape(-1, 1, 2)
            cv2.polylines(ink, [pts], True, 255, max(1, round(width_px)), cv2.LINE_AA, 4)
            if width_px < 1.0:  # thinner than a pixel: draw it fainter
                ink = (ink * width_px).astype(np.uint8)
        alpha = ink.astype(F32)[..., None] / 255.0
        sheet = self._sheet.astype(F32) * (1.0 - alpha) + self._ink.astype(F32) * alpha
        image = np.clip(np.rint(sheet), 0, 255).astype(np.uint8)
        self._background = (key, image)
        return image

    def _draw_dough(
        self,
        field: HeightField,
        extent: tuple[int, int, int, int, float],
        albedo: FloatArray,
        depth: Float32Array,
        color: UInt8Array,
    ) -> tuple[int, int, int, int] | None:
        """Ray-cast the height field (its ``extent``, from :func:`_extent`) into
        ``depth`` and ``color`` in place; returns the image box it touched."""
        first_row, last_row, first_col, last_col, top = extent
        if last_row < 0:
            return None
        ny, nx = field.shape
        cell, (ox, oy) = field.cell, field.origin
        pad = 2 + math.ceil(self._shadow_length(top) / cell)  # open ground around it
        i0, i1 = max(first_row - pad, 0), min(last_row + pad + 1, ny)
        j0, j1 = max(first_col - pad, 0), min(last_col + pad + 1, nx)
        sub = np.ascontiguousarray(field.h[i0:i1, j0:j1], dtype=F32)
        x0, x1 = ox + (j0 - 0.5) * cell, ox + (j1 - 0.5) * cell
        y0, y1 = oy + (i0 - 0.5) * cell, oy + (i1 - 0.5) * cell
        corners = np.array([[x, y, z] for x in (x0, x1) for y in (y0, y1) for z in (0.0, top)])
        box = self._pixel_box(corners, margin=self._artefact_margin(top))
        if box is None:
            return None
        v0, v1, u0, u1 = box
        win = np.s_[v0:v1, u0:u1]
        gx0 = (self._plate_x[win] - F32(ox)) / F32(cell) - F32(j0)
        gy0 = (self._plate_y[win] - F32(oy)) / F32(cell) - F32(i0)
        kx = self._slope_x[win] / F32(cell)
        ky = self._slope_y[win] / F32(cell)
        z = _first_hit(sub, gx0, gy0, kx, ky, top)
        depth[win] = self._plate_depth[win] + z * self._depth_per_z[win]

        shade = self._shade_grid(sub, cell, top)
        mx, my = _grid_at(gx0, gy0, kx, ky, z)
        lit = cv2.remap(
            shade, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=1.0
        )
        _paint(color[win], z, F32(self.params.opaque_m), albedo.astype(F32), lit)
        return box

    def _shadow_length(self, rise: float) -> float:
        """How far (m) a shadow reaches from an object ``rise`` high (0 without shadows)."""
        lx, ly, lz = self._light
        lowest = math.atan2(lz, math.hypot(lx, ly)) - math.radians(self.params.light_size_deg) / 2
        if not self.params.cast_shadows or lowest >= math.pi / 2 - 1e-6:
            return 0.0
        return rise / math.tan(max(lowest, math.radians(5.0)))

    def _artefact_margin(self, rise: float) -> int:
        """Pixels around a raised object that the stereo shadow and flying pixels reach."""
        p = self.params
        plate = self._plate_far
        near = max(plate - rise, 1e-3)
        return 3 + math.ceil(p.fx * p.baseline_m * (1.0 / near - 1.0 / plate))

    def _shade_grid(self, h: Float32Array, cell: float, top: float) -> Float32Array:
        """Lambertian shading of the height-field normals with cast shadows, 1 on flat
        open ground."""
        gy, gx = np.gradient(h, cell)
        lx, ly, lz = self._light
        cosine = (lz - gx * lx - gy * ly) / np.sqrt(1.0 + gx * gx + gy * gy)
        direct = np.maximum(cosine, 0.0) * self._light_visible(h, cell, top)
        a = self.params.ambient
        shade = (a + (1.0 - a) * direct) / self._flat_shade
        return shade.astype(F32)

    def _light_visible(self, h: Float32Array, cell: float, top: float) -> Float32Array:
        """Share of the light (a disc ``light_size_deg`` across) each cell sees: march
        toward the light for the steepest rise of the surface, the horizon, and
        compare its elevation with the light's."""
        reach = self._shadow_length(top)
        steps = math.ceil(reach / max(cell, _SHADOW_STEP_M))
        if steps == 0:
            return np.ones_like(h)
        lx, ly, lz = self._light
        horizontal = math.hypot(lx, ly)
        size = (h.shape[1], h.shape[0])
        flags = cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP
        horizon = np.zeros(h.shape, F32)  # tangent of the horizon's elevation
        for k in range(1, steps + 1):
            s = reach * k / steps
            shift = np.array(
                [[1, 0, lx / horizontal * s / cell], [0, 1, ly / horizontal * s / cell]]
            )
            ahead = cv2.warpAffine(h, shift, size, flags=flags, borderMode=cv2.BORDER_CONSTANT)
            _raise_horizon(horizon, ahead, h, F32(s))
        elevation = math.atan2(lz, horizontal)
        size_rad = max(math.radians(self.params.light_size_deg), 1e-6)
        share = (elevation - np.arctan(horizon)) / F32(size_rad) + F32(0.5)
        return np.clip(share, 0.0, 1.0).astype(F32)

    def _draw_pin(
        self, pin: PinPose, depth: Float32Array, color: UInt8Array
    ) -> tuple[int, int, int, int] | None:
        """Ray-cast the pin (a finite cylinder) over what is already drawn."""
        if self._pin is None or self._pin[0] != pin:  # the pin parks in one pose
            self._pin = (pin, self._pin_image(pin))
        image = self._pin[1]
        if image is None:
            return None
        box, on_pin, t, steel = image
        v0, v1, u0, u1 = box
        _in_front(on_pin, t, steel, depth[v0:v1, u0:u1], color[v0:v1, u0:u1])
        return box

    def _pin_image(self, pin: PinPose) -> _PinImage | None:
        """The pin alone: its image box, the pixels whose ray meets it, the ray
        parameter (z-depth) there and its shaded colour."""
        centre = np.asarray(pin.centre, dtype=np.float64)
        axis = np.asarray(pin.axis, dtype=np.float64)
        if centre.shape != (3,) or axis.shape != (3,) or np.linalg.norm(axis) == 0:
            raise RenderError("pin centre and axis must be 3-vectors, the axis non-zero")
        axis = axis / np.linalg.norm(axis)
        radius, half = pin.radius, 0.5 * pin.length
        extent = half * np.abs(axis) + radius * np.sqrt(np.maximum(1.0 - axis * axis, 0.0))
        corners = np.array(
            [centre + extent * (2.0 * np.array(s) - 1.0) for s in np.ndindex(2, 2, 2)]
        )
        box = self._pixel_box(corners, margin=self._artefact_margin(float(corners[:, 2].max())))
        if box is None:
            return None
        v0, v1, u0, u1 = box
        d = self._rays[:, v0:v1, u0:u1].astype(np.float64)
        w = self._centre - centre
        d_axis = np.tensordot(axis, d, 1)
        d_perp = d - axis[:, None, None] * d_axis
        w_perp = w - axis * float(w @ axis)
        a = np.einsum("ihw,ihw->hw", d_perp, d_perp)
        b = 2.0 * np.tensordot(w_perp, d_perp, 1)
        c = float(w_perp @ w_perp) - radius * radius
        disc = b * b - 4.0 * a * c
        t = (-b - np.sqrt(np.maximum(disc, 0.0))) / (2.0 * a)
        along = float(w @ axis) + t * d_axis
        on_pin = (disc >= 0) & (t > 0) & (np.abs(along) <= half)
        normal = (w[:, None, None] + t * d - axis[:, None, None] * along) / radius
        a_ = self.params.ambient
        lit = (a_ + (1.0 - a_) * np.maximum(np.tensordot(self._light, normal, 1), 0.0)) / (
            self._flat_shade
        )
        steel = np.clip(np.rint(self._steel * lit[..., None]), 0, 255).astype(np.uint8)
        return box, on_pin, t, steel


@njit(cache=True, nogil=True)
def _extent(h: FloatArray) -> tuple[int, int, int, int, float] | None:
    """The first and last rows and columns of the cells of ``h`` above 0 (-1 without)
    and its highest cell; None if a cell is not finite."""
    first_row = last_row = first_col = last_col = -1
    top = -np.inf
    for i in range(h.shape[0]):
        row = h[i]
        high, above, bad = -np.inf, 0, False
        for j in range(row.size):  # no early exit: the loop vectorises
            high = max(high, row[j])
            above += row[j] > 0
            bad |= row[j] - row[j] != 0  # inf - inf and NaN are NaN
        if bad:
            return None
        top = max(top, high)
        if above:
            first_row = i if first_row < 0 else first_row
            last_row = i
            j = 0
            while not row[j] > 0:
                j += 1
            first_col = j if first_col < 0 else min(first_col, j)
            j = row.size - 1
            while not row[j] > 0:
                j -= 1
            last_col = max(last_col, j)
    return first_row, last_row, first_col, last_col, float(top)


@njit(cache=True, nogil=True, error_model="numpy")  # x / 0 is inf or NaN as in numpy
def _paint(
    color: UInt8Array, z: Float32Array, opaque: np.float32, albedo: Float32Array, lit: np.ndarray
) -> None:
    """The dough over ``color`` (in place): its ``albedo`` with opacity z / opaque
    (clipped to 0..1), shaded by ``lit``, rounded half to even and clipped to 0..255 in
    float32 (NaN, from 0 / 0, to 0 as numpy's cast gives)."""
    one, top, shift = np.float32(1.0), np.float32(255.0), np.float32(2.0**23)
    for i in range(z.shape[0]):
        for j in range(z.shape[1]):
            alpha = z[i, j] / opaque
            for c in range(3):
                if alpha != alpha:
                    color[i, j, c] = 0
                    continue
                a = min(max(alpha, np.float32(0.0)), one)
                shaded = (np.float32(color[i, j, c]) * (one - a) + albedo[c] * a) * lit[i, j]
                shaded = min(max(shaded, np.float32(0.0)), top)
                color[i, j, c] = np.uint8((shaded + shift) - shift)


@njit(cache=True, nogil=True)
def _raise_horizon(
    horizon: Float32Array, ahead: np.ndarray, h: Float32Array, s: np.float32
) -> None:
    """``horizon = max(horizon, (ahead - h) / s)`` in place, NaN kept as np.maximum
    keeps it."""
    for i in range(h.shape[0]):
        for j in range(h.shape[1]):
            rise = (ahead[i, j] - h[i, j]) / s
            if not rise <= horizon[i, j] and horizon[i, j] == horizon[i, j]:
                horizon[i, j] = rise


@njit(cache=True, nogil=True)
def _in_front(
    on_pin: npt.NDArray[np.bool_],
    t: FloatArray,
    steel: UInt8Array,
    depth: Float32Array,
    color: UInt8Array,
) -> None:
    """The pin's depth ``t`` and colour over ``depth`` and ``color`` (in place) where it
    is nearer than what they show."""
    for i in range(t.shape[0]):
        for j in range(t.shape[1]):
            if on_pin[i, j] and t[i, j] < depth[i, j]:
                depth[i, j] = np.float32(t[i, j])
                color[i, j] = steel[i, j]


def _first_hit(
    h: Float32Array,
    gx0: Float32Array,
    gy0: Float32Array,
    kx: Float32Array,
    ky: Float32Array,
    top: float,
) -> Float32Array:
    """Height where each ray first meets the surface, marching down from ``top``.

    The ray through a pixel is at grid position (gx0 + z kx, gy0 + z ky) at height z.
    Levels are close enough that a ray moves at most half a cell between two, the first
    level below the surface brackets the hit, and two regula-falsi steps refine it.
    """

    def sample(z: Float32Array) -> Float32Array:
        """The surface height under every ray at its height ``z``."""
        mx, my = _grid_at(gx0, gy0, kx, ky, z)
        sampled = cv2.remap(h, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
        return np.asarray(sampled, F32)

    slope = float(max(np.abs(kx).max(), np.abs(ky).max()))
    levels = int(min(max(math.ceil(2.0 * top * slope), 4), 64))
    z_hi = np.full(gx0.shape, top, F32)
    f_hi = sample(z_hi) - F32(top)
    z_lo = np.zeros(gx0.shape, F32)
    f_lo = np.zeros(gx0.shape, F32)
    found = f_hi >= 0  # the ray touches the very top
    np.copyto(z_lo, F32(top), where=found)
    np.copyto(f_lo, f_hi, where=found)
    for k in range(1, levels + 1):
        z = np.full(gx0.shape, top * (1.0 - k / levels), F32)
        if _bracket(sample(z), z, found, z_lo, f_lo, z_hi, f_hi):
            break
    for _ in range(2):
        z_try = _false_position(z_lo, f_lo, z_hi, f_hi)
        _bracket(sample(z_try), z_try, np.zeros(gx0.shape, np.bool_), z_lo, f_lo, z_hi, f_hi)
    return z_try


@njit(cache=True, nogil=True)
def _grid_at(
    gx0: Float32Array, gy0: Float32Array, kx: Float32Array, ky: Float32Array, z: Float32Array
) -> tuple[Float32Array, Float32Array]:
    """Grid position (gx0 + z kx, gy0 + z ky) of every ray at its height ``z``."""
    mx, my = np.empty_like(gx0), np.empty_like(gy0)
    for i in range(gx0.shape[0]):
        for j in range(gx0.shape[1]):
            mx[i, j] = gx0[i, j] + z[i, j] * kx[i, j]
            my[i, j] = gy0[i, j] + z[i, j] * ky[i, j]
    return mx, my


@njit(cache=True, nogil=True)
def _bracket(
    sampled: Float32Array,
    z: Float32Array,
    found: np.ndarray,
    z_lo: Float32Array,
    f_lo: Float32Array,
    z_hi: Float32Array,
    f_hi: Float32Array,
) -> bool:
    """Every ray not ``found`` yet with its gap ``sampled - z`` at height ``z``: at or
    below the surface it is found, (z, gap) its lower end, above it (z, gap) its upper
    end (in place); whether every ray is found."""
    done = True
    for i in range(z.shape[0]):
        for j in range(z.shape[1]):
            if found[i, j]:
                continue
            f = sampled[i, j] - z[i, j]
            if f >= 0:
                found[i, j] = True
                z_lo[i, j], f_lo[i, j] = z[i, j], f
            else:
                done = False
                z_hi[i, j], f_hi[i, j] = z[i, j], f
    return done


@njit(cache=True, nogil=True)
def _false_position(
    z_lo: Float32Array, f_lo: Float32Array, z_hi: Float32Array, f_hi: Float32Array
) -> Float32Array:
    """The regula-falsi height of every bracket (its lower end where the gaps do not
    bracket a hit)."""
    z = z_lo.copy()
    for i in range(z.shape[0]):
        for j in range(z.shape[1]):
            span = f_lo[i, j] - f_hi[i, j]
            if span > 0:
                z[i, j] = z_hi[i, j] + (z_lo[i, j] - z_hi[i, j]) * (-f_hi[i, j]) / span
    return z
