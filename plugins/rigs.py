"""Built-in rig calibrations: ``pinhole`` (intrinsics + extrinsic) and ``original``
(the paper's affine pixel map and hand-eye transform)."""

from __future__ import annotations

from dataclasses import dataclass

from dough_framework import hookimpl
from dough_framework.context import RunContext
from dough_framework.errors import ConfigError
from dough_framework.perception.rig import (
    ORIGINAL_CLOUD_TO_BASE,
    ORIGINAL_PIXEL_TO_CLOUD,
    ORIGINAL_PLATE_DEPTH,
    ORIGINAL_Z_CORRECTION,
    AffineRig,
    PinholeRig,
)
from dough_framework.registry import Params, Register
from dough_framework.validation import bounded


@dataclass
class PinholeRigParams(Params):
    """Pinhole calibration. The frame's intrinsics and ``camera_to_base`` win when the
    sensor provides them, unless ``override_frame``; unset values fall back to the
    original rig's calibration read as a pinhole. ``camera_to_base``: 16 numbers,
    row-major 4x4 (camera optical frame -> base). ``depth_scale``: metres per unit."""

    name: str = "pinhole"
    fx: float | None = bounded(None, gt=0.0)
    fy: float | None = bounded(None, gt=0.0)
    cx: float | None = None
    cy: float | None = None
    depth_scale: float | None = bounded(None, gt=0.0)
    camera_to_base: list[float] | None = bounded(None, length=16)
    override_frame: bool = False


@dataclass
class OriginalRigParams(Params):
    """The original rig: ``pixel_to_cloud`` = (a, b, c, d) with ``x = a*u + b``,
    ``y = c*v + d`` (cloud frame, at ``plate_depth_m``), the hand-eye
    ``cloud_to_base`` (16 numbers, row-major) and the z correction on its translation."""

    name: str = "original"
    pixel_to_cloud: list[float] = bounded(factory=lambda: list(ORIGINAL_PIXEL_TO_CLOUD), length=4)
    cloud_to_base: list[float] = bounded(factory=lambda: list(ORIGINAL_CLOUD_TO_BASE), length=16)
    z_correction_m: float = ORIGINAL_Z_CORRECTION
    plate_depth_m: float = bounded(ORIGINAL_PLATE_DEPTH, gt=0.0)
    depth_scale: float = bounded(0.001, gt=0.0)


def make_pinhole(params: PinholeRigParams, ctx: RunContext) -> PinholeRig:
    """Pinhole camera model: pixel rays meet the plate plane z = 0."""
    k = [v for v in (params.fx, params.fy, params.cx, params.cy) if v is not None]
    if 0 < len(k) < 4:
        raise ConfigError("rig pinhole: give all of fx, fy, cx, cy or none of them")
    return PinholeRig(
        intrinsics=(k[0], k[1], k[2], k[3]) if k else None,
        depth_scale=params.depth_scale,
        camera_to_base=params.camera_to_base,
        override_frame=params.override_frame,
    )


def make_original(params: OriginalRigParams, ctx: RunContext) -> AffineRig:
    """The original rig's affine pixel map and hand-eye calibration."""
    return AffineRig(
        pixel_to_cloud=params.pixel_to_cloud,
        cloud_to_base=params.cloud_to_base,
        z_correction=params.z_correction_m,
        plate_depth=params.plate_depth_m,
        depth_scale=params.depth_scale,
    )


@hookimpl
def dough_register_rigs(register: Register) -> None:
    register("pinhole", make_pinhole, config=PinholeRigParams)
    register("original", make_original, config=OriginalRigParams)
