"""The compiled loops of :func:`polygons.offset` (their own module: ``polygons`` is
imported where numba is not wanted): numpy's operations in numpy's order, to the bit."""

from __future__ import annotations

import numpy as np
from numba import njit

from dough_framework.types import FloatArray


@njit(cache=True, nogil=True)
def edges(pts: FloatArray) -> tuple[FloatArray, FloatArray]:  # pragma: no cover (compiled)
    """Each vertex's edge to the next (the last one's to the first) and its length."""
    n = pts.shape[0]
    edge = np.empty((n, 2))
    length = np.empty(n)
    for i in range(n):
        j = (i + 1) % n
        edge[i, 0] = pts[j, 0] - pts[i, 0]
        edge[i, 1] = pts[j, 1] - pts[i, 1]
        length[i] = np.hypot(edge[i, 0], edge[i, 1])
    return edge, length


@njit(cache=True, nogil=True)
def mitred(
    pts: FloatArray, edge: FloatArray, length: FloatArray, sign: float, distance: float
) -> FloatArray:  # pragma: no cover (compiled)
    """The vertices moved ``distance`` along the sum of the outward normals of the edges
    arriving and leaving, divided by ``max(1 + their dot product, 0.5)`` (NaN stays)."""
    n = pts.shape[0]
    normal = np.empty((n, 2))  # outward normal of each vertex's leaving edge
    for i in range(n):
        normal[i, 0] = sign * edge[i, 1] / length[i]
        normal[i, 1] = sign * -edge[i, 0] / length[i]
    out = np.empty((n, 2))
    for i in range(n):
        p = (i - 1) % n  # the edge arriving at vertex i
        k = 1.0 + (normal[p, 0] * normal[i, 0] + normal[p, 1] * normal[i, 1])
        m = k if k > 0.5 or np.isnan(k) else 0.5
        for d in range(2):
            out[i, d] = pts[i, d] + distance * (normal[p, d] + normal[i, d]) / m
    return out
