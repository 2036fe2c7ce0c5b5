"""The simulated WidowX-250s 6-DoF arm: kinematics, reachability and the roll motion.

The product-of-exponentials model of the Interbotix description (space-frame screw
axes, home pose of ``ee_gripper`` in ``base_link``): forward kinematics evaluates it
with numpy for many joint vectors at once (Rodrigues' formula per joint); inverse
kinematics starts :mod:`modern_robotics`' ``IKinSpace`` from the closed-form solutions
of this geometry (waist, a two-link shoulder/elbow, a spherical wrist), so it is
deterministic and never depends on a lucky seed; every answer is checked by forward
kinematics and against the joint limits (a planned roll checks all its poses in one
batch).

The pin convention of the original rig: the end effector points down (pitch pi/2),
its x axis along -z of the base, its z axis along the yaw heading, and the pin axis
along its y axis. End-effector z = 0.06 m puts the pin (radius 17 mm) on the plate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import modern_robotics as mr
import numpy as np

from dough_framework.errors import ConfigError, DoughError
from dough_framework.types import FloatArray, Stroke
from dough_framework.validation import bounded, check_params

JOINT_NAMES: tuple[str, ...] = (
    "waist",
    "shoulder",
    "elbow",
    "forearm_roll",
    "wrist_angle",
    "wrist_rotate",
)

#: Space-frame screw axes, one column per joint: (w_x, w_y, w_z, v_x, v_y, v_z).
SLIST: FloatArray = np.array(
    [
        [0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
        [0.0, 1.0, 0.0, -0.11065, 0.0, 0.0],
        [0.0, 1.0, 0.0, -0.36065, 0.0, 0.04975],
        [1.0, 0.0, 0.0, 0.0, 0.36065, 0.0],
        [0.0, 1.0, 0.0, -0.36065, 0.0, 0.29975],
        [1.0, 0.0, 0.0, 0.0, 0.36065, 0.0],
    ]
).T

#: Home pose of ``ee_gripper`` in ``base_link``.
M_HOME: FloatArray = np.array(
    [
        [1.0, 0.0, 0.0, 0.458325],
        [0.0, 1.0, 0.0, 0.0],
        [0.0, 0.0, 1.0, 0.36065],
        [0.0, 0.0, 0.0, 1.0],
    ]
)

#: Joint limits in degrees (lower, upper), in JOINT_NAMES order.
JOINT_LIMITS_DEG: tuple[tuple[float, float], ...] = (
    (-180.0, 180.0),
    (-108.0, 114.0),
    (-123.0, 92.0),
    (-180.0, 180.0),
    (-100.0, 123.0),
    (-180.0, 180.0),
)

VELOCITY_LIMIT = math.pi  # rad/s, every joint
#: The most the arm presses down (N): where its servos' compliance saturates (the
#: original rig's press, docs/SIMULATOR.md); policies keep their strokes below it.
PRESS_FORCE_CAP_N = 40.0


def _skew(w: FloatArray) -> FloatArray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


#: Per joint (revolute, unit axis w, moment v): [w], [w]^2, [w] v and [w]^2 v, the
#: constant parts of exp([S] q) = [[I + sin q [w] + (1 - cos q) [w]^2,
#: (q I + (1 - cos q) [w] + (q - sin q) [w]^2) v], [0, 1]].
_W = np.array([_skew(s[:3]) for s in SLIST.T])
_W2 = _W @ _W
_WV = np.einsum("jab,jb->ja", _W, SLIST[3:].T)
_W2V = np.einsum("jab,jb->ja", _W2, SLIST[3:].T)

# Geometry of the chain at home, read off the screw axes (metres, arm plane x-z).
_SHOULDER_Z = 0.11065
_UPPER_ARM = (0.04975, 0.36065 - 0.11065)  # shoulder -> elbow
_FOREARM = 0.29975 - 0.04975  # elbow -> wrist centre (horizontal at home)
_WRIST_TO_EE = 0.458325 - 0.29975  # wrist centre -> ee_gripper along the ee x axis
_L1 = math.hypot(*_UPPER_ARM)
_PHI_UPPER = math.atan2(_UPPER_ARM[1], _UPPER_ARM[0])

_TOL_ORIENTATION = 1e-6  # rad
_TOL_POSITION = 1e-6  # m
_TOL_LIMIT = 1e-9  # rad
_REMEMBERED = 64  # poses whose closed-form solutions the arm keeps (a few strokes' worth)


class Unreachable(DoughError):
    """A pose or a stroke the arm cannot execute (out of reach, joint or speed limit)."""


def _rots(axis: int, angles: list[float]) -> FloatArray:
    """Rotations (n, 3, 3) about the base y (``axis`` 1) or z axis (2) by ``angles``."""
    out: list[float] = []  # flat: numpy reads a flat list several times faster
    for angle in angles:
        c, s = math.cos(angle), math.sin(angle)
        if axis == 1:
            out += (c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)
        else:
            out += (c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
    return np.array(out).reshape(-1, 3, 3)


def _wrap(angle: float) -> float:
    """Angle in [-pi, pi)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def pose_for(x: float, y: float, z_ee: float, yaw: float) -> FloatArray:
    """The 4x4 ``ee_gripper`` pose pointing down (pitch pi/2) with heading ``yaw``."""
    return _pose(x, y, z_ee, _down(yaw))


