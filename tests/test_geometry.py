"""Polygon utilities: rays, containment, distances, areas, lattices."""

from __future__ import annotations

import numpy as np
import pytest

from dough_framework.errors import DoughError
from dough_framework.geometry import (
    circle_polygon,
    distance_to_outline,
    equivalent_radius,
    fill_polygon,
    points_in_polygon,
    polygon_area,
    polygon_centroid,
    polygon_signed_area,
    ray_crossings,
    ray_polygon_distance,
    ray_polygon_distances,
    signed_distance,
    unit_directions,
)

SQUARE = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
# a U shape: the notch x in (1, 2), y in (1, 3) is outside
U_SHAPE = np.array([[0, 0], [3, 0], [3, 3], [2, 3], [2, 1], [1, 1], [1, 3], [0, 3]], float)


def test_circle_ray_distance_is_radius_in_every_direction() -> None:
    r, c, n = 0.0508, np.array([0.172, 0.006]), 512
    poly = circle_polygon(c, r, n)
    t = ray_polygon_distances(c, unit_directions(97, phase=0.013), poly, "last")
    assert np.all(np.abs(t - r) <= r * (1 - np.cos(np.pi / n)) + 1e-12)


def test_square_rays_from_inside_and_outside() -> None:
    assert ray_polygon_distance([0.5, 0.5], [1, 0], SQUARE) == pytest.approx(0.5)
    assert ray_polygon_distance([0.25, 0.5], [-1, 0], SQUARE) == pytest.approx(0.25)
    # diagonal through the corner (1, 1): one crossing, not two
    t = ray_crossings([0.5, 0.5], [[1, 1]], SQUARE)
    assert np.count_nonzero(~np.isnan(t)) == 1
    assert t[0, 0] == pytest.approx(np.sqrt(0.5))
    # from outside: enter at 1, leave at 2
    assert ray_polygon_distance([-1, 0.5], [1, 0], SQUARE, "first") == pytest.approx(1.0)
    assert ray_polygon_distance([-1, 0.5], [1, 0], SQUARE, "exit") == pytest.approx(2.0)
    assert ray_polygon_distance([-1, 0.5], [1, 0], SQUARE, "last") == pytest.approx(2.0)
    assert ray_polygon_distance([-1, 0.5], [-1, 0], SQUARE) is None
    # the direction's length does not matter
    assert ray_polygon_distance([0.5, 0.5], [7, 0], SQUARE) == pytest.approx(0.5)


def test_non_convex_first_exit_and_last() -> None:
    o = np.array([0.5, 2.0])  # in the left arm of the U, looking +x across the notch
    assert ray_polygon_distance(o, [1, 0], U_SHAPE, "first") == pytest.approx(0.5)
    assert ray_polygon_distance(o, [1, 0], U_SHAPE, "exit") == pytest.approx(0.5)
    assert ray_polygon_distance(o, [1, 0], U_SHAPE, "last") == pytest.approx(2.5)


def test_grazing_a_vertex_keeps_parity() -> None:
    diamond = np.array([[1.0, 0.0], [2.0, 1.0], [1.0, 2.0], [0.0, 1.0]])
    t = ray_crossings([-1.0, 2.0], [[1, 0]], diamond)  # touches the top vertex only
    assert np.count_nonzero(~np.isnan(t)) % 2 == 0
    t = ray_crossings([-1.0, 1.0], [[1, 0]], diamond)  # through two opposite vertices
    assert np.count_nonzero(~np.isnan(t)) == 2


def test_points_in_polygon() -> None:
    pts = np.array([[0.5, 0.5], [1.5, 0.5], [-0.1, 0.2], [0.99, 0.01]])
    assert points_in_polygon(pts, SQUARE).tolist() == [True, False, False, True]
    assert points_in_polygon(pts, SQUARE[::-1]).tolist() == [True, False, False, True]
    notch = np.array([[1.5, 2.0], [0.5, 2.0], [2.5, 0.5]])
    assert points_in_polygon(notch, U_SHAPE).tolist() == [False, True, True]


