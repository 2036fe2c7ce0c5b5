"""``dough calibrate-rig``: the hand-eye math, the procedure on the simulated rig (whose
camera renders the board the arm holds) and over the bridge's sim backend, and the
rig preset it writes."""

from __future__ import annotations

import itertools
import math
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
from dough_framework.servers.widowx_bridge.backend_sim import SimBackend
from dough_framework.servers.widowx_bridge.server import BridgeServer
from widowx_helpers import HEARTBEAT_S, LINK_TIMEOUT_S

from dough_framework.app import compose_config
from dough_framework.cli import main
from dough_framework.commands.calibrate_rig import calibrate_with_plugins
from dough_framework.config import WorkspaceParams
from dough_framework.errors import ConfigError
from dough_framework.perception.rig import PinholeRig
from dough_framework.plugin_manager import build_plugin_manager
from dough_framework.rig_calibration.board import BoardSpec, Detection, detect, project
from dough_framework.rig_calibration.hand_eye import (
    board_mount,
    calibration_poses,
    fit_plate,
    solve_hand_eye,
)
from dough_framework.rig_calibration.procedure import (
    RigCalibration,
    RigCalibrationParams,
    calibrate,
)
from dough_framework.robot.arm import MotionTiming, WidowX250s, ready_pose
from dough_framework.sim.camera import mount_extrinsic
from dough_framework.sim.camera_params import CameraParams
from dough_framework.sim.marker import HeldBoard
from dough_framework.sim.world import shared_world
from dough_framework.types import CameraIntrinsics, FloatArray

SPEC = BoardSpec()
MOUNT = board_mount(SPEC, 0.02)
CENTRE_EE = MOUNT[:3, :3] @ SPEC.centre_m() + MOUNT[:3, 3]
#: A camera mounted like the original rig's (rolled and tilted), a little off-centre.
CAMERA = [
    "sensor.camera.roll_deg=-5.1",
    "sensor.camera.tilt_deg=1.9",
    "sensor.camera.mount_height_m=0.58",
    "sensor.camera.look_at=[0.18,0.0]",
]


def _errors(solved: FloatArray, true: FloatArray) -> tuple[float, float]:
    """Translation (mm) and rotation (deg) between two 4x4 transforms."""
    cos = (np.trace(solved[:3, :3].T @ true[:3, :3]) - 1.0) / 2.0
    return (
        1000.0 * float(np.linalg.norm(solved[:3, 3] - true[:3, 3])),
        math.degrees(math.acos(min(max(cos, -1.0), 1.0))),
    )


def _poses(n: int, seed: int) -> list[FloatArray]:
    return calibration_poses(
        n,
        np.random.default_rng(seed),
        WidowX250s(),
        CENTRE_EE,
        (0.172, 0.006),
        0.07,
        (0.10, 0.16),
        25.0,
        45.0,
        WorkspaceParams().violation,
    )


# ---------------------------------------------------------------------- the math
def test_poses_are_reachable_in_the_box_varied_and_seeded() -> None:
    poses = _poses(12, seed=3)
    arm, box = WidowX250s(), WorkspaceParams()
    for pose in poses:
        arm.ik(pose)  # raises when unreachable
        assert box.violation(*pose[:3, 3]) is None
        face_up = -(pose @ MOUNT)[:3, 2]
        assert math.degrees(math.acos(face_up[2])) <= 25.0 + 1e-9  # the board faces up
    # the relative rotations turn about axes in more than one direction (the solve
    # needs two non-parallel ones)
    axes = [cv2.Rodrigues(a[:3, :3].T @ b[:3, :3])[0].ravel() for a, b in itertools.pairwise(poses)]
    unit = np.array([w / np.linalg.norm(w) for w in axes])
    assert np.linalg.svd(unit, compute_uv=False)[1] > 0.5
    assert all(np.array_equal(a, b) for a, b in zip(poses, _poses(12, seed=3), strict=True))
    assert not np.array_equal(poses[0], _poses(12, seed=4)[0])


def test_no_reachable_pose_is_one_line() -> None:
    with pytest.raises(ConfigError, match=r"no reachable calibration pose 1 of 4 .*: move the"):
        calibration_poses(
            4, np.random.default_rng(0), WidowX250s(), CENTRE_EE, (0.9, 0.0), 0.05,
            (0.10, 0.16), 20.0, 30.0,
        )  # fmt: skip


