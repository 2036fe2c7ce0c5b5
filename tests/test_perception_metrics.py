"""Properties of the perception metrics and polygon helpers."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from dough_framework.errors import PerceptionError
from dough_framework.geometry import polygon_signed_area
from dough_framework.perception.metrics import (
    chamfer,
    disc_points,
    height_at,
    iou_masks,
    iou_outlines,
    max_height,
)
from dough_framework.perception.polygons import ccw, fill, offset, rasterize
from dough_framework.perception.targets import ellipse_polygon

C = np.array([0.17, 0.0])


def circle(r: float, center: np.ndarray = C) -> np.ndarray:
    return ellipse_polygon(center, (r, r), 0.0, 360)


def random_masks(seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    return rng.random((40, 50)) < rng.random(), rng.random((40, 50)) < rng.random()


@pytest.mark.parametrize("seed", range(8))
def test_iou_is_bounded_and_symmetric(seed: int) -> None:
    a, b = random_masks(seed)
    v = iou_masks(a, b)
    assert 0.0 <= v <= 1.0
    assert v == iou_masks(b, a)
    assert iou_masks(a, a) == (1.0 if a.any() else 0.0)
    assert iou_masks(a, ~a) == 0.0


def test_iou_of_masks_with_different_sizes_raises() -> None:
    with pytest.raises(PerceptionError, match="same camera image size"):
        iou_masks(np.ones((4, 4), bool), np.ones((4, 5), bool))


def test_metric_iou_of_concentric_circles() -> None:
    for r, big in [(0.028, 0.0508), (0.04, 0.0572), (0.02, 0.0445)]:
        v = iou_outlines(circle(r), circle(big), C, 0.001, 0.15)
        assert v == pytest.approx((r / big) ** 2, abs=0.01)
    assert iou_outlines(circle(0.03), circle(0.03), C, 0.001, 0.15) == 1.0
    far = circle(0.02, C + [0.1, 0.0])
    assert iou_outlines(circle(0.02), far, C, 0.001, 0.15) == 0.0


def test_metric_iou_is_symmetric_and_orientation_free() -> None:
    a, b = circle(0.03, C + [0.01, 0.0]), ellipse_polygon(C, (0.05, 0.03), 0.4)
    v = iou_outlines(a, b, C, 0.001, 0.15)
    assert 0.0 < v < 1.0
    assert v == iou_outlines(b, a, C, 0.001, 0.15)
    assert v == iou_outlines(a[::-1], b, C, 0.001, 0.15)


def test_rasterised_polygons_keep_their_area() -> None:
    square = np.array([[10.0, 10.0], [110.0, 10.0], [110.0, 50.0], [10.0, 50.0]])
    assert fill((100, 200), square).sum() == 4000
    assert fill((100, 200), square[::-1]).sum() == 4000
    area = rasterize(circle(0.05), C - 0.0995, 0.001, 200).sum() * 1e-6
    assert area == pytest.approx(math.pi * 0.05**2, rel=0.005)


def test_offset_contour_matches_the_pixel_count() -> None:
    mask = np.zeros((200, 200), np.uint8)
    cv2.circle(mask, (100, 100), 40, 1, -1)
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    pts = contours[0].reshape(-1, 2).astype(float)
    assert abs(polygon_signed_area(pts)) < mask.sum() * 0.98  # pixel centres: half a pixel inside
    assert abs(polygon_signed_area(offset(pts, 0.5))) == pytest.approx(mask.sum(), rel=0.01)


def _numpy_offset(poly: np.ndarray, distance: float) -> np.ndarray:
    """``offset`` in numpy (the loops it compiles, array by array)."""
    pts = poly.astype(np.float64)
    edge = np.roll(pts, -1, axis=0) - pts
    length = np.hypot(edge[:, 0], edge[:, 1])
    keep = length > 0
    if np.count_nonzero(keep) < 3:
        return pts
    pts, edge, length = pts[keep], edge[keep], length[keep]
    sign = 1.0 if polygon_signed_area(pts) >= 0 else -1.0
    n_out = sign * np.column_stack([edge[:, 1], -edge[:, 0]]) / length[:, None]
    n_in = np.roll(n_out, 1, axis=0)
    k = 1.0 + np.sum(n_in * n_out, axis=1)
    return pts + distance * (n_in + n_out) / np.maximum(k, 0.5)[:, None]


def test_offset_is_numpys_to_the_bit() -> None:
    rng = np.random.default_rng(5)
    for trial in range(300):
        n = int(rng.integers(1, 80))
        if trial % 2:  # a pixel walk: repeated vertices, right angles, reversals
            poly = np.cumsum(rng.integers(-1, 2, (n, 2)), axis=0)
        else:
            poly = rng.normal(size=(n, 2)) * rng.uniform(1e-3, 1e3)
        for distance in (0.5, -0.5, float(rng.normal())):
            assert np.array_equal(offset(poly, distance), _numpy_offset(poly, distance))


def test_ccw_orders_counter_clockwise() -> None:
    p = circle(0.03)
    assert polygon_signed_area(ccw(p[::-1])) > 0 and np.array_equal(ccw(p), p)


def test_chamfer_is_zero_for_the_disc_itself_and_grows_with_distance() -> None:
    outline = circle(0.05)
    disc = disc_points(outline, 0.004)
    assert len(disc) == pytest.approx(math.pi * 0.05**2 / 0.004**2, rel=0.05)
    assert np.all(disc[:, 2] == 0.0)
    assert chamfer(disc, disc) == 0.0
    lifted = [chamfer(disc + [0.0, 0.0, h], disc) for h in (0.005, 0.01, 0.02)]
    assert lifted == pytest.approx([0.005, 0.01, 0.02])
    rng = np.random.default_rng(1)
    cloud = rng.normal([0.17, 0.0, 0.01], 0.02, (300, 3))
    assert chamfer(cloud, disc) == pytest.approx(chamfer(disc, cloud))
    assert chamfer(cloud, disc) > 0


def test_heights() -> None:
    cloud = np.array([[0.0, 0.0, 0.01], [0.001, 0.0, 0.02], [0.0, 0.001, 0.03], [0.1, 0.1, 0.05]])
    assert max_height(cloud) == 0.05
    assert height_at(cloud, (0.0, 0.0)) == pytest.approx(0.02)
    assert height_at(cloud, (0.1, 0.1), k=1) == pytest.approx(0.05)
    assert height_at(cloud, (0.0, 0.0), k=10) == pytest.approx(cloud[:, 2].mean())
    with pytest.raises(PerceptionError):
        max_height(np.zeros((0, 3)))
    with pytest.raises(PerceptionError):
        height_at(np.zeros((0, 3)), (0.0, 0.0))
