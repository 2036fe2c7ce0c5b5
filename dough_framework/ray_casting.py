"""Rays against one polygon, compiled with numba (its own module: ``geometry`` is
imported where numba is not wanted). The arithmetic is :func:`geometry.ray_crossings`'s
and :func:`geometry.points_in_polygon`'s, operation for operation, so the distances are
the same numbers; only the picked crossing of each ray is kept, without sorting."""

from __future__ import annotations

import numpy as np
from numba import njit

from dough_framework.types import FloatArray

#: ``pick`` codes of :func:`picked_crossings`.
PICKS = {"first": 0, "last": 1, "exit": 2}


@njit(cache=True, nogil=True, error_model="numpy")
def inside(point: FloatArray, poly: FloatArray) -> bool:  # pragma: no cover (compiled)
    """Whether ``point`` lies inside ``poly`` (the crossing-number rule)."""
    n = poly.shape[0]
    px, py = point[0], point[1]
    crossings = 0
    for j in range(n):
        ax, ay = poly[j, 0], poly[j, 1]
        bx, by = poly[(j + 1) % n, 0], poly[(j + 1) % n, 1]
        if (ay > py) != (by > py) and px < ax + (py - ay) * (bx - ax) / (by - ay):
            crossings += 1
    return crossings % 2 == 1


@njit(cache=True, nogil=True, error_model="numpy")
def picked_crossings(
    origin: FloatArray, directions: FloatArray, poly: FloatArray, pick: int
) -> tuple[FloatArray, bool]:  # pragma: no cover (compiled)
    """Per ray (directions normalised here): the nearest (``pick`` 0), farthest (1) or
    exiting (2: the nearest when ``origin`` is inside, else the second nearest)
    crossing farther than 1e-12, NaN when there is none; and whether every direction
    had a finite, positive length."""
    n = poly.shape[0]
    ox, oy = origin[0], origin[1]
    rank = 0 if pick != 2 or inside(origin, poly) else 1
    out = np.full(directions.shape[0], np.nan)
    ok = True
    for r in range(directions.shape[0]):
        norm = np.sqrt(directions[r, 0] * directions[r, 0] + directions[r, 1] * directions[r, 1])
        ok &= norm > 0.0 and np.isfinite(norm)
        dx, dy = directions[r, 0] / norm, directions[r, 1] / norm
        lo, second, hi = np.inf, np.inf, -np.inf  # the two nearest (repeats count), farthest
        found = 0
        for j in range(n):
            ax, ay = poly[j, 0], poly[j, 1]
            bx, by = poly[(j + 1) % n, 0], poly[(j + 1) % n, 1]
            aox, aoy, box, boy = ax - ox, ay - oy, bx - ox, by - oy
            side_a = dx * aoy - dy * aox > 0.0
            side_b = dx * boy - dy * box > 0.0
            abx, aby = bx - ax, by - ay
            denom = dx * aby - dy * abx
            if side_a == side_b or denom == 0.0:
                continue
            t = (aox * aby - aoy * abx) / denom
            if not t > 1e-12:
                continue
            found += 1
            hi = max(hi, t)
            if t < lo:
                lo, second = t, lo
            elif t < second:
                second = t
        if pick == 1:
            out[r] = hi if found > 0 else np.nan
        elif found > rank:
            out[r] = lo if rank == 0 else second
    return out, ok
