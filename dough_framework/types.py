"""Core data types shared by the kernel and every plugin.

Frames
    All coordinates are metres in the robot base frame (``wx250s/base_link``) unless a
    name says otherwise. The plate is the plane z = 0 of that frame; dough heights are
    base-frame z values. Images follow OpenCV: colour is ``(H, W, 3) uint8`` BGR, pixel
    ``(u, v)`` is (column, row).

Time
    ``stamp`` and ``time_s`` are seconds on the actuator's clock (simulated or real),
    never the wall clock of the computer running the loop.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
UInt8Array = npt.NDArray[np.uint8]
UInt16Array = npt.NDArray[np.uint16]


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics of the colour camera (depth is aligned to colour)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    depth_scale: float = 0.001  # metres per depth unit (RealSense z16: 1 mm)

    def as_matrix(self) -> FloatArray:
        """The 3x3 camera matrix K."""
        return np.array(
            [[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]], dtype=np.float64
        )


@dataclass
class Frame:
    """One capture of the overhead camera (and any tactile reading taken with it).

    A frame carries either an aligned depth image (``depth`` + ``intrinsics``) or an
    already deprojected cloud (``points_camera``, the original rig's recordings), or both.
    ``camera_to_base`` is the 4x4 extrinsic of the camera optical frame in the robot base
    frame when the sensor knows it; otherwise the configured rig calibration supplies it.
    """

    index: int
    stamp: float
    color: UInt8Array
    depth: UInt16Array | None = None
    intrinsics: CameraIntrinsics | None = None
    camera_to_base: FloatArray | None = None
    points_camera: FloatArray | None = None
    tactile_n: float | None = None
    tactile_saturated: bool = False  # the sensor was at full scale: tactile_n is a lower bound


@dataclass
class Target:
    """The goal shape on the plate.

    ``outline`` is a closed polygon (N x 2, base-frame metres, counter-clockwise, first
    vertex not repeated); planning and metrics work on it, never on a circle formula.
    ``mask_px`` is the same shape rasterised in the image the target was detected in,
    for the paper's pixel IoU. ``params`` keeps the detection (e.g. centre and radius in
    pixels) for logs.
    """

    name: str
    outline: FloatArray
    center: FloatArray
    mask_px: BoolArray | None = None
    params: dict[str, float | list[float]] = field(default_factory=dict)


@dataclass
class Observation:
    """What perception extracted from one frame.

    ``mask`` is the largest dough fragment in the image (the paper's shape for IoU),
    ``labels`` labels every fragment 1..n_fragments (0 = no dough). ``outline`` is the
    largest fragment's outer contour in base-frame metres (N x 2). ``cloud`` is the
    filtered dough cloud in the base frame (N x 3, z = height above the plate).
    """

    frame_index: int
    stamp: float
    mask: BoolArray
    labels: npt.NDArray[np.int32]
    n_fragments: int
    outline: FloatArray
    cloud: FloatArray
    fragment_areas_m2: list[float] = field(default_factory=list)


@dataclass
class Metrics:
    """Evaluation of one observation against the target."""

    iou: float  # silhouette IoU used by the loop (metric top-view grid by default)
    iou_px: float  # the paper's pixel IoU in the image
    max_height: float  # metres
    chamfer: float  # metres, dough cloud vs the target disc
    dough_area_m2: float
    n_fragments: int


@dataclass(frozen=True)
class StartChoice:
    """A start point S; ``direction`` (unit xy) when the policy also chooses the roll
    direction (e.g. the DCD gradient), else None and the end-point policy chooses it."""

    point: tuple[float, float, float]
    direction: tuple[float, float] | None = None


ActionKind = Literal["roll", "shrink_forward", "shrink_side"]


@dataclass(frozen=True)
class Stroke:
    """One motion of the pin, as sent to an actuator.

    ``start``/``end`` are the pin centre's xy on the plate and the commanded end-effector
    z (the original rig: 0.06 m puts the pin on the plate; lower presses through servo
    compliance). ``yaw`` is the direction of motion S->E in the base frame (radians);
    ``pin_along_motion`` is True when the pin axis points along the motion (Side-Shrink),
    else the pin lies across it (rolling, Forward-Shrink). Actuators derive the
    end-effector yaw from these two.
    """

    kind: ActionKind
    start: tuple[float, float, float]
    end: tuple[float, float, float]
    yaw: float
    pin_along_motion: bool = False


@dataclass(frozen=True)
class Plan:
    """A policy's decision for one iteration: the policy points S and E (z = dough
    height at S, as logged by the original rig) and the stroke that realises them.

    ``predicted_iou`` is the IoU a model-based policy expects after the stroke (None
    when it does not predict); ``estimates`` are the named quantities it estimated on
    the way (e.g. ``flow_stress_pa``), logged with the iteration.
    """

    start: tuple[float, float, float]
    end: tuple[float, float, float]
    stroke: Stroke
    predicted_iou: float | None = None
    estimates: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class RollResult:
    """What an actuator reports after executing (or refusing) a stroke."""

    ok: bool
    duration_s: float
    reason: str = ""
    press_force_n: float | None = None
    pin_bottom_z: float | None = None


@dataclass(frozen=True)
class IterationRecord:
    """One iteration of the loop, as observers and logs receive it (immutable).

    Iteration 0 is the state before the first roll. ``plan`` is the stroke planned from
    this iteration's observation (None when the run stopped before planning or no plan
    exists); ``roll`` what the actuator reported; ``stop_reason`` is set on the last
    record of a run, ``error`` when something failed. ``dough_iteration_end`` receives
    the complete record; the phase hooks receive it as far as it got.
    """

    iteration: int
    time_s: float
    metrics: Metrics | None
    height_at_s: float | None
    plan: Plan | None
    roll: RollResult | None = None
    stop_reason: str | None = None
    error: str | None = None

    @property
    def action(self) -> str | None:
        """Kind of the planned action (roll / shrink_*), None without a plan."""
        return None if self.plan is None else self.plan.stroke.kind