def test_signed_distance_to_square() -> None:
    pts = np.array([[0.5, 0.5], [0.5, 0.9], [2.0, 0.5], [2.0, 2.0]])
    sd = signed_distance(pts, SQUARE)
    assert sd == pytest.approx([-0.5, -0.1, 1.0, np.sqrt(2.0)])
    assert distance_to_outline(pts, SQUARE) == pytest.approx(np.abs(sd))


def test_area_and_centroid() -> None:
    assert polygon_signed_area(SQUARE) == pytest.approx(1.0)
    assert polygon_signed_area(SQUARE[::-1]) == pytest.approx(-1.0)
    assert polygon_area(U_SHAPE) == pytest.approx(9.0 - 2.0)
    assert polygon_centroid(SQUARE + [0.172, 0.006]) == pytest.approx([0.672, 0.506])
    # U: the 3x3 square minus the notch (area 2, centre (1.5, 2))
    expected = (np.array([1.5, 1.5]) * 9 - np.array([1.5, 2.0]) * 2) / 7
    assert polygon_centroid(U_SHAPE) == pytest.approx(expected)
    r = 0.0508
    assert equivalent_radius(circle_polygon([0.0, 0.0], r, 720)) == pytest.approx(r, rel=1e-4)


def test_unit_directions_are_even_unit_vectors() -> None:
    d = unit_directions(72)
    assert np.linalg.norm(d, axis=1) == pytest.approx(np.ones(72))
    angles = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    assert np.diff(angles) == pytest.approx(np.full(71, 2 * np.pi / 72))
    assert d[0] == pytest.approx([1.0, 0.0])


def test_fill_polygon_lattice() -> None:
    r, spacing = 0.0508, 0.004
    c = np.array([0.172, 0.006])
    pts = fill_polygon(circle_polygon(c, r), spacing)
    assert np.all(np.linalg.norm(pts - c, axis=1) <= r)
    # one point per spacing^2 of area, within the boundary's share
    assert len(pts) * spacing**2 == pytest.approx(np.pi * r**2, rel=0.05)
    # anchored at the centroid: symmetric under x -> 2 c_x - x
    mirrored = np.column_stack([2 * c[0] - pts[:, 0], pts[:, 1]])
    assert np.allclose(np.sort(mirrored[:, 0]), np.sort(pts[:, 0]))


@pytest.mark.parametrize(
    "bad",
    [np.zeros((2, 2)), np.zeros((4, 3)), np.array([[0, 0], [1, np.nan], [1, 1]])],
)
def test_bad_polygons_raise(bad: np.ndarray) -> None:
    with pytest.raises(DoughError):
        polygon_area(bad)


def test_bad_rays_raise() -> None:
    with pytest.raises(DoughError):
        ray_polygon_distance([0.5, 0.5], [0.0, 0.0], SQUARE)
    with pytest.raises(DoughError):
        polygon_centroid(np.array([[0, 0], [1, 1], [2, 2]], float))


def test_picked_distances_are_the_sorted_crossings_picks() -> None:
    """The compiled picks against the sorted rows of ``ray_crossings`` (repeated
    crossings at vertices included), from inside and outside."""
    rng = np.random.default_rng(3)
    for trial in range(200):
        m = int(rng.integers(3, 60))
        ang = np.sort(rng.uniform(0, 2 * np.pi, m))
        r = rng.integers(2, 8, m) if trial % 2 else rng.uniform(2, 8, m)
        poly = np.round(np.column_stack([r * np.cos(ang), r * np.sin(ang)]), trial % 2 * 9)
        origin = rng.integers(-9, 9, 2).astype(float)
        dirs = rng.integers(-3, 4, (40, 2)).astype(float)
        dirs = dirs[np.any(dirs != 0, axis=1)]
        rows = ray_crossings(origin, dirs, poly)
        count = np.count_nonzero(~np.isnan(rows), axis=1)
        inside = points_in_polygon(origin, poly)[0]
        last = np.where(count > 0, rows[np.arange(len(rows)), np.maximum(count - 1, 0)], np.nan)
        exit_ = rows[:, 0 if inside else 1] if rows.shape[1] > 1 else rows[:, 0]
        for pick, expected in (("first", rows[:, 0]), ("last", last), ("exit", exit_)):
            got = ray_polygon_distances(origin, dirs, poly, pick)
            assert np.array_equal(got, expected, equal_nan=True), (trial, pick)
