"""Planar polygon geometry in base-frame metres, vectorised with numpy.

A polygon is an ``(N, 2)`` array of vertices of a closed outline (the last vertex joins
the first; it is not repeated), in either orientation. Points exactly on an edge count
as inside or outside depending on the edge (the usual half-open crossing rule), which
keeps ray and point tests consistent when a ray passes through a vertex.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
import numpy.typing as npt

from dough_framework.errors import DoughError
from dough_framework.types import BoolArray, FloatArray

RayPick = Literal["first", "last", "exit"]


class GeometryError(DoughError):
    """A polygon, point set or direction has the wrong shape or non-finite values."""


def as_polygon(polygon: npt.ArrayLike, what: str = "polygon") -> FloatArray:
    """``polygon`` as a float ``(N, 2)`` array with N >= 3 finite vertices, else raise."""
    poly = np.asarray(polygon, dtype=np.float64)
    if poly.ndim != 2 or poly.shape[1] != 2 or poly.shape[0] < 3:
        raise GeometryError(
            f"{what} must be an (N, 2) array of N >= 3 vertices, got shape {poly.shape}; "
            "pass the outline as x, y columns in metres"
        )
    if not np.all(np.isfinite(poly)):
        raise GeometryError(f"{what} has non-finite vertices; drop NaN/inf rows first")
    return poly


def _as_points(points: npt.ArrayLike, what: str = "points") -> FloatArray:
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim == 1 and pts.shape[0] == 2:
        pts = pts[None, :]
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise GeometryError(f"{what} must be an (N, 2) array of x, y, got shape {pts.shape}")
    return pts


def _edges(poly: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Start points ``a`` and end points ``b`` of every edge."""
    return poly, np.roll(poly, -1, axis=0)


def polygon_signed_area(polygon: npt.ArrayLike) -> float:
    """Shoelace area in m^2: positive for counter-clockwise outlines."""
    a, b = _edges(as_polygon(polygon))
    return float(0.5 * np.sum(a[:, 0] * b[:, 1] - b[:, 0] * a[:, 1]))


def polygon_area(polygon: npt.ArrayLike) -> float:
    """Enclosed area in m^2 (either orientation)."""
    return abs(polygon_signed_area(polygon))


def polygon_centroid(polygon: npt.ArrayLike) -> FloatArray:
    """Area centroid ``(x, y)`` of a simple polygon; raises for a zero-area outline."""
    poly = as_polygon(polygon)
    # Shift to the first vertex so large base-frame offsets do not cost precision.
    origin = poly[0]
    a, b = _edges(poly - origin)
    cross = a[:, 0] * b[:, 1] - b[:, 0] * a[:, 1]
    area2 = float(cross.sum())
    if abs(area2) <= 1e-18:
        raise GeometryError("polygon has zero area; its centroid is undefined")
    c = ((a + b) * cross[:, None]).sum(axis=0) / (3.0 * area2)
    return np.asarray(c + origin, dtype=np.float64)


def equivalent_radius(polygon: npt.ArrayLike) -> float:
    """Radius of the circle with the polygon's area."""
    return float(np.sqrt(polygon_area(polygon) / np.pi))


def unit_directions(n: int, phase: float = 0.0) -> FloatArray:
    """``n`` evenly spaced unit vectors, angle ``phase + 2 pi k / n`` for k = 0..n-1."""
    if n < 1:
        raise GeometryError(f"need at least one direction, got n = {n}")
    angles = phase + 2.0 * np.pi * np.arange(n) / n
    return np.stack([np.cos(angles), np.sin(angles)], axis=1)


def points_in_polygon(points: npt.ArrayLike, polygon: npt.ArrayLike) -> BoolArray:
    """Whether each point lies inside the polygon (crossing-number rule)."""
    pts = _as_points(points)
    a, b = _edges(as_polygon(polygon))
    px, py = pts[:, 0:1], pts[:, 1:2]
    straddles = (a[None, :, 1] > py) != (b[None, :, 1] > py)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_cross = a[None, :, 0] + (py - a[None, :, 1]) * (b[None, :, 0] - a[None, :, 0]) / (
            b[None, :, 1] - a[None, :, 1]
        )
    crossings = np.count_nonzero(straddles & (px < x_cross), axis=1)
    return np.asarray(crossings % 2 == 1)


