"""Perception on the original rig's real captures (skipped without ../shared)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from reference_data import CAPTURES

from dough_framework.errors import PerceptionError
from dough_framework.geometry import polygon_centroid
from dough_framework.perception.params import PerceptionParams
from dough_framework.perception.pipeline import Perception
from dough_framework.perception.rig import AffineRig, PinholeRig
from dough_framework.perception.targets import CircleTargetParams, find_circle
from dough_framework.types import Frame

BLOBS = [f"{c}{i}" for c in ("green", "orange", "purple") for i in (1, 2, 3)]

pytestmark = pytest.mark.skipif(not CAPTURES.is_dir(), reason="../shared reference data absent")


def read(path: Path) -> np.ndarray:
    image = cv2.imread(str(path))
    assert image is not None, path
    return np.asarray(image, dtype=np.uint8)


def blob_frame(name: str, with_points: bool = True) -> Frame:
    color = read(CAPTURES / "dough-colors" / f"{name}.png")
    points = np.load(CAPTURES / "dough-colors" / f"pc-{name}.npy") if with_points else None
    return Frame(index=1, stamp=0.0, color=color, points_camera=points)


def target_frame(inch: int) -> Frame:
    return Frame(index=0, stamp=0.0, color=read(CAPTURES / "targets" / f"d{inch}.png"))


@pytest.fixture(scope="module")
def perception() -> Perception:
    return Perception(AffineRig(), PerceptionParams())


@pytest.mark.parametrize("name", BLOBS)
def test_each_blob_is_one_fragment_of_the_originals_size(perception: Perception, name: str) -> None:
    obs = perception.observe(blob_frame(name))
    assert obs.n_fragments == 1
    area_px = int(obs.mask.sum())
    # The original any-channel<70 rule gives 4.2-5.2 k px^2 (contour area) on these.
    assert 4200 <= area_px <= 5600
    assert 0.0035 <= obs.fragment_areas_m2[0] <= 0.0055  # about 0.93 mm^2 per pixel
    assert set(np.unique(obs.labels)) == {0, 1}


@pytest.mark.parametrize("inch", [5, 6, 7, 8])
def test_target_sheets_have_no_dough(perception: Perception, inch: int) -> None:
    with pytest.raises(PerceptionError, match="no dough in frame 0"):
        perception.observe(target_frame(inch), need_cloud=False)


@pytest.mark.parametrize(("inch", "radius"), [(5, 64), (6, 76), (7, 90), (8, 103)])
def test_target_radius_and_metric_diameter(inch: int, radius: int) -> None:
    params = CircleTargetParams(diameter_in=float(inch))
    target = find_circle(target_frame(inch), AffineRig(), params, PerceptionParams())
    assert abs(float(target.params["radius_px"]) - radius) <= 2  # type: ignore[arg-type]
    assert target.params["detected_by_fit"] == 0.0
    diameter = float(target.params["diameter_m"])  # type: ignore[arg-type]
    assert diameter == pytest.approx(inch * 0.0254, rel=0.06)  # about 1 mm per pixel
    assert target.mask_px is not None
    assert target.mask_px.sum() == pytest.approx(np.pi * radius**2, rel=0.05)


def test_affine_rig_maps_the_target_centre_and_round_trips() -> None:
    rig = AffineRig()
    frame = target_frame(5)
    xy = rig.pixel_to_plate([[360.0, 220.0]], frame)[0]
    assert np.hypot(xy[0] - 0.172, xy[1] - 0.006) < 0.002
    uv = np.array([[170.0, 0.0], [540.0, 320.0], [360.0, 220.0]])
    assert np.allclose(rig.plate_to_pixel(rig.pixel_to_plate(uv, frame), frame), uv)
    # image u runs along base -y, v along base -x
    d = rig.pixel_to_plate([[361.0, 220.0], [360.0, 221.0]], frame) - xy
    assert d[0, 1] < 0 and abs(d[0, 0]) < abs(d[0, 1])
    assert d[1, 0] < 0 and abs(d[1, 1]) < abs(d[1, 0])


def test_pinhole_fallback_agrees_with_the_affine_rig() -> None:
    frame = target_frame(5)
    u, v = np.meshgrid(np.linspace(180, 530, 8), np.linspace(10, 310, 6))
    uv = np.column_stack([u.ravel(), v.ravel()])
    gap = PinholeRig().pixel_to_plate(uv, frame) - AffineRig().pixel_to_plate(uv, frame)
    assert np.max(np.hypot(gap[:, 0], gap[:, 1])) < 0.003


@pytest.mark.parametrize("name", BLOBS)
def test_real_clouds_sit_on_the_plate_in_the_base_frame(name: str) -> None:
    raw = AffineRig().cloud_base(blob_frame(name))
    z = raw[:, 2]
    assert abs(np.percentile(z, 1)) < 0.003  # the blob's rim touches the plate
    assert 0.015 <= z.max() <= 0.04  # 1.6-2 cm moulded dough (plasticine a bit taller)


@pytest.mark.parametrize("name", ["green1", "orange2", "purple3"])
def test_filtered_cloud_lies_under_the_dough_outline(perception: Perception, name: str) -> None:
    obs = perception.observe(blob_frame(name))
    assert len(obs.cloud) > 100
    assert np.all(obs.cloud[:, 2] >= perception.params.plate_height_m)
    gap = obs.cloud[:, :2].mean(axis=0) - polygon_centroid(obs.outline)
    assert np.hypot(*gap) < 0.005
    target = find_circle(
        blob_frame(name, False), perception.rig, CircleTargetParams(detect=False), perception.params
    )
    metrics = perception.evaluate(obs, target)
    assert 0.015 <= metrics.max_height <= 0.04
    assert metrics.max_height == pytest.approx(obs.cloud[:, 2].max())


def test_same_frame_gives_the_same_observation(perception: Perception) -> None:
    a = perception.observe(blob_frame("purple2"))
    b = Perception(AffineRig(), PerceptionParams()).observe(blob_frame("purple2"))
    assert np.array_equal(a.labels, b.labels)
    assert np.array_equal(a.outline, b.outline)
    assert np.array_equal(a.cloud, b.cloud)