def _down(yaw: float) -> FloatArray:
    """The rotation of :func:`pose_for`."""
    rotation: FloatArray = (_rots(2, [yaw]) @ _rots(1, [math.pi / 2.0]))[0]
    return rotation


def _pose(x: float, y: float, z: float, rotation: FloatArray) -> FloatArray:
    pose = np.eye(4)
    pose[:3, :3] = rotation
    pose[:3, 3] = (x, y, z)
    return pose


@dataclass(frozen=True)
class PinPose:
    """The rolling pin in the base frame: a cylinder (centre, unit axis, size in m)."""

    centre: tuple[float, float, float]
    axis: tuple[float, float, float]
    radius: float = 0.017
    length: float = 0.061


def pin_pose(
    ee_pose: FloatArray, radius: float = 0.017, length: float = 0.061, contact_z: float = 0.06
) -> PinPose:
    """The pin held at end-effector pose ``ee_pose``.

    ``contact_z`` is the end-effector height that puts the pin on the plate, so the pin
    axis lies ``contact_z - radius`` below the end effector along its x (approach) axis.
    """
    approach = ee_pose[:3, 0]
    centre = ee_pose[:3, 3] + (contact_z - radius) * approach
    axis = ee_pose[:3, 1]
    return PinPose(
        centre=(float(centre[0]), float(centre[1]), float(centre[2])),
        axis=(float(axis[0]), float(axis[1]), float(axis[2])),
        radius=radius,
        length=length,
    )


