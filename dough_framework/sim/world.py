"""The simulated rig: dough height field, material physics, camera, arm and a clock.

One :class:`SimWorld` per run is shared by the ``sim`` sensor (which looks at it) and
the ``sim`` actuator (which rolls the dough in it) through the run's device channel
(``ctx.devices``)
(:func:`shared_world`). Each plugin attaches its own params (:meth:`SimWorld.attach_scene`
from the sensor, :meth:`SimWorld.attach_arm` from the actuator); the world is built on
first use, with the defaults of whatever was not attached. The clock only moves when a
stroke is executed: by the planned motion time plus the per-iteration overhead.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field, replace

import numpy as np

from dough_framework.context import RunContext
from dough_framework.errors import ConfigError
from dough_framework.robot.arm import (
    MotionTiming,
    StrokeMotion,
    Unreachable,
    WidowX250s,
    pin_pose,
    plan_stroke,
    ready_pose,
)
from dough_framework.sim.camera import SimCamera
from dough_framework.sim.camera_params import CameraParams
from dough_framework.sim.dough import DoughPhysics
from dough_framework.sim.heightfield import HeightField
from dough_framework.sim.initial import InitialShape, moulded_cylinder
from dough_framework.sim.marker import HeldBoard
from dough_framework.sim.materials import MaterialParams, load_material
from dough_framework.sim.pin import Pin
from dough_framework.sim.press import ArmSpring
from dough_framework.types import FloatArray, Frame, RollResult, Stroke
from dough_framework.validation import bounded, check_params

#: Wall angle of the moulded cylinder on the grid (a height field has no vertical
#: walls; every material, moulded sand included, holds its moulded shape until rolled).
_WALL_ANGLE_DEG = 80.0


@dataclass
class SceneParams:
    """What the sensor side of the simulated rig owns: the plate grid, the moulded
    dough, the camera, and whether the parked pin is drawn."""

    grid_cell_m: float = bounded(0.001, gt=0.0, le=0.002)
    grid_size_m: float = bounded(0.24, gt=0.0, le=1.0)
    dough: InitialShape = field(default_factory=InitialShape)
    camera: CameraParams = field(default_factory=CameraParams)
    show_pin: bool = True

    def __post_init__(self) -> None:
        check_params(self, "sensor.")


@dataclass
class ArmParams:
    """What the actuator side owns: the arm's vertical compliance, the pin, the timing,
    and how far the pin lands from where it was sent.

    ``calibration_error_m``: 1-sigma (per axis) of the camera-to-arm calibration error,
    one xy offset per run between the commanded points and where the pin meets the
    plate; ``repeatability_m``: 1-sigma (per axis) of a fresh xy error at S and at E of
    every stroke. Both default to 0, the ideal rig the presets were fitted on; the real
    one had both (docs/SIMULATOR.md, "Positioning errors").
    """

    stiffness_n_per_m: float = bounded(ArmSpring.stiffness_n_per_m, gt=0.0)
    force_cap_n: float = bounded(ArmSpring.force_cap_n, gt=0.0)
    contact_ee_z: float = ArmSpring.contact_ee_z
    pin_radius_m: float = bounded(Pin.radius, gt=0.0)
    pin_length_m: float = bounded(Pin.length, gt=0.0)
    pin_end_radius_m: float = bounded(Pin.end_radius, ge=0.0)
    timing: MotionTiming = field(default_factory=MotionTiming)
    calibration_error_m: float = bounded(0.0, ge=0.0)
    repeatability_m: float = bounded(0.0, ge=0.0)

    def __post_init__(self) -> None:
        check_params(self, "actuator.")


class SimWorld:
    """The simulated plate, dough, camera and arm of one run."""

    def __init__(
        self,
        material: MaterialParams,
        printed_outline: FloatArray | None,
        rng: np.random.Generator,
        camera_rng: np.random.Generator,
        arm_rng: np.random.Generator | None = None,
        initial_rng: np.random.Generator | None = None,
    ) -> None:
        self.material = material
        self.printed_outline = printed_outline
        self._rng = rng
        self._camera_rng = camera_rng
        # the positioning errors' own stream (spawned when not given), so that turning
        # them on changes no other draw
        self._arm_rng = arm_rng if arm_rng is not None else rng.spawn(1)[0]
        self._initial_rng = initial_rng
        self.scene: SceneParams | None = None
        self.arm_params: ArmParams | None = None
        self._built = False
        self.clock = 0.0
        self.frames = 0
        self.last_force_n: float | None = None
        self.arm_pose: FloatArray | None = None  # where move_to left the end effector
        self.held: HeldBoard | None = None  # a calibration board on the pin holder

    # ------------------------------------------------------------------ set-up
    def attach_scene(self, scene: SceneParams) -> None:
        """Hand over the sensor's params (before the first capture or stroke)."""
        self._check_open("scene")
        self.scene = scene

    def attach_arm(self, arm: ArmParams) -> None:
        """Hand over the actuator's params (before the first capture or stroke)."""
        self._check_open("arm")
        self.arm_params = arm

    def _check_open(self, what: str) -> None:
        if self._built:
            raise ConfigError(f"the simulated world is already running; attach the {what} first")

    def _build(self) -> None:
        if self._built:
            return
        scene = self.scene or SceneParams()
        arm = self.arm_params or ArmParams()
        centre = (float(scene.dough.center_m[0]), float(scene.dough.center_m[1]))
        dough = scene.dough
        if dough.height_m is None:  # as tall as the material is moulded
            dough = replace(dough, height_m=self.material.moulded_height_m)
        self.field: HeightField = moulded_cylinder(
            scene.grid_size_m,
            scene.grid_cell_m,
            centre,
            dough,
            self._rng,
            _WALL_ANGLE_DEG,
            self._initial_rng,
        )
        self.camera = SimCamera(scene.camera, self._camera_rng)
        spring = ArmSpring(arm.stiffness_n_per_m, arm.force_cap_n, arm.contact_ee_z)
        pin = Pin(arm.pin_radius_m, arm.pin_length_m, arm.pin_end_radius_m)
        self.physics = DoughPhysics(self.material, pin, spring)
        self.first_pass = True  # the clean pin and the loose, moulded material
        b, g, r = (int(round(c)) for c in self.material.color_bgr)
        self._albedo = (b, g, r)
        self.robot = WidowX250s()
        self.timing = arm.timing
        for name in ("calibration_error_m", "repeatability_m"):
            if not getattr(arm, name) >= 0.0:
                raise ConfigError(f"actuator.{name} must be >= 0 m, got {getattr(arm, name)}")
        self._repeatability = arm.repeatability_m
        self.calibration_offset_m = self._arm_rng.normal(0.0, arm.calibration_error_m, 2)
        self._parked = (
            pin_pose(ready_pose(arm.timing), pin.radius, pin.length, spring.contact_ee_z)
            if scene.show_pin
            else None
        )
        self._built = True

    # ------------------------------------------------------------------ sensor side
    def capture(self) -> Frame:
        """Render the plate as it is now (the arm parked in its ready pose, or where
        :meth:`move_to` left it, with what it holds)."""
        self._build()
        pin, pose, overlay = self._parked, self.arm_pose, None
        if pose is not None:
            pin = pin and pin_pose(pose, pin.radius, pin.length, self.physics.arm.contact_ee_z)
            if self.held is not None:
                overlay = functools.partial(self.held.draw, self.camera, pose)
        color, depth = self.camera.render(
            self.field, self._albedo, self.printed_outline, pin, overlay
        )
        frame = Frame(
            index=self.frames,
            stamp=self.clock,
            color=color,
            depth=depth,
            intrinsics=self.camera.intrinsics,
            camera_to_base=self.camera.camera_to_base.copy(),
            tactile_n=self.last_force_n,
        )
        self.frames += 1
        return frame

    # ------------------------------------------------------------------ actuator side
    def now(self) -> float:
        """Seconds on the simulated clock."""
        return self.clock

    def move_to(self, pose: FloatArray, duration_s: float) -> None:
        """Move the end effector to ``pose`` (4x4, base frame) in ``duration_s`` of the
        clock; raises :class:`Unreachable` (nothing moves) when the arm cannot."""
        self._build()
        self.robot.ik(pose)
        self.arm_pose = np.array(pose, dtype=np.float64)
        self.clock += duration_s

    def execute(self, stroke: Stroke) -> RollResult:
        """Plan the arm motion, then roll; an unreachable stroke leaves the dough as it
        was and reports why."""
        self._build()
        try:
            motion = plan_stroke(self.robot, stroke, self.timing)
        except Unreachable as exc:
            return RollResult(ok=False, duration_s=0.0, reason=str(exc))
        if not all(math.isfinite(v) for v in (*stroke.start, *stroke.end)):
            return RollResult(ok=False, duration_s=0.0, reason="stroke has non-finite points")
        start, end = self._landing(stroke)
        result = self.physics.roll(
            self.field,
            start,
            end,
            stroke.start[2],
            pin_along_motion=stroke.pin_along_motion,
            rng=self._rng,
            z_ee_end=stroke.end[2],
            speed_m_s=_roll_speed(stroke, motion),
            first_pass=self.first_pass,
        )
        self.first_pass = self.first_pass and not result.touched
        self.clock += motion.cycle_s
        self.last_force_n = result.press_force_n
        return RollResult(
            ok=True,
            duration_s=motion.cycle_s,
            press_force_n=result.press_force_n,
            pin_bottom_z=result.pin_bottom_z,
        )

    def _landing(self, stroke: Stroke) -> tuple[tuple[float, float], tuple[float, float]]:
        """Where the pin meets the plate at S and E: the commanded xy plus the run's
        calibration offset and each point's repeatability error."""
        points = np.array([stroke.start[:2], stroke.end[:2]]) + self.calibration_offset_m
        if self._repeatability > 0.0:
            points += self._arm_rng.normal(0.0, self._repeatability, (2, 2))
        (sx, sy), (ex, ey) = points.tolist()
        return (sx, sy), (ex, ey)


