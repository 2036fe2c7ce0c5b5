"""The simulated dough's state: a height field of material thickness on the plate."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dough_framework.types import FloatArray


@dataclass
class HeightField:
    """Material thickness ``h[i, j] >= 0`` (metres) on a square grid over the plate.

    Cell ``(i, j)`` is centred at base-frame ``x = origin[0] + j * cell``,
    ``y = origin[1] + i * cell`` (rows follow +y, columns +x), at plate height z = 0.
    """

    h: FloatArray
    cell: float
    origin: tuple[float, float]

    @property
    def shape(self) -> tuple[int, int]:
        return (int(self.h.shape[0]), int(self.h.shape[1]))

    def volume(self) -> float:
        """Total material volume in m^3."""
        return float(self.h.sum() * self.cell * self.cell)

    def xy(self) -> tuple[FloatArray, FloatArray]:
        """Base-frame x and y of every cell centre, each shaped like ``h``."""
        ny, nx = self.shape
        x = self.origin[0] + np.arange(nx) * self.cell
        y = self.origin[1] + np.arange(ny) * self.cell
        xx, yy = np.meshgrid(x, y)
        return xx, yy

    def index_of(self, x: float, y: float) -> tuple[float, float]:
        """Fractional (row, column) of a base-frame point."""
        return ((y - self.origin[1]) / self.cell, (x - self.origin[0]) / self.cell)

    def copy(self) -> HeightField:
        return HeightField(self.h.copy(), self.cell, self.origin)
