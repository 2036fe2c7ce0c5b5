"""The simulated camera's parameters (optics, mount, depth artefacts, colour), shared by
the renderer and its sensor-noise model."""

from __future__ import annotations

from dataclasses import dataclass, field

from dough_framework.perception.rig import target_center
from dough_framework.validation import bounded, check_params


@dataclass
class CameraParams:
    """The simulated D435i: optics, mount, depth artefacts and colour appearance.

    Mount: ``extrinsic`` (16 numbers, row-major camera-optical -> base 4x4) or, when
    None, a camera ``mount_height_m`` above the plate whose optical axis hits the plate
    at ``look_at`` after ``roll_deg`` about the optical axis (from the nominal u -> -y,
    v -> -x) and ``tilt_deg`` of the axis toward +v. The original rig's hand-eye
    matrix is roll -5.1 deg, tilt 1.9 deg (the notes' "95 deg roll" counts from a
    camera with u along base -x).

    Depth artefacts (D435, Intel's model): disparity noise ``disparity_sigma_px`` (the
    default 0.012 px matches the original rig's captures; Intel's nominal is 0.08) and
    quantisation ``subpixel_px`` on the depth imager (focal ``depth_fx_px`` at 640 px
    wide, scaled with ``width``; ``baseline_m``), optionally correlated over
    ``noise_corr_px`` depth pixels; blob dropouts (``dropout_fraction`` of the pixels,
    blobs of ``dropout_radius_px``); flying pixels at depth jumps above
    ``flying_edge_m`` (``flying_fraction`` of them); the stereo shadow left of raised
    edges. ``enable_noise=False`` gives the ideal frames (no noise, no artefacts).

    Colour: ``sheet_bgr`` and the material albedo are the colours of a flat surface
    under the light (``light_dir`` points toward it, ``ambient`` share); the printed
    outline is ``outline_width_m`` wide in ``outline_bgr``; ``blur_sigma_px`` lens blur;
    ``color_sigma`` Gaussian sensor noise (grey levels). Raised dough casts soft shadows
    (``cast_shadows``) from a light ``light_size_deg`` across.
    """

    width: int = bounded(640, ge=16, le=4096)
    height: int = bounded(480, ge=16, le=4096)
    fx: float = bounded(610.0, gt=0.0)
    fy: float = bounded(610.0, gt=0.0)
    cx: float = 320.0
    cy: float = 240.0
    extrinsic: list[float] | None = bounded(None, length=16)
    mount_height_m: float = bounded(0.60, gt=0.0)
    look_at: list[float] = field(default_factory=target_center)
    roll_deg: float = 0.0
    tilt_deg: float = 0.0
    depth_fx_px: float = bounded(337.0, gt=0.0)
    baseline_m: float = bounded(0.05, gt=0.0)
    disparity_sigma_px: float = bounded(0.012, ge=0.0)
    subpixel_px: float = bounded(1.0 / 32.0, ge=0.0)
    noise_corr_px: float = bounded(0.0, ge=0.0, le=64.0)
    dropout_fraction: float = bounded(0.002, ge=0.0, le=1.0)
    dropout_radius_px: float = bounded(2.0, ge=0.0, le=64.0)
    flying_edge_m: float = bounded(0.004, ge=0.0)
    flying_fraction: float = bounded(0.5, ge=0.0, le=1.0)
    stereo_shadow: bool = True
    color_sigma: float = bounded(1.0, ge=0.0)
    blur_sigma_px: float = bounded(0.5, ge=0.0, le=32.0)
    light_dir: list[float] = field(default_factory=lambda: [0.1, -0.5, 1.0])
    ambient: float = bounded(0.7, ge=0.0, le=1.0)
    sheet_bgr: list[float] = bounded(
        factory=lambda: [170.0, 174.0, 180.0], ge=0.0, le=255.0, length=3
    )
    outline_bgr: list[float] = bounded(
        factory=lambda: [25.0, 25.0, 25.0], ge=0.0, le=255.0, length=3
    )
    outline_width_m: float = bounded(0.001, ge=0.0)
    pin_bgr: list[float] = bounded(
        factory=lambda: [150.0, 152.0, 158.0], ge=0.0, le=255.0, length=3
    )
    opaque_m: float = bounded(0.0005, ge=0.0)
    cast_shadows: bool = True
    light_size_deg: float = bounded(20.0, ge=0.0, le=90.0)
    enable_noise: bool = True

    def __post_init__(self) -> None:
        check_params(self, "sensor.camera.")
