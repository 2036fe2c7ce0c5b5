"""Target shapes: the printed circle of the paper, an ellipse, any mask image.

Each shape has a params dataclass (the Hydra node of its ``target`` plugin) and
becomes a :class:`~dough_framework.types.Target` with a counter-clockwise base-frame
outline and a pixel mask in the frame it was found in. ``design_outline(params)`` is
the outline as designed (what a simulated rig prints on its sheet).

Detection works inside the workspace crop (``perception`` config). A circle is found
with ``HoughCircles`` (the original's parameters; largest circle kept); when the dough
hides too much of the outline for Hough, a circle is fitted to the edge pixels that
are not dough. An ellipse is fitted (``fitEllipse``) to those edge pixels.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from dough_framework.errors import ConfigError, PerceptionError
from dough_framework.geometry import polygon_centroid, polygon_signed_area
from dough_framework.perception.params import PerceptionParams
from dough_framework.perception.polygons import ccw, fill, offset
from dough_framework.perception.rig import Rig, check_frame_images, plate_roi, target_center
from dough_framework.perception.segmentation import segment
from dough_framework.registry import Params
from dough_framework.types import BoolArray, FloatArray, Frame, Target
from dough_framework.validation import bounded

INCH = 0.0254
#: Vertices of a circle or ellipse outline.
N_VERTICES = 180
#: Edge pixels closer than this to dough are ignored when fitting an outline (px).
DOUGH_MARGIN_PX = 3
#: Robust fits: iterations and the residual (px) beyond which an edge pixel is dropped.
FIT_ITERATIONS = 4
FIT_RESIDUAL_PX = 3.0
#: A detected outline must lie (this fraction of its perimeter) inside the workspace.
MIN_INSIDE = 0.9


@dataclass
class CircleTargetParams(Params):
    """A printed circle of ``diameter_in`` inches centred at ``center_m`` (base xy).

    ``detect``: find it in the first frame (Hough, the original's parameters) instead
    of trusting the design. ``hough_*``: ``cv2.HoughCircles`` parameters (radii in px).
    """

    name: str = "circle"
    diameter_in: float = bounded(4.0, gt=0.0, le=40.0)
    center_m: list[float] = bounded(factory=target_center, length=2)
    detect: bool = True
    hough_dp: float = bounded(1.0, ge=0.5, le=16.0)
    hough_min_dist: float = bounded(180.0, gt=0.0)
    hough_param1: float = bounded(50.0, gt=0.0)
    hough_param2: float = bounded(50.0, gt=0.0)
    hough_min_radius: int = bounded(40, ge=0)
    hough_max_radius: int = bounded(180, ge=0)


@dataclass
class EllipseTargetParams(Params):
    """A printed ellipse: full axes ``axes_in`` (inches), the first axis at
    ``angle_deg`` from base +x, centred at ``center_m``. ``detect``: fit it to the
    printed outline of the first frame instead of trusting the design."""

    name: str = "ellipse"
    axes_in: list[float] = bounded(factory=lambda: [4.5, 3.5], gt=0.0, le=40.0, length=2)
    angle_deg: float = 0.0
    center_m: list[float] = bounded(factory=target_center, length=2)
    detect: bool = True


@dataclass
class MaskTargetParams(Params):
    """Any shape drawn as an image file (non-zero / bright pixels inside; the largest
    blob is used). The image is a top view with columns along base +x and rows along
    base -y, ``mm_per_px`` millimetres per pixel, its centre placed at ``center_m``
    and then turned by ``angle_deg`` about it."""

    name: str = "mask"
    path: str = ""
    mm_per_px: float = bounded(1.0, gt=0.0)
    center_m: list[float] = bounded(factory=target_center, length=2)
    angle_deg: float = 0.0


TargetParams = CircleTargetParams | EllipseTargetParams | MaskTargetParams
TargetInfo = dict[str, float | list[float]]


# ----------------------------------------------------------------------- designs
def ellipse_polygon(
    center: FloatArray, semi_axes: tuple[float, float], angle: float, n: int = N_VERTICES
) -> FloatArray:
    """``n`` vertices of an ellipse, counter-clockwise (angle in radians)."""
    t = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    x, y = semi_axes[0] * np.cos(t), semi_axes[1] * np.sin(t)
    c, s = math.cos(angle), math.sin(angle)
    return np.column_stack([center[0] + c * x - s * y, center[1] + s * x + c * y])


def _center(values: list[float]) -> FloatArray:
    c = np.asarray(values, dtype=np.float64)
    if c.shape != (2,) or not np.all(np.isfinite(c)):
        raise ConfigError(f"target center_m must be two numbers [x, y] in metres, got {values}")
    return c


def design_outline(params: TargetParams) -> FloatArray:
    """The designed outline (base xy, CCW) of a circle, ellipse or mask target."""
    if isinstance(params, CircleTargetParams):
        if params.diameter_in <= 0:
            raise ConfigError(f"target diameter_in must be > 0, got {params.diameter_in}")
        r = params.diameter_in * INCH / 2
        return ellipse_polygon(_center(params.center_m), (r, r), 0.0)
    if isinstance(params, EllipseTargetParams):
        if len(params.axes_in) != 2 or min(params.axes_in) <= 0:
            raise ConfigError(f"ellipse axes_in must be two positive numbers, got {params.axes_in}")
        a, b = (x * INCH / 2 for x in params.axes_in)
        return ellipse_polygon(_center(params.center_m), (a, b), math.radians(params.angle_deg))
    if isinstance(params, MaskTargetParams):
        return _mask_outline(params)
    raise TypeError(f"no designed outline for target params {type(params).__name__}")


def _mask_outline(params: MaskTargetParams) -> FloatArray:
    path = Path(params.path)
    if not path.is_file():
        raise ConfigError(f"target mask {str(path)!r} does not exist: set target.path")
    if params.mm_per_px <= 0:
        raise ConfigError(f"target mm_per_px must be > 0, got {params.mm_per_px}")
    image = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if image is None:
        raise ConfigError(f"target mask {str(path)!r} is not an image OpenCV can read")
    contours, _ = cv2.findContours(
        (image > 127).astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE
    )
    contours = [c for c in contours if len(c) >= 3]
    if not contours:
        raise ConfigError(f"target mask {str(path)!r} has no shape (no bright pixels)")
    px = max(contours, key=cv2.contourArea).reshape(-1, 2).astype(np.float64)
    px = offset(px, 0.5)
    h, w = image.shape
    scale = params.mm_per_px / 1000.0
    local = np.column_stack([(px[:, 0] - (w - 1) / 2) * scale, -(px[:, 1] - (h - 1) / 2) * scale])
    a = math.radians(params.angle_deg)
    rot = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    return ccw(local @ rot.T + _center(params.center_m))


# ----------------------------------------------------------------------- detection
def _grey_in_roi(frame: Frame, roi: BoolArray) -> tuple[np.ndarray, tuple[int, int]]:
    """Grey image cropped to the ROI's bounding box, outside the ROI set to its median."""
    grey = cv2.cvtColor(frame.color, cv2.COLOR_BGR2GRAY)
    ys, xs = np.nonzero(roi.any(axis=1))[0], np.nonzero(roi.any(axis=0))[0]
    if len(ys) == 0:
        raise PerceptionError(
            f"frame {frame.index}: the workspace crop is not in view: check perception.crop_*"
        )
    y0, y1, x0, x1 = int(ys[0]), int(ys[-1]) + 1, int(xs[0]), int(xs[-1]) + 1
    sub = grey[y0:y1, x0:x1].copy()
    inside = roi[y0:y1, x0:x1]
    sub[~inside] = np.uint8(np.median(sub[inside]))
    return sub, (x0, y0)


def _edge_points(frame: Frame, roi: BoolArray, pp: PerceptionParams, canny: float) -> FloatArray:
    """Edge pixels (u, v) in the ROI that are not dough (the printed outline)."""
    sub, (x0, y0) = _grey_in_roi(frame, roi)
    edges = cv2.Canny(sub, canny / 2, canny) > 0
    dough = segment(frame.color, roi, pp).mask[y0 : y0 + sub.shape[0], x0 : x0 + sub.shape[1]]
    near_dough = cv2.dilate(dough.astype(np.uint8), np.ones((2 * DOUGH_MARGIN_PX + 1,) * 2)) > 0
    inner = cv2.erode(roi.astype(np.uint8), np.ones((5, 5), np.uint8))[
        y0 : y0 + sub.shape[0], x0 : x0 + sub.shape[1]
    ]
    v, u = np.nonzero(edges & ~near_dough & (inner > 0))
    return np.column_stack([u + x0, v + y0]).astype(np.float64)


def _fit_circle(points: FloatArray) -> tuple[float, float, float]:
    """Least-squares circle (Kasa) with iterative trimming of far points."""
    pts = points
    cx = cy = r = 0.0
    for _ in range(FIT_ITERATIONS):
        if len(pts) < 10:
            raise PerceptionError("too few outline pixels to fit a circle")
        a = np.column_stack([pts, np.ones(len(pts))])
        rhs = np.sum(pts**2, axis=1)
        sol, *_ = np.linalg.lstsq(a, rhs, rcond=None)
        cx, cy = sol[0] / 2, sol[1] / 2
        r = math.sqrt(max(sol[2] + cx * cx + cy * cy, 0.0))
        resid = np.abs(np.hypot(pts[:, 0] - cx, pts[:, 1] - cy) - r)
        pts = pts[resid <= max(FIT_RESIDUAL_PX, 2 * float(np.median(resid)))]
    return float(cx), float(cy), float(r)


def _inside_fraction(roi: BoolArray, u: float, v: float, r: float) -> float:
    """Fraction of the circle's perimeter that lies inside the ROI."""
    t = np.linspace(0.0, 2 * np.pi, 64, endpoint=False)
    iu = np.rint(u + r * np.cos(t)).astype(int)
    iv = np.rint(v + r * np.sin(t)).astype(int)
    h, w = roi.shape
    ok = (iu >= 0) & (iu < w) & (iv >= 0) & (iv < h)
    return float(np.count_nonzero(roi[iv[ok], iu[ok]])) / len(t)


def detect_circle(
    frame: Frame, rig: Rig, params: CircleTargetParams, pp: PerceptionParams
) -> tuple[float, float, float, str]:
    """Centre (u, v) and radius (px) of the printed circle, and how it was found."""
    roi = plate_roi(rig, frame, pp.crop_min, pp.crop_max)
    sub, (x0, y0) = _grey_in_roi(frame, roi)
    found = cv2.HoughCircles(
        sub,
        cv2.HOUGH_GRADIENT,
        dp=params.hough_dp,
        minDist=params.hough_min_dist,
        param1=params.hough_param1,
        param2=params.hough_param2,
        minRadius=params.hough_min_radius,
        maxRadius=params.hough_max_radius,
    )
    if found is not None:
        c = found[0].astype(np.float64) + [x0, y0, 0.0]
        c = c[[_inside_fraction(roi, u, v, r) >= MIN_INSIDE for u, v, r in c]]
        if len(c):
            u, v, r = c[int(np.argmax(c[:, 2]))]
            return float(u), float(v), float(r), "hough"
    try:
        u, v, r = _fit_circle(_edge_points(frame, roi, pp, params.hough_param1))
    except PerceptionError:
        u = v = r = float("nan")
    radius_ok = params.hough_min_radius <= r <= params.hough_max_radius
    if not (radius_ok and _inside_fraction(roi, u, v, r) >= MIN_INSIDE):
        raise PerceptionError(
            f"frame {frame.index}: no target circle found (radius "
            f"{params.hough_min_radius}-{params.hough_max_radius} px) in the workspace: "
            "check the sheet is in view and lit, or place the designed target without "
            "detection (dough run: target.detect=false; dough perceive: -p detect=false)"
        )
    return u, v, r, "fit"


def detect_ellipse(
    frame: Frame, rig: Rig, pp: PerceptionParams
) -> tuple[tuple[float, float], tuple[float, float], float]:
    """``cv2.fitEllipse`` result (centre, full axes, angle deg) of the printed outline."""
    roi = plate_roi(rig, frame, pp.crop_min, pp.crop_max)
    pts = _edge_points(frame, roi, pp, 50.0)
    box = None
    for _ in range(FIT_ITERATIONS):
        if len(pts) < 10:
            break
        box = cv2.fitEllipse(pts.astype(np.float32))
        (cx, cy), (w, h), ang = box
        a = math.radians(ang)
        dx, dy = pts[:, 0] - cx, pts[:, 1] - cy
        x = dx * math.cos(a) + dy * math.sin(a)
        y = -dx * math.sin(a) + dy * math.cos(a)
        rho = np.hypot(x / max(w / 2, 1e-9), y / max(h / 2, 1e-9))
        pts = pts[np.abs(rho - 1) * (w + h) / 4 <= FIT_RESIDUAL_PX]
    if box is None or min(box[1]) < 10:
        raise PerceptionError(
            f"frame {frame.index}: no target ellipse outline found in the workspace: "
            "check the sheet is in view, or place the designed target without detection "
            "(dough run: target.detect=false; dough perceive: -p detect=false)"
        )
    (cx, cy), (w, h), ang = box
    return (float(cx), float(cy)), (float(w), float(h)), float(ang)


# ----------------------------------------------------------------------- targets
def target_from_pixels(
    name: str,
    frame: Frame,
    rig: Rig,
    outline_px: FloatArray,
    params: TargetInfo,
) -> Target:
    """A Target from an outline in pixels: mapped to base xy, mask rasterised."""
    outline = ccw(rig.pixel_to_plate(outline_px, frame))
    return _target(name, frame, rig, outline, outline_px, params)


def target_from_outline(
    name: str, frame: Frame, rig: Rig, outline: FloatArray, params: TargetInfo
) -> Target:
    """A Target from a base-frame outline: its pixel mask is the projected outline."""
    return _target(name, frame, rig, ccw(outline), rig.plate_to_pixel(outline, frame), params)


def _target(
    name: str,
    frame: Frame,
    rig: Rig,
    outline: FloatArray,
    outline_px: FloatArray,
    params: TargetInfo,
) -> Target:
    h, w = check_frame_images(frame)
    if not np.all(np.isfinite(outline)) or not np.all(np.isfinite(outline_px)):
        raise PerceptionError(f"frame {frame.index}: the target does not lie on the plate")
    mask = fill((h, w), outline_px)
    area = abs(polygon_signed_area(outline))
    center = polygon_centroid(outline)
    info = dict(params)
    info["area_m2"] = area
    info["diameter_m"] = 2 * math.sqrt(area / math.pi)
    return Target(name=name, outline=outline, center=center, mask_px=mask, params=info)


def find_circle(frame: Frame, rig: Rig, params: CircleTargetParams, pp: PerceptionParams) -> Target:
    """The circle target: detected in ``frame`` or, with ``detect=False``, as designed."""
    design: TargetInfo = {"diameter_in": params.diameter_in}
    if not params.detect:
        return target_from_outline(params.name, frame, rig, design_outline(params), design)
    u, v, r, how = detect_circle(frame, rig, params, pp)
    t = np.linspace(0.0, 2 * np.pi, N_VERTICES, endpoint=False)
    px = np.column_stack([u + r * np.cos(t), v + r * np.sin(t)])
    info: TargetInfo = {
        **design,
        "center_px": [u, v],
        "radius_px": r,
        "detected_by_fit": float(how == "fit"),
    }
    return target_from_pixels(params.name, frame, rig, px, info)


def find_ellipse(
    frame: Frame, rig: Rig, params: EllipseTargetParams, pp: PerceptionParams
) -> Target:
    """The ellipse target: fitted to the printed outline or, with ``detect=False``, as
    designed."""
    design: TargetInfo = {"axes_in": list(params.axes_in)}
    if not params.detect:
        return target_from_outline(params.name, frame, rig, design_outline(params), design)
    (u, v), (aw, ah), ang = detect_ellipse(frame, rig, pp)
    px = ellipse_polygon(np.array([u, v]), (aw / 2, ah / 2), math.radians(ang))
    info = {**design, "center_px": [u, v], "axes_px": [aw, ah], "angle_px_deg": ang}
    return target_from_pixels(params.name, frame, rig, px, info)


def find_mask(frame: Frame, rig: Rig, outline: FloatArray, params: MaskTargetParams) -> Target:
    """The mask-image target placed on the plate (never detected)."""
    info: TargetInfo = {"mm_per_px": params.mm_per_px}
    return target_from_outline(params.name, frame, rig, outline, info)
