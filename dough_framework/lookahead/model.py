"""The planner's dough model: the simulator's own physics on a copy of the estimate.

:class:`DoughModel` wraps :class:`~dough_framework.sim.dough.DoughPhysics` (the same
compiled sweep the simulated rig runs) for one material whose flow stress is scaled by
``scale`` (what :mod:`~dough_framework.lookahead.adapt` refits). A sticky material's
sticking draws come from ``seed``, the same for every candidate (common random
numbers). A roll is predicted at the rig's roll speed (the stroke in
``MotionTiming.roll_s``); its cost in arm time is one ``MotionTiming.cycle_s``. The IoU
is taken on the plate grid: dough where the field is thicker than ``visible_m``
against the target rasterised on the same grid.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import cv2
import numpy as np

from dough_framework.context import RunContext
from dough_framework.planning import PressParams
from dough_framework.robot.arm import MotionTiming
from dough_framework.sim.dough import DoughPhysics, RollPhysics
from dough_framework.sim.heightfield import HeightField
from dough_framework.sim.materials import MaterialParams, load_material
from dough_framework.sim.pin import Pin
from dough_framework.sim.press import ArmSpring
from dough_framework.types import BoolArray, FloatArray, Stroke

#: Thinner than this (m) the dough is not seen (it blends into the sheet).
VISIBLE_M = 0.0005


@dataclass(frozen=True)
class Prediction:
    """One stroke rolled on a copy of a field: the field after, the physics' report
    and the IoU against the target on the grid."""

    stroke: Stroke
    field: HeightField
    physics: RollPhysics
    iou: float


def grid_iou(field: HeightField, target_mask: BoolArray, visible_m: float = VISIBLE_M) -> float:
    """IoU of the visible dough on the grid against the rasterised target."""
    dough = field.h > visible_m
    union = int(np.count_nonzero(dough | target_mask))
    return 0.0 if union == 0 else int(np.count_nonzero(dough & target_mask)) / union


def field_outline(field: HeightField, visible_m: float = VISIBLE_M) -> FloatArray:
    """The outer contour (base-frame metres, N x 2) of the largest visible piece."""
    mask = (field.h > visible_m).astype(np.uint8)
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    if not contours:
        return np.zeros((0, 2))
    ij = max(contours, key=cv2.contourArea).reshape(-1, 2).astype(np.float64)
    out: FloatArray = np.asarray(field.origin) + ij * field.cell
    return out


class DoughModel:
    """One material (flow stress times ``scale``) under the rig's pin, arm and timing."""

    def __init__(
        self,
        material: MaterialParams,
        pin: Pin | None = None,
        arm: ArmSpring | None = None,
        timing: MotionTiming | None = None,
        scale: float = 1.0,
        seed: int = 0,
    ) -> None:
        self.base = material
        self.pin = pin or Pin()
        self.arm = arm or ArmSpring()
        self.timing = timing or MotionTiming()
        self.scale = scale
        self.seed = seed

    @property
    def scale(self) -> float:
        return self._scale

    @scale.setter
    def scale(self, value: float) -> None:
        self._scale = float(value)
        material = dataclasses.replace(self.base, flow_stress_pa=self.base.flow_stress_pa * value)
        self.physics = DoughPhysics(material, self.pin, self.arm)

    @property
    def flow_stress_pa(self) -> float:
        return self.base.flow_stress_pa * self._scale

    def speed(self, stroke: Stroke) -> float | None:
        """The rig's roll speed (m/s) for this stroke (None for a press)."""
        length = math.hypot(stroke.end[0] - stroke.start[0], stroke.end[1] - stroke.start[1])
        return length / self.timing.roll_s if length > 0.0 else None

    def roll(self, field: HeightField, stroke: Stroke) -> tuple[HeightField, RollPhysics]:
        """``stroke`` rolled on a copy of ``field`` (the copy and the physics' report)."""
        out = field.copy()
        report = self.physics.roll(
            out,
            stroke.start[:2],
            stroke.end[:2],
            stroke.start[2],
            pin_along_motion=stroke.pin_along_motion,
            rng=np.random.default_rng(self.seed),
            z_ee_end=stroke.end[2],
            speed_m_s=self.speed(stroke),
        )
        return out, report

    def predict(self, field: HeightField, stroke: Stroke, target_mask: BoolArray) -> Prediction:
        """Roll ``stroke`` on a copy of ``field`` and score it against the target."""
        after, report = self.roll(field, stroke)
        return Prediction(stroke, after, report, grid_iou(after, target_mask))

    @property
    def stroke_s(self) -> float:
        """Arm time of one stroke (s): the rig's nominal cycle."""
        return self.timing.cycle_s


def model_for_run(ctx: RunContext, material: str = "") -> DoughModel:
    """The model a policy of this run may build: the preset ``material`` (else the
    run's configured material, its nominal values: the simulated world draws its own
    per-run variation apart), the configured arm spring, timing and pin-height law's
    contact height, and sticking draws from ``ctx.rng("lookahead")``."""
    if material:
        mat = load_material(material)
    else:
        section = ctx.section("material")
        mat = MaterialParams.from_mapping(section) if section else load_material("play_doh")
    actuator = ctx.section("actuator")
    press = PressParams(**ctx.section("press"))
    arm = ArmSpring(
        float(actuator.get("stiffness_n_per_m", ArmSpring.stiffness_n_per_m)),
        float(actuator.get("force_cap_n", ArmSpring.force_cap_n)),
        float(actuator.get("contact_ee_z", press.z_contact)),
    )
    timing = MotionTiming(**dict(actuator.get("timing") or {}))
    seed = int(ctx.rng("lookahead").integers(2**31))
    return DoughModel(mat, arm=arm, timing=timing, seed=seed)
