"""Bad input to perception raises one-line PerceptionError / ConfigError messages."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from dough_framework.errors import ConfigError, DoughError, PerceptionError
from dough_framework.perception.params import PerceptionParams
from dough_framework.perception.pipeline import NoDough, Perception
from dough_framework.perception.rig import AffineRig, PinholeRig
from dough_framework.perception.synthetic import Blob, Scene, render
from dough_framework.perception.targets import (
    CircleTargetParams,
    EllipseTargetParams,
    MaskTargetParams,
    design_outline,
    find_circle,
)
from dough_framework.types import CameraIntrinsics, Frame


def frame() -> Frame:
    return render(Scene(blobs=[Blob((0.172, 0.006), 0.028, 0.018, (40, 120, 30))]))


def perception() -> Perception:
    return Perception(PinholeRig(), PerceptionParams())


def one_line(exc: pytest.ExceptionInfo[DoughError]) -> str:
    text = str(exc.value)
    assert "\n" not in text and text
    return text


def test_all_zero_depth() -> None:
    f = frame()
    assert f.depth is not None
    f.depth[:] = 0
    with pytest.raises(PerceptionError, match="all zero") as exc:
        perception().observe(f)
    one_line(exc)


def test_depth_size_differs_from_colour() -> None:
    f = frame()
    f.depth = np.full((240, 320), 600, np.uint16)
    with pytest.raises(PerceptionError, match="align depth to colour") as exc:
        perception().observe(f)
    assert "320x240" in one_line(exc)


def test_frame_without_depth_or_points() -> None:
    f = frame()
    f.depth = None
    with pytest.raises(PerceptionError, match="neither a depth image nor a point cloud"):
        perception().observe(f)
    obs = perception().observe(f, need_cloud=False)  # 2-D only: empty cloud, NaN heights
    assert obs.cloud.shape == (0, 3)
    with pytest.raises(PerceptionError, match="neither"):
        AffineRig().cloud_base(f)


def test_points_of_the_wrong_shape() -> None:
    f = frame()
    f.depth = None
    f.points_camera = np.zeros((10, 2))
    with pytest.raises(PerceptionError, match="N x 3"):
        AffineRig().cloud_base(f)


def test_bad_colour_images() -> None:
    f = frame()
    bad: list[np.ndarray] = [f.color[..., 0], f.color.astype(np.float32)]
    for color in bad:
        with pytest.raises(PerceptionError, match="colour image"):
            perception().observe(replace(f, color=color))


def test_intrinsics_for_another_image_size() -> None:
    f = replace(frame(), intrinsics=CameraIntrinsics(1280, 720, 900.0, 900.0, 640.0, 360.0))
    with pytest.raises(PerceptionError, match="intrinsics are for 1280x720"):
        perception().observe(f)


def test_no_dough_and_empty_cloud() -> None:
    blank = render(Scene())
    with pytest.raises(PerceptionError, match="no dough in frame 0"):
        perception().observe(blank)
    flat = render(Scene(blobs=[Blob((0.172, 0.006), 0.03, 0.0005, (40, 120, 30))]))
    with pytest.raises(NoDough, match="1 saturated region.*all flat") as exc:
        perception().observe(flat)
    one_line(exc)
    no_height_check = Perception(PinholeRig(), PerceptionParams(min_dough_height_m=0.0))
    with pytest.raises(PerceptionError, match="empty cloud after filtering in frame 0"):
        no_height_check.observe(flat)


def test_no_target_in_view() -> None:
    with pytest.raises(PerceptionError, match="no target circle found") as exc:
        find_circle(
            render(Scene(target_radius=0.0)), PinholeRig(), CircleTargetParams(), PerceptionParams()
        )
    one_line(exc)


def test_bad_configuration() -> None:
    with pytest.raises(ConfigError, match="iou_mode"):
        Perception(PinholeRig(), PerceptionParams(iou_mode="area"))
    with pytest.raises(ConfigError, match="crop_min"):
        Perception(PinholeRig(), PerceptionParams(crop_min=[0.3, 0.0, 0.0], crop_max=[0.1, 1, 1]))
    with pytest.raises(ConfigError, match="rigid"):
        PinholeRig(camera_to_base=[2.0] * 12 + [0, 0, 0, 1])
    with pytest.raises(ConfigError, match="16 finite numbers"):
        AffineRig(cloud_to_base=[1.0, 0.0])
    with pytest.raises(ConfigError, match="diameter_in"):
        design_outline(CircleTargetParams(diameter_in=0.0))
    with pytest.raises(ConfigError, match="axes_in"):
        design_outline(EllipseTargetParams(axes_in=[1.0]))


def test_bad_mask_files(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="does not exist"):
        design_outline(MaskTargetParams(path=str(tmp_path / "none.png")))
    junk = tmp_path / "junk.png"
    junk.write_text("not an image")
    with pytest.raises(ConfigError, match="not an image"):
        design_outline(MaskTargetParams(path=str(junk)))


def test_pixel_iou_mode_needs_a_target_mask() -> None:
    p = Perception(PinholeRig(), PerceptionParams(iou_mode="pixel"))
    f = frame()
    target = find_circle(f, p.rig, CircleTargetParams(), p.params)
    obs = p.observe(f)
    assert p.evaluate(obs, target).iou == p.evaluate(obs, target).iou_px
    with pytest.raises(PerceptionError, match="no pixel mask"):
        p.evaluate(obs, replace(target, mask_px=None))
