"""Exact k nearest neighbours of small point sets, compiled with numba.

:func:`distances` and :func:`nearest` return what ``cKDTree(points).query(queries, k)``
returns, bit for bit: squared distances summed coordinate by coordinate (as cKDTree
does), then the square root. The search bins the points on an xy grid and visits rings
of cells outward from each query until the nearest unvisited cell (and, in z, the
points' box) lies beyond the k-th distance found, which for one frame's cloud (hundreds
of points, neighbours close by) costs a third to a half of building and querying a
tree. When the k-th and (k+1)-th nearest distances of some query tie, which neighbour
cKDTree returns depends on its tree, so :func:`nearest` then hands the query to cKDTree
itself. Points equally near inside the k may come in another order than cKDTree's
(the callers take means and medians).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from numba import njit

from dough_framework.errors import PerceptionError
from dough_framework.types import FloatArray

#: Points per grid cell, on average over the cloud's xy bounding box.
CELL_POINTS = 2.0


@njit(cache=True)
def _grid(
    queries: FloatArray, points: FloatArray, k: int, cell: float
) -> tuple[FloatArray, npt.NDArray[np.int64], bool]:  # pragma: no cover (compiled)
    """Squared distances and indices of the k nearest points of every query, nearest
    first, and whether some query's k-th and (k+1)-th nearest distances tie. The
    points are binned on an xy grid of ``cell``; each query visits rings of cells
    outward until no unvisited point can be nearer (:func:`_unvisited`)."""
    n, m, dims = points.shape[0], queries.shape[0], points.shape[1]
    lo, hi = _bounds(points)
    x0, y0 = lo[0], lo[1]
    nx = int((hi[0] - x0) / cell) + 1
    ny = int((hi[1] - y0) / cell) + 1
    ids = np.empty(n, dtype=np.int64)
    start = np.zeros(nx * ny + 1, dtype=np.int64)
    for i in range(n):
        ix = min(int((points[i, 0] - x0) / cell), nx - 1)
        iy = min(int((points[i, 1] - y0) / cell), ny - 1)
        ids[i] = iy * nx + ix
        start[ids[i] + 1] += 1
    start = np.cumsum(start)
    members = np.argsort(ids, kind="mergesort")
    binned = points[members]  # the points cell by cell
    keep = min(k + 1, n)  # one more than k: a tie at the k-th shows
    out_d = np.empty((m, k))
    out_i = np.empty((m, k), dtype=np.int64)
    best_d = np.empty(keep)
    best_i = np.empty(keep, dtype=np.int64)
    tied = False
    for j in range(m):
        q = queries[j]
        qx = int(np.floor((q[0] - x0) / cell))
        qy = int(np.floor((q[1] - y0) / cell))
        gap = 0.0  # squared distance to the points' box in the coordinates after x, y
        for d in range(2, q.shape[0]):
            u = max(lo[d] - q[d], q[d] - hi[d], 0.0)
            gap += u * u
        best_d[:] = np.inf
        count = 0
        r = 0
        while True:
            for gy in range(max(qy - r, 0), min(qy + r, ny - 1) + 1):
                edge = gy == qy - r or gy == qy + r
                step = 1 if edge else 2 * r
                for gx in range(qx - r, qx + r + 1, max(step, 1)):
                    if gx < 0 or gx >= nx:
                        continue
                    g = gy * nx + gx
                    for s in range(start[g], start[g + 1]):
                        d2 = 0.0  # summed coordinate by coordinate, as cKDTree does
                        for d in range(dims):
                            u = q[d] - binned[s, d]
                            d2 += u * u
                        if count < keep or d2 < best_d[keep - 1]:
                            pos = min(count, keep - 1)
                            while pos > 0 and best_d[pos - 1] > d2:
                                best_d[pos] = best_d[pos - 1]
                                best_i[pos] = best_i[pos - 1]
                                pos -= 1
                            best_d[pos] = d2
                            best_i[pos] = members[s]
                            count = min(count + 1, keep)
            bound = _unvisited(q, x0, y0, cell, qx, qy, r, nx, ny, gap)
            if bound == np.inf or (count == keep and best_d[keep - 1] < bound):
                break
            r += 1
        if keep > k and best_d[k] == best_d[k - 1]:
            tied = True
        out_d[j] = best_d[:k]
        out_i[j] = best_i[:k]
    return out_d, out_i, tied


@njit(cache=True)
def _bounds(points: FloatArray) -> tuple[FloatArray, FloatArray]:  # pragma: no cover (compiled)
    """The smallest and largest coordinates of the points."""
    lo, hi = points[0].copy(), points[0].copy()
    for i in range(1, points.shape[0]):
        for d in range(points.shape[1]):
            lo[d] = min(lo[d], points[i, d])
            hi[d] = max(hi[d], points[i, d])
    return lo, hi


@njit(cache=True)
def _unvisited(
    q: FloatArray,
    x0: float,
    y0: float,
    cell: float,
    qx: int,
    qy: int,
    r: int,
    nx: int,
    ny: int,
    gap: float,
) -> float:  # pragma: no cover (compiled)
    """A lower bound on the squared distance from ``q`` to every point in the grid's
    cells outside rings 0..r around cell (qx, qy) (inf when there is none): the
    distance to the nearest side of the visited square with grid cells beyond it, plus
    ``gap``, shrunk to stay below the computed distances."""
    fx, fy = q[0] - x0, q[1] - y0
    near = np.inf
    if qx - r > 0:
        near = min(near, fx - (qx - r) * cell)
    if qx + r < nx - 1:
        near = min(near, (qx + r + 1) * cell - fx)
    if qy - r > 0:
        near = min(near, fy - (qy - r) * cell)
    if qy + r < ny - 1:
        near = min(near, (qy + r + 1) * cell - fy)
    if near == np.inf:
        return np.inf
    near = max(near - 1e-9 * (abs(fx) + abs(fy) + (r + 1) * cell), 0.0)
    return (near * near + gap) * (1.0 - 1e-9)


def _search(
    points: FloatArray, queries: FloatArray, k: int
) -> tuple[FloatArray, npt.NDArray[np.int64], bool]:
    if not 1 <= k <= len(points):
        raise PerceptionError(f"cannot find {k} nearest of {len(points)} points")
    pts = np.ascontiguousarray(points, dtype=np.float64)
    wx, wy = np.ptp(pts[:, 0]), np.ptp(pts[:, 1])
    cell = max(math.sqrt(wx * wy * CELL_POINTS / len(pts)), max(wx, wy) / len(pts), 1e-9)
    return _grid(np.ascontiguousarray(queries, dtype=np.float64), pts, k, cell)


def distances(points: FloatArray, queries: FloatArray, k: int = 1) -> FloatArray:
    """Distances ``(M, k)`` from each of ``queries`` to its ``k`` nearest ``points``
    (both ``(N, D)``, D >= 2), nearest first: cKDTree's."""
    return np.sqrt(_search(points, queries, k)[0])


def nearest(
    points: FloatArray, queries: FloatArray, k: int = 1
) -> tuple[FloatArray, npt.NDArray[np.int64]]:
    """:func:`distances` and the indices ``(M, k)`` of those points: cKDTree's (up to
    the order of equally near points)."""
    d2, idx, tied = _search(points, queries, k)
    if tied:
        from scipy.spatial import cKDTree  # 0.4-0.9 s to import; ties are rare

        dist, found = cKDTree(points).query(queries, k=k)
        return dist.reshape(len(queries), k), found.reshape(len(queries), k)
    return np.sqrt(d2), idx