class WidowX250s:
    """Kinematics of the Interbotix WidowX-250s 6-DoF (joints in radians)."""

    def __init__(self) -> None:
        self.slist = SLIST
        self.home = M_HOME
        self.lower = np.radians([lo for lo, _ in JOINT_LIMITS_DEG])
        self.upper = np.radians([hi for _, hi in JOINT_LIMITS_DEG])
        self.velocity_limit = VELOCITY_LIMIT
        self._ready: dict[bytes, FloatArray] = {}
        self._found: dict[bytes, tuple[FloatArray, str]] = {}  # oldest first

    def fk(self, joints: FloatArray | list[float]) -> FloatArray:
        """Pose of ``ee_gripper`` in ``base_link`` for six joint angles."""
        q = np.asarray(joints, dtype=np.float64)
        if q.shape != (6,):
            raise ConfigError(f"expected 6 joint angles, got shape {q.shape}")
        pose: FloatArray = self.fk_many(q[None])[0]
        return pose

    def fk_many(self, joints: FloatArray) -> FloatArray:
        """Poses (n, 4, 4) for n joint vectors (n, 6): the product of exponentials
        exp([S1] q1) ... exp([S6] q6) M, every factor for all n at once."""
        q = np.asarray(joints, dtype=np.float64)
        eye = np.eye(3)
        poses: FloatArray = np.broadcast_to(self.home, (len(q), 4, 4)).copy()
        factor = np.zeros_like(poses)  # its bottom row stays (0, 0, 0, 1)
        factor[:, 3, 3] = 1.0
        for j in range(5, -1, -1):
            theta = q[:, j, None]
            s, c = np.sin(theta)[:, :, None], np.cos(theta)[:, :, None]
            versine = 1.0 - c
            factor[:, :3, :3] = eye + s * _W[j] + versine * _W2[j]
            factor[:, :3, 3] = (
                theta * self.slist[3:, j] + versine[:, 0] * _WV[j] + (theta - s[:, 0]) * _W2V[j]
            )
            poses = factor @ poses
        return poses

    def limit_violation(self, joints: FloatArray) -> str:
        """A description of the first joint outside its limits, '' when all are inside."""
        for k, name in enumerate(JOINT_NAMES):
            if not self.lower[k] - _TOL_LIMIT <= joints[k] <= self.upper[k] + _TOL_LIMIT:
                lo, hi = JOINT_LIMITS_DEG[k]
                return (
                    f"{name} would need {math.degrees(joints[k]):.1f} deg "
                    f"(limits {lo:.0f}..{hi:.0f})"
                )
        return ""

    def ik(self, pose: FloatArray, seed_joints: FloatArray | None = None) -> FloatArray:
        """Joint angles reaching ``pose`` (4x4), inside the joint limits.

        Of all solutions the one closest to ``seed_joints`` is returned (without a seed:
        elbow up, waist toward the target, wrist not flipped). Raises
        :class:`Unreachable` with the reason when no solution exists.
        """
        target = np.asarray(pose, dtype=np.float64)
        if target.shape != (4, 4) or not np.all(np.isfinite(target)):
            raise ConfigError("the pose must be a finite 4x4 matrix")
        candidates = self.candidates(target, seed_joints)
        for guess in candidates:
            if self._residual_ok(guess, target):
                return guess
            polished, ok = mr.IKinSpace(
                self.slist, self.home, target, guess, _TOL_ORIENTATION, _TOL_POSITION
            )
            joints = _wrap_all(np.asarray(polished, dtype=np.float64))
            if ok and self._residual_ok(joints, target) and not self.limit_violation(joints):
                return joints
        raise Unreachable("inverse kinematics did not converge (near a singularity)")

    def candidates(self, pose: FloatArray, seed_joints: FloatArray | None) -> list[FloatArray]:
        """Closed-form solutions inside the joint limits, best first; raises
        :class:`Unreachable` when there is none."""
        return _best_first(self.reachable(np.asarray(pose)[None])[0], seed_joints)

    def reachable(self, poses: FloatArray) -> list[tuple[FloatArray, str]]:
        """Per pose of a stack (n, 4, 4): its closed-form solutions inside the joint
        limits (read-only rows, in preference order) and, when there is none, why not.

        The answers for the last poses asked are remembered: a roll asks for its
        approach and lift poses twice and for the ready pose every time."""
        poses = np.asarray(poses, dtype=np.float64)
        keys = [pose.tobytes() for pose in poses]
        new: dict[bytes, int] = {}
        for k, key in enumerate(keys):
            if key not in self._found:
                new.setdefault(key, k)
        if new:
            self._found.update(zip(new, self._solve_closed(poses[list(new.values())]), strict=True))
        out = [self._found[key] for key in keys]
        for key in list(self._found)[: max(len(self._found) - _REMEMBERED, 0)]:
            del self._found[key]
        return out

    def _solve_closed(self, poses: FloatArray) -> list[tuple[FloatArray, str]]:
        """:meth:`reachable` without remembering."""
        solutions, ends, reasons = _closed_forms(poses)
        within = np.all(
            (self.lower - _TOL_LIMIT <= solutions) & (solutions <= self.upper + _TOL_LIMIT),
            axis=1,
        )
        out = []
        end = 0
        for pose_end, reason in zip(ends, reasons, strict=True):
            start, end = end, pose_end
            inside = solutions[start:end][within[start:end]]
            inside.flags.writeable = False
            if not reason and not len(inside):
                reason = self.limit_violation(solutions[start])
            out.append((inside, reason))
        return out

    def _residual_ok(self, joints: FloatArray, target: FloatArray) -> bool:
        return bool(_residuals_ok(self.fk(joints)[None], target[None])[0])

    def ready_joints(self, pose: FloatArray) -> FloatArray:
        """``ik(pose)`` without a seed, remembered per pose (every roll starts and ends
        in the same ready pose)."""
        key = pose.tobytes()
        if key not in self._ready:
            self._ready[key] = self.ik(pose)
        return self._ready[key].copy()


