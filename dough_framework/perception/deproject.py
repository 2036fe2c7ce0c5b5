"""Depth pixels to camera-frame points, compiled with numba (its own module: the rig
calibrations are imported where numba is not wanted)."""

from __future__ import annotations

import numpy as np
from numba import njit

from dough_framework.types import BoolArray, FloatArray


@njit(cache=True, nogil=True)
def depth_points(
    depth: np.ndarray, inside: BoolArray, x0: int, y0: int, camera: FloatArray
) -> FloatArray:  # pragma: no cover (compiled)
    """(x, y, z) of the pixels with ``depth > 0`` and ``inside`` (pixel (u, v) at
    ``(x0 + u, y0 + v)``; ``camera`` is fx, fy, cx, cy, depth scale)."""
    fx, fy, cx, cy, scale = camera
    h, w = depth.shape
    n = 0
    for v in range(h):
        for u in range(w):
            n += depth[v, u] > 0 and inside[v, u]
    out = np.empty((n, 3))
    i = 0
    for v in range(h):
        for u in range(w):
            if depth[v, u] > 0 and inside[v, u]:
                z = np.float64(depth[v, u]) * scale
                out[i, 0] = (x0 + u - cx) * z / fx
                out[i, 1] = (y0 + v - cy) * z / fy
                out[i, 2] = z
                i += 1
    return out