def _roll_speed(stroke: Stroke, motion: StrokeMotion) -> float | None:
    """Mean pin speed (m/s) of the roll from S to E (None for a zero-length roll)."""
    length = math.hypot(stroke.end[0] - stroke.start[0], stroke.end[1] - stroke.start[1])
    legs = zip(motion.waypoints, motion.durations_s, strict=True)
    rolling = sum(float(t) for w, t in legs if w.label == "roll")
    return length / rolling if length > 0.0 and rolling > 0.0 else None


# ---------------------------------------------------------------------- run glue
def material_for(ctx: RunContext) -> MaterialParams:
    """The run's material (``material`` config section; Play-Doh when absent), drawn
    for this run from ``ctx.rng("material_spread")`` (:meth:`MaterialParams.drawn`)."""
    section = ctx.config.get("material")
    preset = MaterialParams.from_mapping(section) if section else load_material("play_doh")
    return preset.drawn(ctx.rng("material_spread"))


def printed_outline_for(ctx: RunContext) -> FloatArray | None:
    """The designed outline of the run's target (what the simulated sheet shows)."""
    from dough_framework.perception.targets import design_outline

    section = dict(ctx.config.get("target") or {})
    if not section.get("name"):
        return None
    params = ctx.params("targets", section)
    try:
        return design_outline(params)
    except TypeError:
        raise ConfigError(
            f"target {section['name']!r} has no printed design the simulator can draw"
        ) from None


def shared_world(ctx: RunContext) -> SimWorld:
    """The run's one simulated world (created by whichever sim plugin asks first)."""

    def make() -> SimWorld:
        return SimWorld(
            material_for(ctx),
            printed_outline_for(ctx),
            ctx.rng("sim_world"),
            ctx.rng("sim_camera"),
            ctx.rng("sim_arm"),
            ctx.rng("sim_initial"),
        )

    return ctx.devices.shared("sim_world", SimWorld, make)