def _exact_detection(pose: FloatArray, camera_to_base: FloatArray, k: CameraIntrinsics) -> Any:
    board_to_camera = np.linalg.inv(camera_to_base) @ pose @ MOUNT
    ids = np.arange(len(SPEC.corners_m()), dtype=np.int32)
    return Detection(ids, project(SPEC.corners_m(), board_to_camera, k), board_to_camera, 0.0)


def test_the_solve_is_exact_on_exact_data_and_estimates_the_mount() -> None:
    camera_to_base = mount_extrinsic(CameraParams(roll_deg=20.0, tilt_deg=-8.0))
    k = CameraIntrinsics(640, 480, 610.0, 612.0, 318.0, 243.0)
    poses = _poses(8, seed=1)
    solve = solve_hand_eye(poses, [_exact_detection(p, camera_to_base, k) for p in poses], SPEC, k)
    moved, turned = _errors(solve.camera_to_base, camera_to_base)
    assert moved < 1e-3 and turned < 1e-4  # 1 um, 1e-4 deg
    assert _errors(solve.ee_to_board, MOUNT)[0] < 1e-3
    assert solve.reprojection_px.max() < 1e-4


def test_the_plate_fit_finds_the_plane_under_clutter() -> None:
    rng = np.random.default_rng(0)
    normal = np.array([0.03, -0.02, -1.0])
    normal /= np.linalg.norm(normal)
    xy = rng.uniform(-0.2, 0.2, (20000, 2))
    depth = (-0.6 - normal[0] * xy[:, 0] - normal[1] * xy[:, 1]) / normal[2]
    plane = np.column_stack([xy, depth + rng.normal(0.0, 0.0005, len(xy))])
    clutter = np.column_stack([rng.uniform(-0.05, 0.05, (6000, 2)), rng.uniform(0.5, 0.58, 6000)])
    plate = fit_plate(np.vstack([plane, clutter]), seed=0)
    assert math.degrees(math.acos(float(plate.normal @ normal))) < 0.1
    assert plate.offset == pytest.approx(-0.6, abs=2e-4)
    assert 19000 < plate.inliers < 20500


# ---------------------------------------------------------------------- the sim rig
def _check(result: RigCalibration, params: RigCalibrationParams) -> tuple[float, float]:
    """The solve's errors against the simulated camera's true mount (the frames carry
    it; the procedure never reads it)."""
    true = result.captures[0].frame.camera_to_base
    assert true is not None
    moved, turned = _errors(result.solve.camera_to_base, true)
    assert moved < 2.0 and turned < 0.5
    assert len(result.used) == params.poses  # every pose showed the board
    # the plate through the solve is base z = 0, level
    assert abs(result.plate_mm) < 2.0 and result.plate_tilt_deg < 0.5
    return moved, turned


@pytest.mark.slow
@pytest.mark.parametrize(("seed", "camera"), [(0, CAMERA), (1, [])])
def test_recovers_the_simulated_cameras_mount(tmp_path: Path, seed: int, camera: list[str]) -> None:
    params = RigCalibrationParams()
    result = calibrate_with_plugins([f"seed={seed}", *camera], params, tmp_path, True)
    _check(result, params)
    # the arm's own pose estimate of the board agrees with the camera's
    assert result.solve.translation_mm.max() < 2.0
    assert result.solve.reprojection_px.max() < 1.0


class _ArmSeenByTheCamera(SimBackend):
    """The bridge's sim backend whose arm the simulated camera sees: after a move the
    world's arm is where the streamed joints put it."""

    def __init__(self, world: Any) -> None:
        super().__init__(world)
        self.moves: list[FloatArray] = []

    def finish(self, request: dict[str, Any], completed: bool) -> dict[str, Any]:
        if completed and request.get("stroke") is None:
            self.world.arm_pose = self.arm.fk(self._joints)
            self.moves.append(np.array(request["waypoints"][-1]["pose"]).reshape(4, 4))
        return super().finish(request, completed)


