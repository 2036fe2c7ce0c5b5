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


def offset_outward(poly: FloatArray, distance: float) -> FloatArray:
    """Move every vertex ``distance`` along its outward normal (from its neighbours).

    Contours traced through boundary-pixel centres lie half a pixel inside the true
    edge; offsetting them by 0.5 px gives an outline whose area matches the pixels.
    """
    if len(poly) < 3:
        return poly.astype(np.float64)
    sign = 1.0 if signed_area(poly) >= 0 else -1.0
    tangent = np.roll(poly, -1, axis=0) - np.roll(poly, 1, axis=0)
    norm = np.hypot(tangent[:, 0], tangent[:, 1])
    normal = np.zeros_like(tangent, dtype=np.float64)
    ok = norm > 0
    normal[ok, 0] = tangent[ok, 1] / norm[ok]
    normal[ok, 1] = -tangent[ok, 0] / norm[ok]
    out: FloatArray = poly + sign * distance * normal
    return out


def rasterize(poly: FloatArray, origin: npt.ArrayLike, cell: float, size: int) -> BoolArray:
    """Cells of a ``size x size`` grid (cell ``(i, j)`` centred at ``origin + (j, i) *
    cell``) whose centres lie inside ``poly``; sub-cell vertex precision."""
    grid = np.zeros((size, size), dtype=np.uint8)
    if len(poly) >= 3:
        shift = 4
        pts = (poly - np.asarray(origin, dtype=np.float64)) / cell * (1 << shift)
        cv2.fillPoly(grid, [np.rint(pts).astype(np.int32)], 1, lineType=cv2.LINE_8, shift=shift)
    return grid.astype(bool)
