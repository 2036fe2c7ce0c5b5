"""``dough calibrate-rig``: hand-eye calibrate the overhead camera with a ChArUco board.

The arm (``actuator``) carries a ChArUco board on the pin holder through ``--poses``
poses over the plate, each checked reachable and inside the ``workspace`` box before
it is commanded; the camera (``sensor``) detects the board at each; OpenCV's
eye-to-hand ``calibrateHandEye``, refined on the corner pixels, solves camera ->
base; open3d's RANSAC fits the plate in the first frame's cloud as a check. It writes
``<config-dir>/rig/<name>.yaml`` (use it: ``dough run --config-dir <config-dir>
rig=<name>``), ``<name>_check.png`` (detected and predicted corners of the pose
with the largest residual) and ``<name>_calibration.json`` (every number).

Hydra overrides choose the rig as for ``dough run`` (default: the simulated one, on
which the command mounts the board itself), e.g. ``sensor=realsense actuator=widowx``;
the run's ``seed`` draws the poses.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

from dough_framework.errors import ConfigError

if TYPE_CHECKING:
    from dough_framework.rig_calibration.board import BoardSpec
    from dough_framework.rig_calibration.procedure import RigCalibration, RigCalibrationParams

#: Resolution of the board image ``--write-board`` writes.
PRINT_DPI = 300

#: What the user does on a real rig before the arm moves.
MOUNT_PROMPT = (
    "Fix the printed ChArUco board ({squares}) on the pin holder, {offset:.3f} m below "
    "the end effector along its approach axis, printed side away from the arm; keep the "
    "plate clear; then press Enter (Ctrl-C aborts) "
)


def add_parser(sub: Any) -> None:
    parser = sub.add_parser(
        "calibrate-rig",
        help="hand-eye calibrate the camera with a ChArUco board; write the rig config",
        description=__doc__,
    )
    arg = parser.add_argument
    arg("overrides", nargs="*", metavar="OVERRIDE", help="Hydra overrides, e.g. actuator=widowx")
    arg("--config-dir", type=Path, default=Path("lab_conf"), help="config folder (%(default)s)")
    arg("--name", default="lab", help="the preset written: rig/NAME.yaml (%(default)s)")
    arg("--poses", type=int, default=12, help="poses to visit (%(default)s)")
    arg("--min-poses", type=int, default=6, help="poses that must show the board (%(default)s)")
    arg(
        "--centre",
        type=float,
        nargs=2,
        metavar=("X", "Y"),
        help="centre of the board positions, base frame (default: the target centre)",
    )
    arg("--radius-m", type=float, default=0.07, help="radius of the disc (%(default)s m)")
    arg(
        "--height-m",
        type=float,
        nargs=2,
        default=[0.10, 0.16],
        metavar=("MIN", "MAX"),
        help="board centre above the plate (%(default)s m)",
    )
    arg("--max-tilt-deg", type=float, default=25.0, help="board tilt (%(default)s deg)")
    arg("--max-yaw-deg", type=float, default=45.0, help="heading (%(default)s deg)")
    arg("--move-s", type=float, default=3.0, help="time of each move (%(default)s s)")
    board = parser.add_argument_group("the board (ChArUco)").add_argument
    board(
        "--squares",
        type=int,
        nargs=2,
        default=[5, 4],
        metavar=("X", "Y"),
        help="squares along x and y (5 4)",
    )
    board("--square-m", type=float, default=0.025, help="square side (%(default)s m)")
    board("--marker-m", type=float, default=0.018, help="marker side (%(default)s m)")
    board("--dictionary", default="DICT_4X4_50", help="OpenCV ArUco dictionary (%(default)s)")
    board(
        "--mount-offset-m",
        type=float,
        default=0.02,
        help="board centre below the end effector, nominal: the solve estimates it (%(default)s m)",
    )
    board(
        "--write-board",
        type=Path,
        metavar="PNG",
        help="only write the board to print (300 dpi, print at 100 %%) and exit",
    )
    arg("--yes", action="store_true", help="real rig: do not ask before the arm moves")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from dough_framework.perception.rig import target_center
    from dough_framework.rig_calibration.board import BoardSpec
    from dough_framework.rig_calibration.procedure import RigCalibrationParams, summary

    params = RigCalibrationParams(
        poses=args.poses,
        min_poses=args.min_poses,
        centre_xy=list(args.centre or target_center()),
        radius_m=args.radius_m,
        height_m=list(args.height_m),
        max_tilt_deg=args.max_tilt_deg,
        max_yaw_deg=args.max_yaw_deg,
        move_s=args.move_s,
        mount_offset_m=args.mount_offset_m,
        board=BoardSpec(
            args.squares[0], args.squares[1], args.square_m, args.marker_m, args.dictionary
        ),
    )
    if args.write_board:
        return _write_board(params.board, args.write_board)
    result = calibrate_with_plugins(args.overrides, params, args.config_dir, args.yes)
    paths = write_outputs(result, args.config_dir / "rig", args.name)
    print(summary(result))
    print("written: " + ", ".join(str(p) for p in paths))
    print(f"use it: dough run --config-dir {args.config_dir} rig={args.name} ...")
    return 0


def calibrate_with_plugins(
    overrides: list[str], params: RigCalibrationParams, output_dir: Path, yes: bool
) -> RigCalibration:
    """Build the run's sensor and actuator from ``overrides`` and calibrate with them
    (the run's ``seed`` draws the poses and, on the simulated rig, the scene)."""
    from dough_framework.app import compose_config
    from dough_framework.plugin_manager import build_plugin_manager
    from dough_framework.rig_calibration.hand_eye import board_mount
    from dough_framework.rig_calibration.procedure import PoseActuator, calibrate
    from dough_framework.robot.arm import MotionTiming, ready_pose
    from dough_framework.sim.marker import HeldBoard
    from dough_framework.sim.world import SimWorld

    pm = build_plugin_manager()
    config = compose_config(overrides, pm)
    actuator_name = config["actuator"]["name"]
    if config["actuator"].get("dry_run"):
        raise ConfigError(
            "calibrate-rig needs the arm to move: drop actuator.dry_run (the bridge still "
            "checks every pose before it moves)"
        )
    ctx = pm.context(config, int(config["seed"]), output_dir)
    sensor = ctx.create("sensors", config["sensor"])
    try:
        actuator = ctx.create("actuators", config["actuator"])
        try:
            if not isinstance(actuator, PoseActuator):
                raise ConfigError(
                    f"actuator={actuator_name} cannot hold a pose: calibrate with "
                    "actuator=widowx (or actuator=sim)"
                )
            world = getattr(sensor, "world", None)
            if isinstance(world, SimWorld):  # the simulated rig: mount the board ourselves
                world.held = HeldBoard(
                    params.board, board_mount(params.board, params.mount_offset_m)
                )
            elif not yes:
                _ask_to_mount(params)
            return calibrate(
                sensor,
                actuator,
                params,
                ctx.rng("calibrate_rig"),
                ctx.run.workspace.violation,
                ready_pose(MotionTiming()),
            )
        finally:
            actuator.close()
    finally:
        sensor.close()


def _ask_to_mount(params: RigCalibrationParams) -> None:
    board = params.board
    squares = f"{board.squares_x} x {board.squares_y} squares of {board.square_m * 1000:.0f} mm"
    try:
        input(MOUNT_PROMPT.format(squares=squares, offset=params.mount_offset_m))
    except EOFError:
        raise ConfigError(
            "calibrate-rig: no terminal to confirm the mounted board: pass --yes"
        ) from None


def _write_board(board: BoardSpec, path: Path) -> int:
    from PIL import Image  # matplotlib's; it keeps the resolution for the printer

    try:
        Image.fromarray(board.texture(PRINT_DPI / 0.0254)[0]).save(path, dpi=(PRINT_DPI,) * 2)
    except (OSError, ValueError) as exc:
        raise ConfigError(f"cannot write the board to {path}: {exc}") from None
    print(
        f"written: {path} ({board.squares_x} x {board.squares_y} squares of "
        f"{board.square_m * 1000:g} mm at {PRINT_DPI} dpi: print at 100 %, measure a square)"
    )
    return 0


def write_outputs(result: RigCalibration, folder: Path, name: str) -> list[Path]:
    """Write the rig preset, the check image and the JSON report into ``folder``."""
    import cv2

    from dough_framework.rig_calibration.procedure import report, rig_yaml, worst_check_image

    folder.mkdir(parents=True, exist_ok=True)
    paths = [
        folder / f"{name}.yaml",
        folder / f"{name}_check.png",
        folder / f"{name}_calibration.json",
    ]
    paths[0].write_text(rig_yaml(result))
    if not cv2.imwrite(str(paths[1]), worst_check_image(result)):
        raise ConfigError(f"cannot write {paths[1]}")
    paths[2].write_text(json.dumps(report(result), indent=2) + "\n")
    return paths