def distance_to_outline(points: npt.ArrayLike, polygon: npt.ArrayLike) -> FloatArray:
    """Euclidean distance of each point to the nearest edge of the polygon."""
    pts = _as_points(points)
    a, b = _edges(as_polygon(polygon))
    ab = b - a
    len2 = np.einsum("ij,ij->i", ab, ab)
    ap = pts[:, None, :] - a[None, :, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.einsum("nej,ej->ne", ap, ab) / len2[None, :]
    t = np.clip(np.nan_to_num(t, nan=0.0), 0.0, 1.0)
    diff = ap - t[:, :, None] * ab[None, :, :]
    return np.asarray(np.sqrt(np.min(np.einsum("nej,nej->ne", diff, diff), axis=1)))


def signed_distance(points: npt.ArrayLike, polygon: npt.ArrayLike) -> FloatArray:
    """Distance of each point to the outline: negative inside, positive outside."""
    d = distance_to_outline(points, polygon)
    return np.where(points_in_polygon(points, polygon), -d, d)


def ray_crossings(
    origin: npt.ArrayLike, directions: npt.ArrayLike, polygon: npt.ArrayLike
) -> FloatArray:
    """Distances along each ray to every outline crossing ahead of ``origin``.

    ``directions`` is ``(K, 2)`` (normalised here). Returns ``(K, N_edges)`` sorted per
    row, NaN-padded; only crossings at distance > 1e-12 m count. An edge crosses the
    ray's line when its end points lie on strictly different sides under a half-open
    side rule, so a ray through a vertex counts it once and a ray grazing a vertex
    counts it zero or two times, as parity requires.
    """
    o = np.asarray(origin, dtype=np.float64).reshape(2)
    d = _as_points(directions, "directions")
    norms = np.linalg.norm(d, axis=1)
    if np.any(norms <= 0.0) or not np.all(np.isfinite(norms)):
        raise GeometryError("ray directions must be finite and non-zero")
    d = d / norms[:, None]
    a, b = _edges(as_polygon(polygon))
    ao, bo = a - o, b - o
    # side of each vertex w.r.t. each ray's line: cross(d, v - o) > 0
    side_a = d[:, None, 0] * ao[None, :, 1] - d[:, None, 1] * ao[None, :, 0] > 0.0
    side_b = d[:, None, 0] * bo[None, :, 1] - d[:, None, 1] * bo[None, :, 0] > 0.0
    ab = b - a
    denom = d[:, None, 0] * ab[None, :, 1] - d[:, None, 1] * ab[None, :, 0]
    numer = ao[None, :, 0] * ab[None, :, 1] - ao[None, :, 1] * ab[None, :, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = numer / denom
    t = np.where((side_a != side_b) & (denom != 0.0) & (t > 1e-12), t, np.nan)
    return np.sort(t, axis=1)


def ray_polygon_distances(
    origin: npt.ArrayLike, directions: npt.ArrayLike, polygon: npt.ArrayLike, pick: RayPick
) -> FloatArray:
    """Distance along each ray to the picked outline crossing (NaN when none), from the
    crossings of :func:`ray_crossings`: ``first``, the nearest; ``last``, the farthest (the
    outer boundary seen from the origin); ``exit``, the first that leaves the polygon
    (the nearest when the origin is inside, else the second)."""
    from dough_framework.ray_casting import PICKS, picked_crossings  # numba: 0.5 s to import

    poly = as_polygon(polygon)
    o = np.asarray(origin, dtype=np.float64).reshape(2)
    d = _as_points(directions, "directions")
    if pick not in PICKS:
        raise GeometryError(f"unknown crossing pick {pick!r}; use 'first', 'last' or 'exit'")
    t, ok = picked_crossings(o, d, poly, PICKS[pick])
    if not ok:
        raise GeometryError("ray directions must be finite and non-zero")
    return np.asarray(t)


def ray_polygon_distance(
    origin: npt.ArrayLike, direction: npt.ArrayLike, polygon: npt.ArrayLike, pick: RayPick = "last"
) -> float | None:
    """Distance from ``origin`` along ``direction`` to an outline crossing, None if none.

    ``pick`` as in :func:`ray_polygon_distances`; the default ``last`` is the farthest crossing,
    i.e. where the ray finally leaves the shape.
    """
    t = ray_polygon_distances(
        origin, np.asarray(direction, dtype=np.float64).reshape(1, 2), polygon, pick
    )
    return None if np.isnan(t[0]) else float(t[0])


def fill_polygon(polygon: npt.ArrayLike, spacing: float) -> FloatArray:
    """Points of a square lattice of pitch ``spacing`` (m) inside the polygon.

    The lattice is anchored at the polygon's area centroid, so a symmetric outline gives
    a symmetric point set. Returns ``(M, 2)``, possibly empty for a tiny polygon.
    """
    if not spacing > 0.0:
        raise GeometryError(f"fill spacing must be > 0 m, got {spacing}")
    poly = as_polygon(polygon)
    c = polygon_centroid(poly)
    lo = np.floor((poly.min(axis=0) - c) / spacing)
    hi = np.ceil((poly.max(axis=0) - c) / spacing)
    gx = c[0] + spacing * np.arange(lo[0], hi[0] + 1)
    gy = c[1] + spacing * np.arange(lo[1], hi[1] + 1)
    xx, yy = np.meshgrid(gx, gy)
    grid = np.stack([xx.ravel(), yy.ravel()], axis=1)
    return np.asarray(grid[points_in_polygon(grid, poly)])


def circle_polygon(center: npt.ArrayLike, radius: float, n: int = 256) -> FloatArray:
    """A counter-clockwise regular ``n``-gon inscribed in a circle (vertex 0 at +x)."""
    if not radius > 0.0:
        raise GeometryError(f"circle radius must be > 0 m, got {radius}")
    c = np.asarray(center, dtype=np.float64).reshape(2)
    return np.asarray(c + radius * unit_directions(n))
