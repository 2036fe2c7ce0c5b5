"""Polygon helpers for perception: orientation, mitred offsets, unbiased rasterisation
(outlines as ``(N, 2)`` float arrays; areas and centroids: ``dough_framework.geometry``)."""

from __future__ import annotations

import cv2
import numpy as np
import numpy.typing as npt

from dough_framework.geometry import polygon_signed_area
from dough_framework.types import BoolArray, FloatArray


def ccw(poly: FloatArray) -> FloatArray:
    """The polygon with counter-clockwise vertex order."""
    return poly if polygon_signed_area(poly) >= 0 else poly[::-1].copy()


def offset(poly: FloatArray, distance: float) -> FloatArray:
    """The polygon grown by ``distance`` (shrunk when negative), mitred at the vertices
    (miters limited to twice the distance at sharp turns); repeated vertices dropped.

    Contours traced through boundary-pixel centres lie half a pixel inside the true
    edge: ``offset(contour, 0.5)`` has the area of the pixels. ``fill`` uses
    ``offset(poly, -0.5)`` so that a filled polygon has its own area in pixels.
    """
    from dough_framework.perception.offsets import edges, mitred  # numba: 0.5 s to import

    pts = poly.astype(np.float64)
    edge, length = edges(pts)
    keep = length > 0
    kept = np.count_nonzero(keep)
    if kept < 3:
        return pts
    if kept < len(pts):
        pts, edge, length = pts[keep], edge[keep], length[keep]
    sign = 1.0 if polygon_signed_area(pts) >= 0 else -1.0
    return mitred(pts, edge, length, sign, distance)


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