def _best_first(found: tuple[FloatArray, str], seed_joints: FloatArray | None) -> list[FloatArray]:
    """The solutions of :meth:`WidowX250s.reachable` for one pose, nearest to
    ``seed_joints`` first (the largest joint difference; ties keep their order); raises
    :class:`Unreachable` when there is none."""
    inside, reason = found
    if reason:
        raise Unreachable(reason)
    if seed_joints is None:
        return list(inside.copy())
    seed = np.asarray(seed_joints, dtype=np.float64)
    return list(inside[np.argsort(np.abs(inside - seed).max(axis=1), kind="stable")])


def _residuals_ok(reached: FloatArray, target: FloatArray) -> FloatArray:
    """Per pose of (n, 4, 4) stacks: ``reached`` within 10x the IK tolerances of
    ``target`` (position distance, rotation angle from trace(R_reached^T R_target))."""
    position = np.linalg.norm(reached[:, :3, 3] - target[:, :3, 3], axis=1)
    trace = np.einsum("nij,nij->n", reached[:, :3, :3], target[:, :3, :3])
    angle = np.arccos(np.clip((trace - 1.0) / 2.0, -1.0, 1.0))
    ok: FloatArray = (position < 10 * _TOL_POSITION) & (angle < 10 * _TOL_ORIENTATION)
    return ok


def _wrap_all(q: FloatArray) -> FloatArray:
    wrapped: FloatArray = (q + np.pi) % (2.0 * np.pi) - np.pi
    return wrapped


