"""The original rig's real captures, imported as a recording, go through perception and
planning sensibly (skipped when ../shared is absent)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from dough_framework.plugins.stops.workspace import outside_workspace
from reference_data import CAPTURES

from dough_framework.config import WorkspaceParams
from dough_framework.context import RunContext
from dough_framework.errors import RecordingError
from dough_framework.perception.params import PerceptionParams
from dough_framework.perception.pipeline import Perception
from dough_framework.planning import Planner, PressParams
from dough_framework.plugin_manager import DoughPluginManager, build_plugin_manager
from dough_framework.recording.reader import Recording, read_recording
from dough_framework.workflows.import_original import import_original

#: The original's Hough radii on targets/d5..d8 (reference README).
HOUGH_RADIUS_PX = {"d5": 64, "d6": 76, "d7": 90, "d8": 103}


@pytest.fixture(scope="module")
def imported(tmp_path_factory: pytest.TempPathFactory) -> tuple[Recording, DoughPluginManager]:
    if not CAPTURES.is_dir():
        pytest.skip(f"reference captures not found at {CAPTURES}")
    pm = build_plugin_manager()
    path = import_original(CAPTURES, tmp_path_factory.mktemp("orig") / "captures.mcap", pm)
    return read_recording(path), pm


def _ctx(rec: Recording, pm: DoughPluginManager) -> RunContext:
    return pm.context(rec.config, rec.seed, rec.path.parent)


def test_import_keeps_every_capture(imported: tuple[Recording, DoughPluginManager]) -> None:
    rec, _ = imported
    sources = sorted(rec.sources.values())
    assert len(sources) == 13 and sum(s.startswith("targets/") for s in sources) == 4
    assert rec.config["rig"]["name"] == "original" and rec.complete
    for f in rec.frames:
        assert f.color.shape == (480, 640, 3)
        is_dough = rec.sources[f.index].startswith("dough-colors/")
        assert (f.points_camera is not None) == is_dough
        if f.points_camera is not None:
            assert 1500 < len(f.points_camera) < 2500
            assert f.points_camera[:, 2].min() > 0.55 and f.points_camera[:, 2].max() < 0.61


def test_target_radius_matches_the_original_detection(
    imported: tuple[Recording, DoughPluginManager],
) -> None:
    rec, pm = imported
    ctx = _ctx(rec, pm)
    rig = pm.registry("rigs").create("original", ctx, rec.config["rig"])
    for f in rec.frames:
        name = Path(rec.sources[f.index]).stem
        if name not in HOUGH_RADIUS_PX:
            continue
        inch = float(name[1:])
        find = pm.registry("targets").create(
            "circle", ctx, {**rec.config["target"], "diameter_in": inch}
        )
        target = find(f, rig)
        assert abs(target.params["radius_px"] - HOUGH_RADIUS_PX[name]) <= 2
        radius_m = np.linalg.norm(target.outline - target.center, axis=1).mean()
        assert radius_m == pytest.approx(inch * 0.0254 / 2, rel=0.08)  # ~1 mm/px at the plate
        assert np.linalg.norm(target.center - [0.172, 0.006]) < 0.03


def test_dough_area_fragments_and_plan(imported: tuple[Recording, DoughPluginManager]) -> None:
    rec, pm = imported
    ctx = _ctx(rec, pm)
    rig = pm.registry("rigs").create("original", ctx, rec.config["rig"])
    perception = Perception(rig, PerceptionParams(**rec.config["perception"]))
    target_frame = next(f for f in rec.frames if rec.sources[f.index] == "targets/d5.png")
    circle = pm.registry("targets").create(
        "circle", ctx, {**rec.config["target"], "diameter_in": 5.0}
    )
    target = circle(target_frame, rig)
    planner = Planner(
        start=pm.registry("start_points").create("highest_point", ctx, {}),
        end=pm.registry("end_points").create("target", ctx, {}),
        shrink=pm.registry("shrink").create("disabled", ctx, {}),
        press=PressParams(**rec.config["press"]),
    )
    box = WorkspaceParams(**rec.config["workspace"])
    dough = [f for f in rec.frames if rec.sources[f.index].startswith("dough-colors/")]
    assert len(dough) == 9
    for f in dough:
        obs = perception.observe(f)
        assert obs.n_fragments == 1
        assert 4000 <= int(obs.mask.sum()) <= 5600  # README: 4.2-5.2 k px^2 by the original rule
        assert 0.012 < obs.cloud[:, 2].max() < 0.035  # a blob of about 16-23 mm
        metrics = perception.evaluate(obs, target)
        # the blob lies partly inside the 5 in circle: IoU <= its area / the circle area
        assert 0.0 < metrics.iou <= metrics.dough_area_m2 / float(target.params["area_m2"])
        plan = planner.plan(obs, target)
        assert plan is not None and plan.stroke.kind == "roll"
        assert outside_workspace(plan.stroke, box) is None


def test_import_refuses_a_folder_without_captures(tmp_path: Path) -> None:
    with pytest.raises(RecordingError, match="no captures"):
        import_original(tmp_path, tmp_path / "x.mcap", DoughPluginManager())
    with pytest.raises(RecordingError, match="no such captures folder"):
        import_original(tmp_path / "missing", tmp_path / "x.mcap", DoughPluginManager())


def test_a_dough_capture_without_a_readable_cloud_is_named(tmp_path: Path) -> None:
    dough = tmp_path / "dough-colors"
    dough.mkdir()
    cv2.imwrite(str(dough / "green1.png"), np.full((48, 64, 3), 200, np.uint8))
    with pytest.raises(RecordingError, match=r"pc-green1\.npy: missing cloud of green1\.png"):
        import_original(tmp_path, tmp_path / "x.mcap", DoughPluginManager())
    (dough / "pc-green1.npy").write_bytes(b"")
    with pytest.raises(RecordingError, match=r"pc-green1\.npy is empty: no numpy \.npy array"):
        import_original(tmp_path, tmp_path / "x.mcap", DoughPluginManager())
    np.save(dough / "pc-green1.npy", np.zeros((5, 2)))
    with pytest.raises(RecordingError, match=r"has shape \(5, 2\); it must be N x 3"):
        import_original(tmp_path, tmp_path / "x.mcap", DoughPluginManager())
    assert not (tmp_path / "x.mcap").exists()  # nothing written before the captures read


def test_import_command_writes_a_recording(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    if not CAPTURES.is_dir():
        pytest.skip(f"reference captures not found at {CAPTURES}")
    import argparse

    from dough_framework.commands import import_original as command

    parser = argparse.ArgumentParser()
    command.add_parser(parser.add_subparsers())
    args = parser.parse_args(["import-original", str(CAPTURES), str(tmp_path / "c.mcap")])
    assert args.func(args) == 0
    assert "wrote" in capsys.readouterr().out
    assert len(read_recording(tmp_path / "c.mcap").frames) == 13


def test_import_publishes_the_rigs_transform_for_its_clouds(
    imported: tuple[Recording, DoughPluginManager],
) -> None:
    """Every /camera/points message has a /tf at its time that places the camera frame
    in the base frame where the original rig's hand-eye calibration puts it."""
    from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
    from mcap.reader import make_reader
    from scipy.spatial.transform import Rotation

    rec, pm = imported
    frame = rec.frames[0]
    expected = pm.registry("rigs").create("original", _ctx(rec, pm), rec.config["rig"])
    to_base = expected.camera(frame).to_base
    tf_times, point_times = set(), set()
    with open(rec.path, "rb") as f:
        for _, channel, message in make_reader(f).iter_messages(topics=["/tf", "/camera/points"]):
            if channel.topic == "/camera/points":
                point_times.add(message.log_time)
                continue
            tf_times.add(message.log_time)
            tf = FrameTransform()
            tf.ParseFromString(message.data)
            t, q = tf.translation, tf.rotation
            assert np.allclose([t.x, t.y, t.z], to_base[:3, 3])
            rot = Rotation.from_quat([q.x, q.y, q.z, q.w]).as_matrix()
            assert np.allclose(rot, to_base[:3, :3], atol=1e-9)
            assert (tf.parent_frame_id, tf.child_frame_id) == (
                "wx250s/base_link",
                "camera_color_optical_frame",
            )
    assert len(point_times) == 9 and point_times <= tf_times
