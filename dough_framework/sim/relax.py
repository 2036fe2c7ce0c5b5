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
"""

from __future__ import annotations

import math

import numpy as np

from dough_framework.types import BoolArray, FloatArray

#: The four pair directions (the other four are their reverses).
_PAIRS: tuple[tuple[int, int, float], ...] = (
    (0, 1, 1.0),
    (1, 0, 1.0),
    (1, 1, math.sqrt(2.0)),
    (1, -1, math.sqrt(2.0)),
)


def _slices(di: int, dj: int, shape: tuple[int, int]) -> tuple[tuple[slice, slice], ...]:
    ny, nx = shape
    rows_a, rows_b = slice(0, ny - di), slice(di, ny)
    if dj >= 0:
        cols_a, cols_b = slice(0, nx - dj), slice(dj, nx)
    else:
        cols_a, cols_b = slice(-dj, nx), slice(0, nx + dj)
    return (rows_a, cols_a), (rows_b, cols_b)


def max_excess(h: FloatArray, cell: float, angle_deg: float, cohesion: float = 0.0) -> float:
    """The largest step (m) above what the material holds, over all 8-neighbour pairs."""
    tan = math.tan(math.radians(angle_deg))
    worst = 0.0
    for di, dj, dist in _PAIRS:
        a, b = _slices(di, dj, h.shape)
        if h[a].size:
            worst = max(worst, float(np.abs(h[a] - h[b]).max()) - (tan * dist * cell + cohesion))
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
    """Relax ``h`` in place; stop after ``max_sweeps`` or once no step exceeds the
    holdable one by more than ``tol`` (m). Returns the number of sweeps done.

    After each sweep the work shrinks to the bounding box of the pairs that still flowed
    (plus a margin), so a nearly relaxed field costs little.
    """
    tan = math.tan(math.radians(angle_deg))
    holds = [(di, dj, tan * dist * cell + cohesion) for di, dj, dist in _PAIRS]
    r0, r1, c0, c1 = 0, int(h.shape[0]), 0, int(h.shape[1])
    for sweep in range(max_sweeps):
        view = h[r0:r1, c0:c1]
        shape = (r1 - r0, c1 - c0)
        movable = None if frozen is None else ~frozen[r0:r1, c0:c1]
        delta = np.zeros(shape)
        active = np.zeros(shape, dtype=bool)
        for di, dj, hold in holds:
            a, b = _slices(di, dj, shape)
            step = view[a] - view[b]
            excess = np.abs(step) - hold
            over = excess > tol
            if movable is not None:
                over &= movable[a] & movable[b]
            if not over.any():
                continue
            flux = np.where(over, np.copysign(excess, step) * 0.125, 0.0)
            delta[a] -= flux
            delta[b] += flux
            active[a] |= over
            active[b] |= over
        rows, cols = np.flatnonzero(active.any(axis=1)), np.flatnonzero(active.any(axis=0))
        if rows.size == 0:
            return sweep
        view += delta
        np.maximum(view, 0.0, out=view)  # only round-off can undershoot; keeps h >= 0
        r0, r1 = max(r0 + rows[0] - 2, 0), min(r0 + rows[-1] + 3, int(h.shape[0]))
        c0, c1 = max(c0 + cols[0] - 2, 0), min(c0 + cols[-1] + 3, int(h.shape[1]))
    return max_sweeps


#: Over-relaxation of :func:`settle`: a pair moves ``_OMEGA`` times what levels it.
_OMEGA = 1.6


def _classes(
    shape: tuple[int, int],
) -> tuple[tuple[int, int, tuple[slice, slice], tuple[slice, slice]], ...]:
    """The eight disjoint pair classes: (direction, parity, slices of the two cells)."""
    ny, nx = shape
    out = []
    for k, (di, dj, _) in enumerate(_PAIRS):
        for p in (0, 1):
            rows_a = slice(p, ny - 1, 2) if di else slice(0, ny)
            rows_b = slice(p + 1, ny, 2) if di else slice(0, ny)
            if di == 0:
                cols_a, cols_b = slice(p, nx - 1, 2), slice(p + 1, nx, 2)
            elif dj == 0:
                cols_a, cols_b = slice(0, nx), slice(0, nx)
            elif dj > 0:
                cols_a, cols_b = slice(0, nx - 1), slice(1, nx)
            else:
                cols_a, cols_b = slice(1, nx), slice(0, nx - 1)
            out.append((k, p, (rows_a, cols_a), (rows_b, cols_b)))
    return tuple(out)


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
    conserved to round-off. The work shrinks to the box of the pairs that still flow.
    """
    tan = math.tan(math.radians(angle_deg))
    holds = [tan * dist * cell + cohesion for _, _, dist in _PAIRS]
    r0, r1, c0, c1 = 0, int(h.shape[0]), 0, int(h.shape[1])
    for sweep in range(max_sweeps):
        view = h[r0:r1, c0:c1]
        movable = None if frozen is None else ~frozen[r0:r1, c0:c1]
        flowed = np.zeros(view.shape, dtype=bool)
        for k, _, a, b in _classes(view.shape):
            va, vb = view[a], view[b]
            step = va - vb
            excess = np.abs(step) - holds[k]
            over = excess > tol
            if movable is not None:
                over &= movable[a] & movable[b]
            if not over.any():
                continue
            flux = np.where(over, np.copysign(excess, step) * (0.5 * _OMEGA), 0.0)
            va -= flux
            vb += flux
            flowed[a] |= over
            flowed[b] |= over
        rows, cols = np.flatnonzero(flowed.any(axis=1)), np.flatnonzero(flowed.any(axis=0))
        if rows.size == 0:
            return sweep
        np.maximum(view, 0.0, out=view)  # only round-off can undershoot; keeps h >= 0
        r0, r1 = max(r0 + rows[0] - 2, 0), min(r0 + rows[-1] + 3, int(h.shape[0]))
        c0, c1 = max(c0 + cols[0] - 2, 0), min(c0 + cols[-1] + 3, int(h.shape[1]))
    return max_sweeps
