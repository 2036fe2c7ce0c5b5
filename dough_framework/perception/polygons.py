"""Small polygon helpers for perception (outlines as ``(N, 2)`` float arrays)."""

from __future__ import annotations

import cv2
import numpy as np
import numpy.typing as npt

from dough_framework.types import BoolArray, FloatArray


def signed_area(poly: FloatArray) -> float:
    """Shoelace area; positive for counter-clockwise vertices (x right, y up)."""
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def polygon_centroid(poly: FloatArray) -> FloatArray:
    """Area centroid of a simple polygon (vertex mean when its area is zero)."""
    x, y = poly[:, 0], poly[:, 1]
    cross = x * np.roll(y, -1) - np.roll(x, -1) * y
    a = cross.sum() / 2
    if abs(a) < 1e-300:
        out: FloatArray = poly.mean(axis=0)
        return out
    cx = np.sum((x + np.roll(x, -1)) * cross) / (6 * a)
    cy = np.sum((y + np.roll(y, -1)) * cross) / (6 * a)
    return np.array([cx, cy])


def ccw(poly: FloatArray) -> FloatArray:
    """The polygon with counter-clockwise vertex order."""
    return poly if signed_area(poly) >= 0 else poly[::-1].copy()


def offset(poly: FloatArray, distance: float) -> FloatArray:
    """The polygon grown by ``distance`` (shrunk when negative), mitred at the vertices
    (miters limited to twice the distance at sharp turns); repeated vertices dropped.

    Contours traced through boundary-pixel centres lie half a pixel inside the true
    edge: ``offset(contour, 0.5)`` has the area of the pixels. ``fill`` uses
    ``offset(poly, -0.5)`` so that a filled polygon has its own area in pixels.
    """
    pts = poly.astype(np.float64)
    edge = np.roll(pts, -1, axis=0) - pts
    length = np.hypot(edge[:, 0], edge[:, 1])
    keep = length > 0
    if np.count_nonzero(keep) < 3:
        return pts
    pts, edge, length = pts[keep], edge[keep], length[keep]
    sign = 1.0 if signed_area(pts) >= 0 else -1.0
    n_out = sign * np.column_stack([edge[:, 1], -edge[:, 0]]) / length[:, None]
    n_in = np.roll(n_out, 1, axis=0)  # normal of the edge arriving at each vertex
    k = 1.0 + np.sum(n_in * n_out, axis=1)
    out: FloatArray = pts + distance * (n_in + n_out) / np.maximum(k, 0.5)[:, None]
    return out


def fill(shape: tuple[int, int], poly: FloatArray) -> BoolArray:
    """Pixels (cell centres at integer coordinates) inside ``poly`` (pixel units)."""
    grid = np.zeros(shape, dtype=np.uint8)
    if len(poly) >= 3:
        shift = 4
        pts = np.rint(offset(poly, -0.5) * (1 << shift)).astype(np.int32)
        cv2.fillPoly(grid, [pts], 1, lineType=cv2.LINE_8, shift=shift)
    return grid.astype(bool)


def rasterize(poly: FloatArray, origin: npt.ArrayLike, cell: float, size: int) -> BoolArray:
    """Cells of a ``size x size`` grid (cell ``(i, j)`` centred at ``origin + (j, i) *
    cell``) whose centres lie inside ``poly``."""
    return fill((size, size), (poly - np.asarray(origin, dtype=np.float64)) / cell)
