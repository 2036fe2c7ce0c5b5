"""A push along the pin's axis (Side-Shrink) that slides the whole dough on the plate.

A roll presses the dough onto the plate with the arm's force, so the plate's friction
holds it while the pin squeezes it. The end face of a pin pushed along its axis at
plate height loads the dough only sideways: the plate holds the body back with its
weight's friction alone, ``plate_friction * density * g * volume``. While bulldozing
the column ahead of the face costs less than that, the face plows
(:func:`~dough_framework.sim.sweep.sweep`); from the sub-step where it would cost more,
the connected body in front of the face slides with the face for the rest of the push
(:func:`slide_ahead`), as a whole. A granular material never slides: the sand in front
of the face fails and is bulldozed however much lies behind it.
"""

from __future__ import annotations

import math

import numpy as np

from dough_framework.sim.heightfield import HeightField
from dough_framework.sim.materials import MaterialParams
from dough_framework.types import BoolArray

#: Gravity (m/s^2).
G = 9.81
#: Cells thinner than this (m) belong to no body: a smear on the plate stays put.
BODY_MIN_M = 1e-4
_EIGHT = np.ones((3, 3), dtype=bool)


def _bodies(field: HeightField, near: BoolArray, window: tuple[int, int]) -> BoolArray:
    """The connected bodies (8-neighbours, cells of at least :data:`BODY_MIN_M`) of the
    whole field that have a cell where ``near`` (a mask of the window whose first cell
    is ``window``) is set."""
    from scipy import ndimage  # 0.1 s to import: only for a push along the axis

    labels, _ = ndimage.label(field.h >= BODY_MIN_M, structure=_EIGHT)
    r0, c0 = window
    ny, nx = near.shape
    ids = np.unique(labels[r0 : r0 + ny, c0 : c0 + nx][near])
    return np.isin(labels, ids[ids > 0])


def slide_resistance(
    field: HeightField, near: BoolArray, window: tuple[int, int], material: MaterialParams
) -> float:
    """The force (N) that slides the bodies meeting ``near`` on the plate: friction
    times their weight; inf where the plate holds the material (``plate_friction``
    None) and for a granular one (it never slides)."""
    friction = material.plate_friction
    if friction is None or material.granular:
        return math.inf
    volume = float(field.h[_bodies(field, near, window)].sum()) * field.cell**2
    return friction * material.density_kg_m3 * G * volume


def slide_ahead(
    field: HeightField,
    ahead: BoolArray,
    window: tuple[int, int],
    shift_m: tuple[float, float],
) -> float:
    """Slide the bodies that meet ``ahead`` (the cells in front of the end face, a
    mask of the window whose first cell is ``window``) by ``shift_m`` (base-frame x,
    y) in whole cells, as far as the grid allows; volume is moved, never made or lost.
    Returns the distance (m) they slid."""
    body = _bodies(field, ahead, window)
    rows, cols = np.nonzero(body)
    if rows.size == 0:
        return 0.0
    ny, nx = field.shape
    di = int(np.clip(round(shift_m[1] / field.cell), -rows.min(), ny - 1 - rows.max()))
    dj = int(np.clip(round(shift_m[0] / field.cell), -cols.min(), nx - 1 - cols.max()))
    if di == 0 and dj == 0:
        return 0.0
    moved = field.h[rows, cols]
    field.h[rows, cols] = 0.0
    field.h[rows + di, cols + dj] += moved
    return math.hypot(di, dj) * field.cell
