"""The batched arm planner gives the joint paths of the pose-by-pose planner it replaced.

The reference below is the planner as it was: forward kinematics through
modern_robotics, limits checked joint by joint, and ``ik`` (candidate, FK check, polish)
for every waypoint in turn.
"""

from __future__ import annotations

import math

import modern_robotics as mr
import numpy as np
import pytest

from dough_framework.robot.arm import (
    M_HOME,
    SLIST,
    MotionTiming,
    Unreachable,
    WidowX250s,
    _closed_forms,
    _wrap,
    ee_yaw,
    plan_stroke,
    pose_for,
    ready_pose,
    stroke_waypoints,
)
from dough_framework.types import FloatArray, Stroke


class ReferenceArm(WidowX250s):
    """FK by modern_robotics, the joint limits one solution and one joint at a time."""

    def fk(self, joints: FloatArray | list[float]) -> FloatArray:
        pose: FloatArray = mr.FKinSpace(self.home, self.slist, np.asarray(joints, dtype=float))
        return pose

    def candidates(self, pose: FloatArray, seed_joints: FloatArray | None) -> list[FloatArray]:
        solutions, _, (reason,) = _closed_forms(pose[None])
        if reason:
            raise Unreachable(reason)
        inside = [q for q in solutions if not self.limit_violation(q)]
        if not inside:
            raise Unreachable(self.limit_violation(solutions[0]))
        if seed_joints is not None:
            inside.sort(key=lambda q: float(np.abs(q - seed_joints).max()))
        return inside


def reference_path(
    arm: ReferenceArm, stroke: Stroke, timing: MotionTiming
) -> tuple[FloatArray, FloatArray]:
    """Joints and segment times, waypoint by waypoint, of the better yaw that works."""
    ready = arm.ik(ready_pose(timing))

    def rate(yaw: float) -> float:
        try:
            above_s = arm.candidates(pose_for(*stroke.start[:2], timing.z_above, yaw), ready)[0]
            above_e = arm.candidates(pose_for(*stroke.end[:2], timing.z_above, yaw), above_s)[0]
        except Unreachable:
            return math.inf
        return max(
            float(np.abs(above_s - ready).max()) / timing.approach_s,
            float(np.abs(ready - above_e).max()) / timing.ready_s,
        )

    def solve(yaw: float) -> tuple[FloatArray, FloatArray]:
        joints, durations, previous, last = [], [], ready, None
        for w in stroke_waypoints(stroke, timing, yaw):
            same = last is not None and np.array_equal(w.pose, last)
            q = previous if same else arm.ik(w.pose, seed_joints=previous)
            joints.append(q)
            durations.append(max(w.duration_s, float(np.abs(q - previous).max()) / math.pi))
            previous, last = q, w.pose
        return np.array(joints), np.array(durations)

    yaws = sorted([_wrap(ee_yaw(stroke)), _wrap(ee_yaw(stroke) + math.pi)], key=rate)
    try:
        return solve(yaws[0])
    except Unreachable:
        return solve(yaws[1])


def strokes(n: int) -> list[Stroke]:
    """Seeded rolls and Side-Shrink pushes around the target centre, and some at the
    edge of the workspace."""
    rng = np.random.default_rng(7)
    out = []
    for k in range(n):
        centre = (0.6, 0.0) if k % 10 == 9 else (0.172, 0.006)  # some beyond reach
        s = np.array(centre) + rng.normal(0.0, 0.03, 2)
        yaw = float(rng.uniform(-math.pi, math.pi))
        e = s + rng.uniform(0.0, 0.09) * np.array([math.cos(yaw), math.sin(yaw)])
        z = float(rng.uniform(0.045, 0.06))
        out.append(
            Stroke(
                "shrink_side" if k % 4 == 0 else "roll",
                (float(s[0]), float(s[1]), z),
                (float(e[0]), float(e[1]), z),
                yaw,
                pin_along_motion=k % 4 == 0,
            )
        )
    return out


def test_fk_matches_modern_robotics() -> None:
    joints = np.random.default_rng(0).uniform(-math.pi, math.pi, (200, 6))
    joints[::5] = 0.0
    poses = WidowX250s().fk_many(joints)
    reference = np.array([mr.FKinSpace(M_HOME, SLIST, q) for q in joints])
    np.testing.assert_allclose(poses, reference, rtol=0.0, atol=1e-12)


def test_joint_paths_match_the_pose_by_pose_planner() -> None:
    arm, reference, timing = WidowX250s(), ReferenceArm(), MotionTiming()
    planned = refused = 0
    for stroke in strokes(80):
        try:
            joints, durations = reference_path(reference, stroke, timing)
        except Unreachable as error:
            with pytest.raises(Unreachable) as raised:
                plan_stroke(arm, stroke, timing)
            assert str(error) in str(raised.value)  # the planner names the waypoint too
            refused += 1
            continue
        motion = plan_stroke(arm, stroke, timing)
        np.testing.assert_allclose(motion.joints, joints, rtol=0.0, atol=1e-9)
        np.testing.assert_allclose(motion.durations_s, durations, rtol=0.0, atol=1e-9)
        planned += 1
    assert planned > 50 and refused > 0  # both kinds of stroke were compared