@pytest.mark.slow
def test_over_the_bridge_sim_backend(tmp_path: Path) -> None:
    pm = build_plugin_manager()
    config = compose_config(["actuator=widowx", "actuator.ready_move_s=0.5", *CAMERA], pm)
    ctx = pm.context(config, 0, tmp_path)
    sensor = ctx.create("sensors", config["sensor"])
    world = shared_world(ctx)
    world.held = HeldBoard(SPEC, MOUNT)
    backend = _ArmSeenByTheCamera(world)
    server = BridgeServer(
        backend, port=0, heartbeat_s=HEARTBEAT_S, link_timeout_s=LINK_TIMEOUT_S
    ).start()
    params = RigCalibrationParams(poses=8, move_s=1.0)
    try:
        actuator = ctx.create("actuators", {**config["actuator"], "port": server.address[1]})
        try:
            park = ready_pose(MotionTiming())
            result = calibrate(
                sensor,
                actuator,
                params,
                ctx.rng("calibrate_rig"),
                ctx.run.workspace.violation,
                park,
            )
        finally:
            actuator.close()
    finally:
        server.close()
    _check(result, params)
    # every pose went over the bridge (its IK, its joint stream), then back to ready
    sent = [c.pose for c in result.captures] + [park]
    assert len(backend.moves) == len(sent) + 1  # the ready move at connect time first
    assert all(np.allclose(a, b) for a, b in zip(backend.moves[1:], sent, strict=True))
    assert backend.strokes_rolled == 0 and backend.commands > 0
    assert world.arm_pose is not None and np.allclose(world.arm_pose, park, atol=1e-6)


# ---------------------------------------------------------------------- the command
@pytest.mark.slow
def test_the_written_preset_maps_pixels_like_the_true_mount(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["calibrate-rig", *CAMERA, "--config-dir", str(tmp_path), "--name", "mine"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "board pose residual" in out and "rig=mine" in out
    folder = tmp_path / "rig"
    assert {p.name for p in folder.iterdir()} == {
        "mine.yaml", "mine_check.png", "mine_calibration.json",
    }  # fmt: skip
    pm = build_plugin_manager()
    config = compose_config([f"hydra.searchpath=[file://{tmp_path}]", "rig=mine", *CAMERA], pm)
    ctx = pm.context(config, 0, tmp_path)
    rig = ctx.create("rigs", config["rig"])
    frame = ctx.create("sensors", config["sensor"]).capture()
    assert frame.camera_to_base is not None
    written = np.array(config["rig"]["camera_to_base"]).reshape(4, 4)
    assert np.array_equal(rig.camera(frame).to_base, written)  # the preset, not the frame's
    assert not np.allclose(written, frame.camera_to_base, atol=1e-6)
    true = PinholeRig(camera_to_base=frame.camera_to_base, override_frame=True)
    u, v = np.meshgrid(np.linspace(0, 639, 17), np.linspace(0, 479, 13))
    pixels = np.column_stack([u.ravel(), v.ravel()])
    gap = np.linalg.norm(
        rig.pixel_to_plate(pixels, frame) - true.pixel_to_plate(pixels, frame), axis=1
    )
    assert 1000.0 * gap.max() < 2.0


def test_too_few_detections_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # a board printed too small for the camera: no marker can be read
    argv = ["calibrate-rig", "--config-dir", str(tmp_path), "--poses", "6"]
    assert main([*argv, "--square-m", "0.005", "--marker-m", "0.0035"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("dough: error: the board was detected in 0 of 6 poses")
    assert "\n" not in err and not (tmp_path / "rig").exists()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--poses", "4", "--min-poses", "5"], "min_poses = 5 is more than poses = 4"),
        (["--poses", "2"], "poses = 2 is not allowed"),
        (["--marker-m", "0.03"], "board marker size 0.03 m must be > 0 and smaller"),
        (["--dictionary", "DICT_9X9"], "unknown ArUco dictionary 'DICT_9X9'"),
        (["actuator=widowx", "actuator.dry_run=true"], "calibrate-rig needs the arm to move"),
    ],
)
def test_bad_input_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str], message: str
) -> None:
    assert main(["calibrate-rig", "--config-dir", str(tmp_path), *args]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err


def test_the_board_to_print_is_to_scale(tmp_path: Path) -> None:
    path = tmp_path / "board.png"
    assert main(["calibrate-rig", "--write-board", str(path)]) == 0
    image = np.asarray(cv2.imread(str(path)), dtype=np.uint8)
    # seen square-on by a camera of focal f, a print of p px/m looks like the board at
    # depth f / p: the detection finds every corner there
    k = CameraIntrinsics(image.shape[1], image.shape[0], 1000.0, 1000.0, 0.0, 0.0)
    detection = detect(image, SPEC, k)
    assert detection is not None
    assert len(detection.ids) == (SPEC.squares_x - 1) * (SPEC.squares_y - 1)
    assert detection.board_to_camera[2, 3] == pytest.approx(1000.0 / (300 / 0.0254), rel=1e-3)
