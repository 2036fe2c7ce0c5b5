"""The perception pipeline the kernel calls: ``observe(frame)`` and ``evaluate(obs,
target)``. It only sees frames and a rig calibration, never where frames come from."""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt
from numba import njit

from dough_framework.errors import ConfigError, PerceptionError
from dough_framework.perception import metrics
from dough_framework.perception.cloud import crop, downsample
from dough_framework.perception.params import PerceptionParams
from dough_framework.perception.polygons import ccw, offset, rasterize
from dough_framework.perception.rig import Rig, check_frame_images, plate_roi
from dough_framework.perception.segmentation import Segmentation, segment
from dough_framework.types import BoolArray, FloatArray, Frame, Metrics, Observation, Target

IOU_MODES = ("metric", "pixel")
#: A fragment is dough when at least this share of its cloud points stand
#: ``min_dough_height_m`` above the plate (a print's depth noise gives almost none).
SOLID_FRACTION = 0.1
#: At most about this many cloud points are looked at for that share (evenly strided).
SOLID_SAMPLES = 4000


class NoDough(PerceptionError):
    """A frame without dough: no saturated region, or (with depth) only flat ones."""


@dataclass
class _TargetCache:
    """What evaluation needs of one target, computed once."""

    target: Target
    origin: FloatArray
    size: int
    grid: BoolArray
    disc: FloatArray