def _closed_forms(poses: FloatArray) -> tuple[FloatArray, list[int], list[str]]:
    """The closed-form solutions of a stack of poses (n, 4, 4): all of them, pose by
    pose (up to eight rows each, in preference order), where each pose's rows end and,
    for a pose with none, why not ('' for the others)."""
    arms_of, reasons = zip(*(_arm_solutions(rows) for rows in poses[:, :3].tolist()), strict=True)
    arms = [a for four in arms_of for a in four]  # four per pose that the arm reaches
    if not arms:
        return np.empty((0, 6)), [0] * len(poses), list(reasons)
    # The forearm frames and the wrist rotations in two batched products (the same BLAS
    # product for every matrix as one at a time, so the same bits).
    forearms = _rots(2, [a[0] for a in arms]) @ _rots(1, [a[1] + a[2] for a in arms])
    reached = poses[[not reason for reason in reasons]]
    wrists = forearms.reshape(-1, 4, 3, 3).transpose(0, 1, 3, 2) @ reached[:, None, :3, :3]
    rotations = iter(wrists.reshape(-1, 3, 3).tolist())
    solutions: list[float] = []  # flat, six per solution
    ends = []
    for four in arms_of:
        for a in four:
            for w in _wrist_xyx(next(rotations)):
                solutions += (*a, *w)
        ends.append(len(solutions) // 6)
    return _wrap_all(np.array(solutions).reshape(-1, 6)), ends, list(reasons)


def _arm_solutions(rows: list[list[float]]) -> tuple[list[tuple[float, float, float]], str]:
    """The four (waist, shoulder, elbow) solutions for a pose (its top three rows), in
    preference order, or none and why not."""
    wrist = [row[3] - _WRIST_TO_EE * row[0] for row in rows]
    radial = math.hypot(wrist[0], wrist[1])
    rise = wrist[2] - _SHOULDER_Z
    reach = math.hypot(radial, rise)
    cos_bend = (reach**2 - _L1**2 - _FOREARM**2) / (2.0 * _L1 * _FOREARM)
    if cos_bend > 1.0:
        return [], (
            f"the wrist would be {reach:.3f} m from the shoulder, the arm reaches "
            f"{_L1 + _FOREARM:.3f} m"
        )
    if cos_bend < -1.0:
        return [], (
            f"the wrist would be {reach:.3f} m from the shoulder, the folded arm reaches "
            f"no closer than {abs(_L1 - _FOREARM):.3f} m"
        )
    waist = math.atan2(wrist[1], wrist[0])
    arms = []
    for waist_angle, direction in ((waist, 1.0), (_wrap(waist + math.pi), -1.0)):
        beta = math.atan2(rise, direction * radial)
        for bend in (math.acos(cos_bend), -math.acos(cos_bend)):
            kappa = math.atan2(_FOREARM * math.sin(bend), _L1 + _FOREARM * math.cos(bend))
            arms.append((waist_angle, _PHI_UPPER - (beta + kappa), bend - _PHI_UPPER))
    return arms, ""


def _wrist_xyx(rotation: list[list[float]]) -> list[tuple[float, float, float]]:
    """Both (roll, pitch, roll) decompositions Rx(a) Ry(b) Rx(c) of a rotation (rows)."""
    b = math.acos(max(-1.0, min(1.0, rotation[0][0])))
    if math.sin(b) < 1e-9:  # wrist singularity: only a + c is defined
        return [(0.0, b, math.atan2(rotation[2][1], rotation[1][1]))]
    a = math.atan2(rotation[1][0], -rotation[2][0])
    c = math.atan2(rotation[0][1], rotation[0][2])
    return [(a, b, c), (a + math.pi, -b, c + math.pi)]


@dataclass
class MotionTiming:
    """Durations (s) and heights (m) of one roll on the original rig (METHOD.md).

    ``overhead_s`` is the rest of a real iteration (capture, perception, planning): the
    logs' 6.93 s per iteration minus 6.5 s of motion. ``speed_limit`` decides what a
    segment too fast for the joint velocity limit does: ``"stretch"`` (takes as long as
    the limit needs) or ``"raise"`` (:class:`Unreachable`, as the Interbotix SDK's
    limit check refuses such a move).
    """

    approach_s: float = bounded(0.5, gt=0.0)
    descend_s: float = bounded(1.5, gt=0.0)
    wait_s: float = bounded(0.5, ge=0.0)
    roll_s: float = bounded(2.5, gt=0.0)
    lift_s: float = bounded(1.0, gt=0.0)
    ready_s: float = bounded(0.5, gt=0.0)
    overhead_s: float = bounded(0.43, ge=0.0)
    z_above: float = 0.158
    ready: list[float] = bounded(factory=lambda: [0.057, 0.0, 0.158], length=3)
    ready_yaw: float = 0.0
    roll_step_m: float = bounded(0.01, ge=0.001)
    speed_limit: str = "stretch"

    def __post_init__(self) -> None:
        check_params(self, "actuator.timing.")

    @property
    def motion_s(self) -> float:
        """Nominal arm motion time of one roll."""
        return (
            self.approach_s
            + self.descend_s
            + self.wait_s
            + self.roll_s
            + self.lift_s
            + self.ready_s
        )

    @property
    def cycle_s(self) -> float:
        """Nominal time of one loop iteration (motion and overhead)."""
        return self.motion_s + self.overhead_s


@dataclass(frozen=True)
class Waypoint:
    """One commanded end-effector pose and the time to reach it from the previous one."""

    label: str
    pose: FloatArray
    duration_s: float


@dataclass(frozen=True)
class StrokeMotion:
    """A planned roll: the joints at the start (ready pose) and at every waypoint, the
    time each segment takes (stretched where the velocity limit needs it)."""

    waypoints: list[Waypoint]
    start_joints: FloatArray
    joints: FloatArray  # (n_waypoints, 6)
    durations_s: FloatArray  # (n_waypoints,)
    overhead_s: float

    @property
    def duration_s(self) -> float:
        """Motion time of the stroke."""
        return float(self.durations_s.sum())

    @property
    def cycle_s(self) -> float:
        """Motion plus the per-iteration overhead: what the simulated clock advances."""
        return self.duration_s + self.overhead_s


def ee_yaw(stroke: Stroke) -> float:
    """End-effector yaw for a stroke: the motion heading, plus pi/2 when the pin axis
    must point along the motion (Side-Shrink)."""
    return stroke.yaw + (math.pi / 2.0 if stroke.pin_along_motion else 0.0)


def stroke_waypoints(
    stroke: Stroke, timing: MotionTiming, yaw: float | None = None
) -> list[Waypoint]:
    """The waypoints of one roll: approach above S, touch S, wait, a Cartesian roll to E
    (one pose every ``roll_step_m``), lift above E, back to the ready pose.

    ``yaw`` overrides the end-effector yaw (default :func:`ee_yaw`); the pin is
    symmetric, so yaw and yaw + pi roll the same line.
    """
    down = _down(ee_yaw(stroke) if yaw is None else yaw)
    sx, sy, sz = stroke.start
    ex, ey, ez = stroke.end
    length = math.hypot(ex - sx, ey - sy)
    steps = max(1, math.ceil(length / timing.roll_step_m))
    waypoints = [
        Waypoint("approach", _pose(sx, sy, timing.z_above, down), timing.approach_s),
        Waypoint("touch", _pose(sx, sy, sz, down), timing.descend_s),
        Waypoint("wait", _pose(sx, sy, sz, down), timing.wait_s),
    ]
    for k in range(1, steps + 1):
        f = k / steps
        pose = _pose(sx + f * (ex - sx), sy + f * (ey - sy), sz + f * (ez - sz), down)
        waypoints.append(Waypoint("roll", pose, timing.roll_s / steps))
    waypoints.append(Waypoint("lift", _pose(ex, ey, timing.z_above, down), timing.lift_s))
    waypoints.append(Waypoint("ready", ready_pose(timing), timing.ready_s))
    return waypoints


def ready_pose(timing: MotionTiming) -> FloatArray:
    """The pose the arm waits in while the camera looks (out of the camera's way)."""
    if len(timing.ready) != 3:
        raise ConfigError(f"timing.ready must be [x, y, z], got {timing.ready}")
    x, y, z = timing.ready
    return pose_for(x, y, z, timing.ready_yaw)


def plan_stroke(
    arm: WidowX250s, stroke: Stroke, timing: MotionTiming, start_joints: FloatArray | None = None
) -> StrokeMotion:
    """Joint solutions and segment times for one roll, from ``start_joints`` (default:
    the ready pose).

    Of the two equivalent pin yaws the one needing the slower wrist motion is used.
    Raises :class:`Unreachable` naming the waypoint that fails (out of reach, a joint
    limit, or with ``speed_limit="raise"`` a segment too fast for the joints).
    """
    if timing.speed_limit not in ("stretch", "raise"):
        raise ConfigError(
            f"timing.speed_limit must be 'stretch' or 'raise', got {timing.speed_limit!r}"
        )
    ready = arm.ready_joints(ready_pose(timing))
    start = ready if start_joints is None else np.asarray(start_joints, dtype=np.float64)
    yaws = [_wrap(ee_yaw(stroke)), _wrap(ee_yaw(stroke) + math.pi)]
    rates = _wrist_rates(arm, stroke, timing, yaws, start, ready)
    if rates[1] < rates[0]:  # a stable sort by rate
        yaws.reverse()
    try:
        return _solve(arm, stroke_waypoints(stroke, timing, yaws[0]), start, timing)
    except Unreachable as first:
        try:
            return _solve(arm, stroke_waypoints(stroke, timing, yaws[1]), start, timing)
        except Unreachable:
            raise first from None


def _wrist_rates(
    arm: WidowX250s,
    stroke: Stroke,
    timing: MotionTiming,
    yaws: list[float],
    start: FloatArray,
    ready: FloatArray,
) -> list[float]:
    """Per yaw the fastest joint rate (rad/s) of the approach and return segments, from
    the closed-form solutions alone (inf when either end is out of reach)."""
    above = [(x, y, timing.z_above) for x, y, _ in (stroke.start, stroke.end)]
    downs = [_down(yaw) for yaw in yaws]
    found = arm.reachable(np.array([_pose(*p, down) for down in downs for p in above]))
    rates = []
    for at_s, at_e in zip(found[::2], found[1::2], strict=True):
        try:
            above_s = _best_first(at_s, start)[0]
            above_e = _best_first(at_e, above_s)[0]
        except Unreachable:
            rates.append(math.inf)
            continue
        rates.append(
            max(
                float(np.abs(above_s - start).max()) / timing.approach_s,
                float(np.abs(ready - above_e).max()) / timing.ready_s,
            )
        )
    return rates


def _solve(
    arm: WidowX250s, waypoints: list[Waypoint], start: FloatArray, timing: MotionTiming
) -> StrokeMotion:
    """The joints of every waypoint: the best closed-form candidate of each, checked by
    forward kinematics in one batch; where a candidate misses (or anything fails), the
    same as :meth:`WidowX250s.ik` waypoint by waypoint."""
    targets = np.array([w.pose for w in waypoints])
    try:
        motion = _solve_each(arm, waypoints, start, timing, arm.reachable(targets))
    except Exception:  # the waypoint-by-waypoint path raises the error as it always did
        return _solve_each(arm, waypoints, start, timing, None)
    if np.all(_residuals_ok(arm.fk_many(motion.joints), targets)):
        return motion
    return _solve_each(arm, waypoints, start, timing, None)


def _solve_each(
    arm: WidowX250s,
    waypoints: list[Waypoint],
    start: FloatArray,
    timing: MotionTiming,
    found: list[tuple[FloatArray, str]] | None,
) -> StrokeMotion:
    """Waypoint by waypoint: the best of the waypoint's ``found`` closed-form solutions
    (:meth:`WidowX250s.reachable`) unchecked, or without them ``arm.ik``."""
    joints = np.empty((len(waypoints), 6))
    durations = np.empty(len(waypoints))
    previous = start
    for k, waypoint in enumerate(waypoints):
        try:
            if k > 0 and np.array_equal(waypoint.pose, waypoints[k - 1].pose):
                q = previous
            elif found is None:
                q = arm.ik(waypoint.pose, seed_joints=previous)
            else:
                q = _best_first(found[k], previous)[0]
        except Unreachable as error:
            x, y, z = waypoint.pose[:3, 3]
            raise Unreachable(
                f"{waypoint.label} pose ({x:.2f}, {y:.2f}, {z:.3f}) is out of reach: {error}"
            ) from None
        needed = float(np.abs(q - previous).max()) / arm.velocity_limit
        if needed > waypoint.duration_s * (1.0 + 1e-6) and timing.speed_limit == "raise":
            name = JOINT_NAMES[int(np.abs(q - previous).argmax())]
            raise Unreachable(
                f"{waypoint.label} segment needs {needed:.2f} s for the {name} at "
                f"{arm.velocity_limit:.2f} rad/s, planned {waypoint.duration_s:.2f} s"
            )
        joints[k] = q
        durations[k] = max(waypoint.duration_s, needed)
        previous = q
    return StrokeMotion(
        waypoints, np.asarray(start, dtype=np.float64), joints, durations, timing.overhead_s
    )
