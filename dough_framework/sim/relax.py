"""Slope relaxation of a height field: conservative fluxes between 8-neighbours.

Between two neighbouring cells at distance ``d`` (one cell or a diagonal) a material
holds a step of ``tan(angle) d + cohesion``; the excess of a steeper step flows
downhill. Every pair moves one eighth of its excess per sweep (a Jacobi update that
is stable with eight neighbours and can never drive a cell below zero: a cell gives
away at most an eighth of its drop to each of its at most eight lower neighbours).
Each flux is subtracted from one cell and added to the other, so the volume is
conserved to round-off. Cells marked ``frozen`` (under the pin) neither give nor take.

:func:`relax` is that Jacobi sweep (gentle: the partial settling during a roll, the
moulded walls). :func:`settle` reaches the relaxed state much faster, for the settling
after a stroke: the same pairs and holds, visited in eight disjoint classes (one pair
direction, every other pair), each pair levelled to what it holds, over-relaxed.

The loops are compiled with numba (:func:`relax_sweeps` and :func:`settle_sweeps` are
also called from the compiled sweep of the pin). After each sweep the work shrinks to
the bounding box of the pairs that still flowed (plus a margin), so a nearly relaxed
field costs little.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from dough_framework.types import BoolArray, FloatArray

#: The four pair directions (the other four are their reverses): row and column offsets
#: and the distance between the two cells of a pair, in cells.
_DI = (0, 1, 1, 1)
_DJ = (1, 0, 1, -1)
_DIST = (1.0, 1.0, math.sqrt(2.0), math.sqrt(2.0))

#: Over-relaxation of :func:`settle`: a pair moves ``_OMEGA`` times what levels it.
_OMEGA = 1.6


def max_excess(h: FloatArray, cell: float, angle_deg: float, cohesion: float = 0.0) -> float:
    """The largest step (m) above what the material holds, over all 8-neighbour pairs."""
    tan = math.tan(math.radians(angle_deg))
    ny, nx = h.shape
    worst = 0.0
    for di, dj, dist in zip(_DI, _DJ, _DIST, strict=True):
        a = h[: ny - di, max(-dj, 0) : nx - max(dj, 0)]
        b = h[di:, max(dj, 0) : nx - max(-dj, 0)]
        if a.size:
            worst = max(worst, float(np.abs(a - b).max()) - (tan * dist * cell + cohesion))
    return worst


def relax(
    h: FloatArray,
    cell: float,
    angle_deg: float,
    cohesion: float = 0.0,
    frozen: BoolArray | None = None,
    max_sweeps: int = 1,
    tol: float = 0.0,
) -> int:
    """Relax ``h`` in place by Jacobi sweeps; stop after ``max_sweeps`` or once no step
    exceeds the holdable one by more than ``tol`` (m). Returns the number of sweeps done."""
    still = np.zeros(h.shape, dtype=bool) if frozen is None else frozen
    tan = math.tan(math.radians(angle_deg))
    return int(relax_sweeps(h, cell, tan, cohesion, still, max_sweeps, tol))


def settle(
    h: FloatArray,
    cell: float,
    angle_deg: float,
    cohesion: float = 0.0,
    frozen: BoolArray | None = None,
    max_sweeps: int = 200,
    tol: float = 1e-6,
) -> int:
    """Relax ``h`` in place until no step exceeds the holdable one by more than ``tol``
    (m) or ``max_sweeps`` sweeps are done; returns the sweeps done.

    One sweep visits the eight disjoint pair classes in turn; in each, every pair
    steeper than it holds moves ``_OMEGA / 2`` of its excess downhill (1/2 would level it
    exactly; a cell gives at most ``_OMEGA / 2 < 1`` of its drop, so it never goes
    negative). Pairs are disjoint within a class, so each flux is exact and the volume is
    conserved to round-off.
    """
    still = np.zeros(h.shape, dtype=bool) if frozen is None else frozen
    tan = math.tan(math.radians(angle_deg))
    return int(settle_sweeps(h, cell, tan, cohesion, still, max_sweeps, tol))


@njit(cache=True)
def _flowed_box(
    flowed: BoolArray, r0: int, c0: int, ny: int, nx: int
) -> tuple[bool, int, int, int, int]:
    """Whether any cell of a view at ``(r0, c0)`` flowed, and the box of those cells
    grown by two (absolute rows r0:r1 and columns c0:c1, clipped to ``ny x nx``)."""
    lo_i, hi_i, lo_j, hi_j = -1, -1, flowed.shape[1], -1
    for i in range(flowed.shape[0]):
        for j in range(flowed.shape[1]):
            if flowed[i, j]:
                if lo_i < 0:
                    lo_i = i
                hi_i = i
                lo_j = min(lo_j, j)
                hi_j = max(hi_j, j)
    if lo_i < 0:
        return False, 0, 0, 0, 0
    return (
        True,
        max(r0 + lo_i - 2, 0),
        min(r0 + hi_i + 3, ny),
        max(c0 + lo_j - 2, 0),
        min(c0 + hi_j + 3, nx),
    )


@njit(cache=True)
def _clip_negative(h: FloatArray, r0: int, r1: int, c0: int, c1: int) -> None:
    """Only round-off can undershoot zero; this keeps ``h >= 0``."""
    for i in range(r0, r1):
        for j in range(c0, c1):
            if h[i, j] < 0.0:
                h[i, j] = 0.0


@njit(cache=True, nogil=True)
def relax_sweeps(
    h: FloatArray,
    cell: float,
    tan: float,
    cohesion: float,
    frozen: BoolArray,
    max_sweeps: int,
    tol: float,
) -> int:
    """Jacobi sweeps of :func:`relax` (``tan``: tangent of the angle; every argument
    required, so that compiled callers can use it)."""
    ny, nx = h.shape
    r0, r1, c0, c1 = 0, ny, 0, nx
    for sweep in range(max_sweeps):
        vy, vx = r1 - r0, c1 - c0
        delta = np.zeros((vy, vx))
        flux = np.zeros((vy, vx))
        active = np.zeros((vy, vx), dtype=np.bool_)
        for d in range(4):
            di, dj = _DI[d], _DJ[d]
            hold = tan * _DIST[d] * cell + cohesion
            j_lo, j_hi = max(-dj, 0), vx - max(dj, 0)
            # every a-side, then every b-side: per cell the same order of additions as
            # delta[a] -= flux; delta[b] += flux over whole arrays
            for i in range(vy - di):
                for j in range(j_lo, j_hi):
                    f = 0.0
                    ia, ja, ib, jb = r0 + i, c0 + j, r0 + i + di, c0 + j + dj
                    if not (frozen[ia, ja] or frozen[ib, jb]):
                        step = h[ia, ja] - h[ib, jb]
                        excess = abs(step) - hold
                        if excess > tol:
                            f = math.copysign(excess, step) * 0.125
                            active[i, j] = True
                            active[i + di, j + dj] = True
                    flux[i, j] = f
                    delta[i, j] -= f
            for i in range(vy - di):
                for j in range(j_lo, j_hi):
                    delta[i + di, j + dj] += flux[i, j]
        any_flow, n0, n1, m0, m1 = _flowed_box(active, r0, c0, ny, nx)
        if not any_flow:
            return sweep
        for i in range(vy):
            for j in range(vx):
                h[r0 + i, c0 + j] += delta[i, j]
        _clip_negative(h, r0, r1, c0, c1)
        r0, r1, c0, c1 = n0, n1, m0, m1
    return max_sweeps


@njit(cache=True, nogil=True)
def settle_sweeps(
    h: FloatArray,
    cell: float,
    tan: float,
    cohesion: float,
    frozen: BoolArray,
    max_sweeps: int,
    tol: float,
) -> int:
    """Sweeps of :func:`settle` over the eight disjoint pair classes (every argument
    required)."""
    ny, nx = h.shape
    r0, r1, c0, c1 = 0, ny, 0, nx
    for sweep in range(max_sweeps):
        vy, vx = r1 - r0, c1 - c0
        flowed = np.zeros((vy, vx), dtype=np.bool_)
        for d in range(4):
            di, dj = _DI[d], _DJ[d]
            hold = tan * _DIST[d] * cell + cohesion
            for p in range(2):
                # class (d, p): pairs whose first cell has row (d > 0) or column (d == 0)
                # of parity p; no two pairs of a class share a cell
                i_lo, i_hi, i_step = (p, vy - 1, 2) if di else (0, vy, 1)
                if di == 0:
                    j_lo, j_hi, j_step = p, vx - 1, 2
                else:
                    j_lo, j_hi, j_step = max(-dj, 0), vx - max(dj, 0), 1
                for i in range(i_lo, i_hi, i_step):
                    for j in range(j_lo, j_hi, j_step):
                        ia, ja, ib, jb = r0 + i, c0 + j, r0 + i + di, c0 + j + dj
                        if frozen[ia, ja] or frozen[ib, jb]:
                            continue
                        step = h[ia, ja] - h[ib, jb]
                        excess = abs(step) - hold
                        if excess > tol:
                            f = math.copysign(excess, step) * (0.5 * _OMEGA)
                            h[ia, ja] -= f
                            h[ib, jb] += f
                            flowed[i, j] = True
                            flowed[i + di, j + dj] = True
        any_flow, n0, n1, m0, m1 = _flowed_box(flowed, r0, c0, ny, nx)
        if not any_flow:
            return sweep
        _clip_negative(h, r0, r1, c0, c1)
        r0, r1, c0, c1 = n0, n1, m0, m1
    return max_sweeps
