"""The simulated WidowX-250s: kinematics, reachability and the roll motion."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dough_framework.errors import ConfigError, DoughError
from dough_framework.robot.arm import (
    M_HOME,
    MotionTiming,
    Unreachable,
    WidowX250s,
    pin_pose,
    plan_stroke,
    pose_for,
    stroke_waypoints,
)
from dough_framework.types import Stroke


@pytest.fixture(scope="module")
def arm() -> WidowX250s:
    return WidowX250s()


def roll(sx: float, sy: float, ex: float, ey: float, z: float = 0.06, side: bool = False) -> Stroke:
    yaw = math.atan2(ey - sy, ex - sx)
    if side:
        return Stroke("shrink_side", (sx, sy, z), (ex, ey, z), yaw, pin_along_motion=True)
    return Stroke("roll", (sx, sy, z), (ex, ey, z), yaw)


def test_home_pose_at_zero_joints(arm: WidowX250s) -> None:
    np.testing.assert_allclose(arm.fk(np.zeros(6)), M_HOME, atol=1e-12)


def test_ik_round_trip_for_random_joints(arm: WidowX250s) -> None:
    rng = np.random.default_rng(7)
    for _ in range(40):
        q = rng.uniform(arm.lower * 0.9, arm.upper * 0.9)
        pose = arm.fk(q)
        solved = arm.ik(pose)
        np.testing.assert_allclose(arm.fk(solved), pose, atol=1e-6)
        assert np.all(solved >= arm.lower - 1e-9) and np.all(solved <= arm.upper + 1e-9)
        # seeded with the true joints, IK gives them back (the nearest solution)
        np.testing.assert_allclose(arm.ik(pose, seed_joints=q), q, atol=1e-6)


def test_ik_is_deterministic(arm: WidowX250s) -> None:
    pose = pose_for(0.2, -0.05, 0.07, 0.8)
    assert np.array_equal(arm.ik(pose), arm.ik(pose))


def test_pose_for_points_down_with_the_yaw(arm: WidowX250s) -> None:
    pose = pose_for(0.17, 0.01, 0.06, 0.5)
    np.testing.assert_allclose(pose[:3, 0], [0, 0, -1], atol=1e-12)  # approach: down
    np.testing.assert_allclose(pose[:3, 2], [math.cos(0.5), math.sin(0.5), 0], atol=1e-12)
    q = arm.ik(pose)
    # pointing down, the wrist rotation is waist - yaw and the forearm does not roll
    assert q[3] == pytest.approx(0.0, abs=1e-9)
    assert q[5] == pytest.approx(q[0] - 0.5, abs=1e-9)


def test_far_pose_is_unreachable_with_a_reason(arm: WidowX250s) -> None:
    with pytest.raises(Unreachable, match="reaches 0.505 m") as info:
        arm.ik(pose_for(1.0, 0.0, 0.06, 0.0))
    assert isinstance(info.value, DoughError)


def test_joint_limit_is_reported(arm: WidowX250s) -> None:
    # straight above the base the wrist would have to bend past its limit
    with pytest.raises(Unreachable, match=r"wrist_angle would need .* \(limits -100\.\.123\)"):
        arm.ik(pose_for(0.0, 0.0, 0.3, 0.0))


def test_bad_joint_vector_is_refused(arm: WidowX250s) -> None:
    with pytest.raises(ConfigError, match="6 joint angles"):
        arm.fk([0.0, 0.0])
    with pytest.raises(ConfigError, match="finite 4x4"):
        arm.ik(np.full((4, 4), np.nan))


def test_typical_stroke_plans_inside_limits(arm: WidowX250s) -> None:
    timing = MotionTiming()
    stroke = roll(0.17, 0.0, 0.21, 0.02)
    motion = plan_stroke(arm, stroke, timing)
    labels = [w.label for w in motion.waypoints]
    assert labels[:3] == ["approach", "touch", "wait"] and labels[-2:] == ["lift", "ready"]
    assert labels.count("roll") == math.ceil(math.hypot(0.04, 0.02) / timing.roll_step_m)
    assert np.all(motion.joints >= arm.lower - 1e-9) and np.all(motion.joints <= arm.upper + 1e-9)
    for pose, q in zip((w.pose for w in motion.waypoints), motion.joints, strict=True):
        np.testing.assert_allclose(arm.fk(q), pose, atol=1e-6)
    # the roll poses lie on S->E at the commanded height
    for w in motion.waypoints:
        if w.label == "roll":
            x, y, z = w.pose[:3, 3]
            assert z == pytest.approx(0.06)
            assert (x - 0.17) * 0.02 - (y - 0.0) * 0.04 == pytest.approx(0.0, abs=1e-12)
    assert motion.duration_s == pytest.approx(6.5)
    assert motion.cycle_s == pytest.approx(6.93)


def test_segments_respect_the_velocity_limit(arm: WidowX250s) -> None:
    rng = np.random.default_rng(3)
    timing = MotionTiming()
    for _ in range(30):
        s = np.array([0.172, 0.006]) + rng.normal(0, 0.02, 2)
        e = s + rng.normal(0, 0.03, 2)
        motion = plan_stroke(arm, roll(s[0], s[1], e[0], e[1], z=0.052), timing)
        previous = np.vstack([motion.start_joints, motion.joints[:-1]])
        rates = np.abs(motion.joints - previous).max(axis=1) / motion.durations_s
        assert rates.max() <= arm.velocity_limit * (1 + 1e-6)
        assert motion.duration_s >= timing.motion_s - 1e-9


def test_speed_limit_raise_names_the_segment(arm: WidowX250s) -> None:
    # a pin line across the arm needs a quarter turn of the wrist between the ready
    # pose and the stroke: too fast for 0.3 s
    timing = MotionTiming(approach_s=0.3, speed_limit="raise")
    with pytest.raises(Unreachable, match="approach segment needs .* wrist_rotate"):
        plan_stroke(arm, roll(0.17, 0.0, 0.17, 0.04), timing)
    stretched = plan_stroke(arm, roll(0.17, 0.0, 0.17, 0.04), MotionTiming(approach_s=0.3))
    assert stretched.durations_s[0] > 0.3


def test_unreachable_stroke_names_the_waypoint(arm: WidowX250s) -> None:
    with pytest.raises(
        Unreachable, match=r"^approach pose \(0\.45, 0\.30, 0\.158\) is out of reach"
    ):
        plan_stroke(arm, roll(0.45, 0.30, 0.50, 0.30, z=0.05), MotionTiming())
    with pytest.raises(Unreachable, match=r"^roll pose \(0\.50, 0\.00, 0\.050\)"):
        plan_stroke(arm, roll(0.30, 0.0, 0.60, 0.0, z=0.05), MotionTiming())


def test_pin_line_is_kept_whichever_yaw_is_used(arm: WidowX250s) -> None:
    for side in (False, True):
        stroke = roll(0.15, -0.02, 0.15, 0.03, side=side)
        motion = plan_stroke(arm, stroke, MotionTiming())
        motion_dir = np.array([0.0, 1.0, 0.0])
        for w in motion.waypoints[:-1]:
            pin_axis = w.pose[:3, 1]
            alignment = abs(float(pin_axis @ motion_dir))
            assert alignment == pytest.approx(1.0 if side else 0.0, abs=1e-9)


def test_waypoint_yaw_override_and_ready_pose() -> None:
    timing = MotionTiming()
    waypoints = stroke_waypoints(roll(0.17, 0.0, 0.2, 0.0), timing, yaw=math.pi)
    np.testing.assert_allclose(waypoints[0].pose[:3, 2], [-1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(waypoints[-1].pose[:3, 3], [0.057, 0.0, 0.158])
    with pytest.raises(ConfigError, match="ready"):
        stroke_waypoints(roll(0.17, 0.0, 0.2, 0.0), MotionTiming(ready=[0.1, 0.2]))
    with pytest.raises(ConfigError, match="speed_limit"):
        plan_stroke(WidowX250s(), roll(0.17, 0.0, 0.2, 0.0), MotionTiming(speed_limit="fast"))


def test_cycle_time_gives_the_real_number_of_rolls() -> None:
    timing = MotionTiming()
    assert timing.motion_s == pytest.approx(6.5)
    assert timing.cycle_s == pytest.approx(6.93)
    rolls, clock = 0, 0.0
    while clock < 300.0:  # the kernel's loop: roll while t < T_max
        clock += timing.cycle_s
        rolls += 1
    assert 43 <= rolls <= 44
    assert math.floor(300.0 / timing.cycle_s) == 43


def test_pin_sits_on_the_plate_at_contact_height() -> None:
    pin = pin_pose(pose_for(0.17, 0.0, 0.06, 0.3))
    assert pin.centre[2] - pin.radius == pytest.approx(0.0, abs=1e-12)
    assert pin.centre[:2] == pytest.approx((0.17, 0.0))
    # the pin lies across the motion heading
    assert abs(pin.axis[0] * math.cos(0.3) + pin.axis[1] * math.sin(0.3)) < 1e-12
