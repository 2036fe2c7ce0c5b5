"""Perception through the pinhole rig on synthetic RGB-D frames with known truth."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from dough_framework.geometry import polygon_centroid, polygon_signed_area
from dough_framework.perception.params import PerceptionParams
from dough_framework.perception.pipeline import Perception
from dough_framework.perception.rig import PinholeRig
from dough_framework.perception.synthetic import Blob, Scene, render
from dough_framework.perception.targets import (
    INCH,
    CircleTargetParams,
    EllipseTargetParams,
    MaskTargetParams,
    design_outline,
    find_circle,
    find_ellipse,
    find_mask,
)
from dough_framework.types import Frame

CENTER = (0.172, 0.006)
GREEN = (40, 120, 30)
COLOURS = {
    "green": GREEN,
    "orange": (10, 90, 220),
    "purple": (110, 40, 100),
    "red": (40, 40, 200),
    "yellow": (40, 210, 235),
    "blue": (190, 100, 20),
}
FOCAL_PX_PER_M = 610.0 / 0.6  # synthetic camera: 610 px focal length, 0.6 m above the plate


def seen_area(radius: float, height: float) -> float:
    """Plate-plane area of a cylinder top seen from 0.6 m (perspective enlarges it)."""
    return math.pi * (radius * 0.6 / (0.6 - height)) ** 2


@pytest.fixture
def perception() -> Perception:
    return Perception(PinholeRig(), PerceptionParams())


def one_blob(**scene: object) -> Frame:
    return render(Scene(blobs=[Blob(CENTER, 0.028, 0.018, GREEN)], **scene))  # type: ignore[arg-type]


def test_pinhole_pipeline_matches_the_ground_truth(perception: Perception) -> None:
    frame = one_blob(roll_deg=7.0)
    target = find_circle(frame, perception.rig, CircleTargetParams(), perception.params)
    assert np.hypot(*(target.center - CENTER)) < 0.001
    assert float(target.params["diameter_m"]) == pytest.approx(4 * INCH, rel=0.02)  # type: ignore[arg-type]
    obs = perception.observe(frame)
    assert obs.n_fragments == 1
    assert polygon_signed_area(obs.outline) > 0  # counter-clockwise in the base frame
    assert obs.fragment_areas_m2[0] == pytest.approx(seen_area(0.028, 0.018), rel=0.03)
    assert abs(polygon_signed_area(obs.outline)) == pytest.approx(
        obs.fragment_areas_m2[0], rel=0.03
    )
    assert np.hypot(*(polygon_centroid(obs.outline) - CENTER)) < 0.001
    metrics = perception.evaluate(obs, target)
    assert metrics.max_height == pytest.approx(0.018, abs=0.0015)
    expected_iou = seen_area(0.028, 0.018) / (math.pi * (2 * INCH) ** 2)
    assert metrics.iou == pytest.approx(expected_iou, abs=0.02)
    assert metrics.iou_px == pytest.approx(expected_iou, abs=0.03)
    assert metrics.chamfer > 0
    assert metrics.n_fragments == 1


@pytest.mark.parametrize("name", sorted(COLOURS))
def test_every_dough_colour_segments_to_its_area(perception: Perception, name: str) -> None:
    frame = render(Scene(blobs=[Blob(CENTER, 0.03, 0.015, COLOURS[name])], noise=3.0))
    obs = perception.observe(frame)
    assert obs.n_fragments == 1
    assert obs.fragment_areas_m2[0] == pytest.approx(seen_area(0.03, 0.015), rel=0.04)


def test_shadows_do_not_join_the_mask(perception: Perception) -> None:
    plain = perception.observe(one_blob())
    shaded = perception.observe(one_blob(shadow=0.45))
    assert shaded.n_fragments == 1
    assert shaded.fragment_areas_m2[0] == pytest.approx(plain.fragment_areas_m2[0], rel=0.01)


def test_dough_on_the_printed_outline_keeps_its_shape(perception: Perception) -> None:
    on_line = (CENTER[0] + 2 * INCH, CENTER[1])  # blob centred on the printed circle
    frame = render(Scene(blobs=[Blob(on_line, 0.025, 0.012, GREEN)]))
    obs = perception.observe(frame)
    assert obs.n_fragments == 1
    assert obs.fragment_areas_m2[0] == pytest.approx(seen_area(0.025, 0.012), rel=0.03)
    # the top is seen 12 mm above the plate: off-axis it shifts outward by parallax
    seen = np.array(CENTER) + (np.array(on_line) - CENTER) * 0.6 / (0.6 - 0.012)
    assert np.hypot(*(polygon_centroid(obs.outline) - seen)) < 0.0005


def test_circle_found_when_dough_hides_part_of_the_outline(perception: Perception) -> None:
    r = 2 * INCH
    blobs = [
        Blob((CENTER[0] + r, CENTER[1]), 0.03, 0.018, GREEN),
        Blob((CENTER[0] - 0.7 * r, CENTER[1] + 0.7 * r), 0.03, 0.015, COLOURS["blue"]),
        Blob((CENTER[0], CENTER[1] - r), 0.025, 0.015, COLOURS["purple"]),
    ]
    frame = render(Scene(blobs=blobs))
    target = find_circle(frame, perception.rig, CircleTargetParams(), perception.params)
    assert float(target.params["radius_px"]) == pytest.approx(r * FOCAL_PX_PER_M, abs=1.5)  # type: ignore[arg-type]
    assert np.hypot(*(target.center - CENTER)) < 0.0015
    obs = perception.observe(frame)
    assert obs.n_fragments == 3
    assert obs.fragment_areas_m2 == sorted(obs.fragment_areas_m2, reverse=True)
    assert set(np.unique(obs.labels)) == {0, 1, 2, 3}
    assert np.array_equal(obs.mask, obs.labels == 1)


def test_designed_targets_do_not_need_detection(perception: Perception) -> None:
    frame = render(Scene(target_radius=0.0))  # a blank sheet
    for inch in (3.5, 4.0, 4.5):
        params = CircleTargetParams(diameter_in=inch, detect=False)
        target = find_circle(frame, perception.rig, params, perception.params)
        assert abs(polygon_signed_area(target.outline)) == pytest.approx(
            math.pi * (inch * INCH / 2) ** 2, rel=0.002
        )
        assert target.mask_px is not None
        assert target.mask_px.sum() == pytest.approx(
            math.pi * (inch * INCH / 2 * FOCAL_PX_PER_M) ** 2, rel=0.02
        )


def test_ellipse_is_fitted_to_its_printed_outline(perception: Perception) -> None:
    params = EllipseTargetParams(axes_in=[4.5, 3.0], angle_deg=30.0)
    outline = design_outline(params)
    frame = render(Scene(target_radius=0.0))
    px = perception.rig.plate_to_pixel(outline, frame)
    cv2.polylines(frame.color, [np.rint(px).astype(np.int32)], True, (35, 35, 38), 1)
    found = find_ellipse(frame, perception.rig, params, perception.params)
    assert abs(polygon_signed_area(found.outline)) == pytest.approx(
        abs(polygon_signed_area(outline)), rel=0.04
    )
    assert np.hypot(*(found.center - CENTER)) < 0.001
    axes = sorted(float(a) for a in found.params["axes_px"])  # type: ignore[union-attr]
    assert axes[1] / axes[0] == pytest.approx(4.5 / 3.0, rel=0.04)


def test_mask_image_target_is_placed_by_config(perception: Perception, tmp_path: Path) -> None:
    image = np.zeros((200, 300), np.uint8)
    cv2.rectangle(image, (50, 60), (249, 139), 255, thickness=-1)  # 200 x 80 px
    path = tmp_path / "rect.png"
    cv2.imwrite(str(path), image)
    params = MaskTargetParams(path=str(path), mm_per_px=0.5, center_m=[0.18, 0.0])
    outline = design_outline(params)
    assert polygon_signed_area(outline) == pytest.approx(0.100 * 0.040, rel=0.01)
    assert np.ptp(outline[:, 0]) == pytest.approx(0.100, abs=0.001)  # columns along +x
    target = find_mask(render(Scene()), perception.rig, outline, params)
    assert np.allclose(target.center, [0.18, 0.0], atol=0.001)


def test_same_frame_same_result(perception: Perception) -> None:
    frame = render(Scene(blobs=[Blob(CENTER, 0.03, 0.018, GREEN)], noise=4.0))
    again = render(Scene(blobs=[Blob(CENTER, 0.03, 0.018, GREEN)], noise=4.0))
    assert np.array_equal(frame.color, again.color)
    target = find_circle(frame, perception.rig, CircleTargetParams(), perception.params)
    a, b = perception.observe(frame), Perception(PinholeRig(), PerceptionParams()).observe(again)
    assert np.array_equal(a.cloud, b.cloud) and np.array_equal(a.outline, b.outline)
    assert perception.evaluate(a, target) == perception.evaluate(b, target)


def test_frame_calibration_wins_unless_overridden() -> None:
    frame = one_blob()
    assert frame.camera_to_base is not None
    moved = frame.camera_to_base.copy()
    moved[0, 3] += 0.05
    own = PinholeRig(camera_to_base=moved)
    forced = PinholeRig(camera_to_base=moved, override_frame=True)
    uv = [[320.0, 240.0]]
    assert np.allclose(own.pixel_to_plate(uv, frame), [CENTER], atol=1e-3)
    assert np.allclose(forced.pixel_to_plate(uv, frame), [[CENTER[0] + 0.05, CENTER[1]]], atol=1e-3)
    xy = np.array([[0.15, 0.02], [0.2, -0.03]])
    assert np.allclose(own.pixel_to_plate(own.plate_to_pixel(xy, frame), frame), xy)