class Perception:
    """Segmentation, cloud and metrics for one rig calibration and parameter set."""

    def __init__(self, rig: Rig, params: PerceptionParams) -> None:
        if params.iou_mode not in IOU_MODES:
            raise ConfigError(
                f"perception.iou_mode must be one of {', '.join(IOU_MODES)}, "
                f"got {params.iou_mode!r}"
            )
        if any(lo >= hi for lo, hi in zip(params.crop_min, params.crop_max, strict=True)):
            raise ConfigError("perception.crop_min/crop_max must be [x, y, z] with min < max")
        self.rig = rig
        self.params = params
        self._cache: _TargetCache | None = None

    # ------------------------------------------------------------------ observe
    def segment(self, frame: Frame) -> Segmentation:
        """Dough fragments of the frame inside the workspace crop (largest first)."""
        check_frame_images(frame)
        p = self.params
        return segment(frame.color, plate_roi(self.rig, frame, p.crop_min, p.crop_max), p)

    def observe(self, frame: Frame, need_cloud: bool = True) -> Observation:
        """Everything perception extracts from ``frame``.

        Raises :class:`NoDough` for frames without dough (no saturated region, or with
        depth only flat ones: a print is not dough), PerceptionError for frames without
        usable depth (unless ``need_cloud`` is False: then a frame without depth gets an
        empty cloud) or whose cloud is empty after filtering.
        """
        p = self.params
        seg = self.segment(frame)
        areas = self._areas_m2(seg, frame)
        keep = [i for i, a in enumerate(areas) if a >= p.min_fragment_area_m2]
        if not keep:
            raise NoDough(
                f"no dough in frame {frame.index}: no saturated blob of at least "
                f"{p.min_fragment_area_m2 * 1e6:.0f} mm^2 inside the workspace crop "
                "(check the dough is in view, the lighting and perception.seg_*)"
            )
        labels = seg.labels(keep)
        has_depth = frame.depth is not None or frame.points_camera is not None
        cloud: FloatArray = np.zeros((0, 3))
        if need_cloud or has_depth:
            box = self._box_cloud(frame, labels > 0, [seg.contours[i] for i in keep])
            solid = self._solid(box, labels, len(keep), frame)
            if not all(solid):
                flat = len(solid) - sum(solid)
                keep = [i for i, ok in zip(keep, solid, strict=True) if ok]
                if not keep:
                    raise NoDough(
                        f"no dough in frame {frame.index}: {flat} saturated region(s), all "
                        f"flat (lower than perception.min_dough_height_m = "
                        f"{p.min_dough_height_m * 1000:.1f} mm: a print or a stain, not dough)"
                    )
                labels = seg.labels(keep)
                box = self._box_cloud(frame, labels > 0, [seg.contours[i] for i in keep])
            cloud = self._cloud(frame, box)
        outline = ccw(self.rig.pixel_to_plate(_outline_px(seg.contours[keep[0]]), frame))
        return Observation(
            frame_index=frame.index,
            stamp=frame.stamp,
            mask=labels == 1,
            labels=labels,
            n_fragments=len(keep),
            outline=outline,
            cloud=cloud,
            fragment_areas_m2=[areas[i] for i in keep],
        )

    def _areas_m2(self, seg: Segmentation, frame: Frame) -> list[float]:
        """Pixel count times the plate area of one pixel at each fragment's centre."""
        if seg.n_fragments == 0:
            return []
        centres = np.array([c.mean(axis=0) for c in seg.contours], dtype=np.float64)
        probe = np.concatenate([centres, centres + [1.0, 0.0], centres + [0.0, 1.0]])
        xy = self.rig.pixel_to_plate(probe, frame).reshape(3, -1, 2)
        du, dv = xy[1] - xy[0], xy[2] - xy[0]
        per_px = np.abs(du[:, 0] * dv[:, 1] - du[:, 1] * dv[:, 0])
        return [float(a * s) for a, s in zip(seg.areas_px, per_px, strict=True)]

    def _box_cloud(
        self, frame: Frame, dough: BoolArray, contours: list[npt.NDArray[np.int32]]
    ) -> FloatArray:
        """The raw cloud seen through the (dilated) dough mask, inside the crop box
        (``contours``: the mask's fragments', whose bounding box is the mask's)."""
        p = self.params
        if p.cloud_over_mask:
            m = p.cloud_mask_margin_px
            corners = np.concatenate(contours)
            (x0, y0), (x1, y1) = np.maximum(corners.min(axis=0) - m, 0), corners.max(axis=0) + m + 1
            pixels = np.zeros_like(dough)  # the dilation is empty farther than m out
            near = cv2.dilate(
                dough[y0:y1, x0:x1].view(np.uint8), np.ones((2 * m + 1,) * 2, np.uint8)
            )
            pixels[y0:y1, x0:x1] = near > 0
        else:
            pixels = plate_roi(self.rig, frame, p.crop_min, p.crop_max)
        return crop(self.rig.cloud_base(frame, pixels), p, min_z=-math.inf)

    def _solid(
        self, box: FloatArray, labels: npt.NDArray[np.int32], n: int, frame: Frame
    ) -> list[bool]:
        """Per fragment: False when its cloud points are flat, fewer than
        :data:`SOLID_FRACTION` of them at least ``min_dough_height_m`` above the plate
        (a fragment without depth points counts as solid: no evidence)."""
        min_h = self.params.min_dough_height_m
        if min_h <= 0 or len(box) == 0:
            return [True] * n
        box = box[:: max(1, len(box) // SOLID_SAMPLES)]  # a share needs no more points
        uv = self.rig.plate_to_pixel(box[:, :2], frame)
        seen, tall = _count_high(uv, box[:, 2], labels, min_h, n)
        return [bool(seen[k] == 0 or tall[k] >= SOLID_FRACTION * seen[k]) for k in range(1, n + 1)]

    def _cloud(self, frame: Frame, box: FloatArray) -> FloatArray:
        p = self.params
        cloud = downsample(crop(box, p), p)  # box is inside the crop box: this drops the plate
        if len(cloud) == 0:
            raise PerceptionError(
                f"empty cloud after filtering in frame {frame.index}: no dough point "
                f"{p.plate_height_m * 1000:.0f} mm above the plate inside the crop box "
                "(check the depth image and the rig's extrinsic)"
            )
        return cloud

    # ------------------------------------------------------------------ evaluate
    def evaluate(self, obs: Observation, target: Target) -> Metrics:
        """IoU (metric grid and pixels), max height and Chamfer distance to the target.

        Heights and Chamfer distance are NaN for an observation without a cloud;
        ``iou_px`` is NaN when the target has no pixel mask.
        """
        p = self.params
        cache = self._target_cache(target)
        dough = rasterize(obs.outline, cache.origin, p.iou_cell_m, cache.size)
        iou_metric = metrics.iou_masks(dough, cache.grid)
        iou_px = math.nan if target.mask_px is None else metrics.iou_masks(obs.mask, target.mask_px)
        if p.iou_mode == "pixel" and math.isnan(iou_px):
            raise PerceptionError(
                f"target {target.name!r} has no pixel mask: use perception.iou_mode=metric"
            )
        has_cloud = len(obs.cloud) > 0
        return Metrics(
            iou=iou_metric if p.iou_mode == "metric" else iou_px,
            iou_px=iou_px,
            max_height=metrics.max_height(obs.cloud) if has_cloud else math.nan,
            chamfer=metrics.chamfer(obs.cloud, cache.disc) if has_cloud else math.nan,
            dough_area_m2=obs.fragment_areas_m2[0] if obs.fragment_areas_m2 else 0.0,
            n_fragments=obs.n_fragments,
        )

    def _target_cache(self, target: Target) -> _TargetCache:
        if self._cache is None or self._cache.target is not target:
            p = self.params
            origin, size = metrics.grid_origin(target.center, p.iou_cell_m, p.iou_half_size_m)
            disc = metrics.disc_points(target.outline, p.chamfer_spacing_m)
            self._cache = _TargetCache(
                target=target,
                origin=origin,
                size=size,
                grid=rasterize(target.outline, origin, p.iou_cell_m, size),
                disc=disc,
            )
        return self._cache


@njit(cache=True, nogil=True)
def _count_high(
    uv: FloatArray, z: FloatArray, labels: npt.NDArray[np.int32], min_h: float, n: int
) -> tuple[npt.NDArray[np.int64], FloatArray]:  # pragma: no cover (compiled)
    """Per label 0..n: how many points fall on its pixels (``uv`` rounded half to even)
    and how many of those stand at least ``min_h`` high."""
    h, w = labels.shape
    seen = np.zeros(n + 1, np.int64)
    tall = np.zeros(n + 1)
    for i in range(len(z)):
        u, v = np.rint(uv[i, 0]), np.rint(uv[i, 1])
        if 0 <= u < w and 0 <= v < h:  # NaN and out-of-range pixels are outside
            label = labels[int(v), int(u)]
            seen[label] += 1
            tall[label] += z[i] >= min_h
    return seen, tall


def _outline_px(contour: npt.NDArray[np.int32]) -> FloatArray:
    """A fragment's outline in pixels on the true boundary (half a pixel outside the
    boundary-pixel centres); tiny contours become their pixels' convex hull."""
    pts = contour.astype(np.float64)
    if len(pts) >= 3:
        return offset(pts, 0.5)
    corners = pts[:, None, :] + np.array([[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]])
    hull = cv2.convexHull(corners.reshape(-1, 2).astype(np.float32))
    return hull.reshape(-1, 2).astype(np.float64)
