"""The rolling pin's underside: a cylinder of radius R and length L with rounded ends.

At a point ``(s_r, s_a)`` from the pin centre (``s_r`` across the axis, ``s_a`` along
it) the underside is ``z_b + R - sqrt(R^2 - s_r^2)`` above the plate for a pin bottom at
``z_b``, lifted by a quarter circle over the last ``end_radius`` of each end. The two
rises are numba ufuncs, so that the compiled sweep (:mod:`dough_framework.sim.sweep`)
and array code share one definition.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from numba import vectorize

from dough_framework.types import FloatArray


@vectorize(["float64(float64, float64)"], cache=True)
def across_rise(s_r: float, radius: float) -> float:
    """The circular cross-section's rise at ``s_r`` across the axis (inf beyond R)."""
    rest = radius * radius - s_r * s_r
    if rest <= 0.0:
        return math.inf
    return radius - math.sqrt(rest)


@vectorize(["float64(float64, float64, float64)"], cache=True)
def along_rise(s_a: float, half_length: float, end_radius: float) -> float:
    """The rounded ends' rise at ``s_a`` along the axis (inf beyond the ends)."""
    over = max(abs(s_a) - (half_length - end_radius), 0.0)
    rest = end_radius * end_radius - over * over
    if rest <= 0.0:
        return math.inf
    return end_radius - math.sqrt(rest)


@dataclass(frozen=True)
class Pin:
    """The rolling pin (the original rig: steel, R = 17 mm, L = 61 mm)."""

    radius: float = 0.017
    length: float = 0.061
    end_radius: float = 0.004

    def underside(self, s_r: FloatArray, s_a: FloatArray) -> FloatArray:
        """Height of the underside above the pin bottom; ``inf`` outside the footprint."""
        return self.across(s_r) + self.along(s_a)

    def across(self, s_r: FloatArray) -> FloatArray:
        """The cross-section's rise at ``s_r`` (inf beyond R)."""
        out: FloatArray = across_rise(s_r, self.radius)
        return out

    def along(self, s_a: FloatArray) -> FloatArray:
        """The rounded ends' rise at ``s_a`` (inf beyond the ends)."""
        out: FloatArray = along_rise(s_a, 0.5 * self.length, self.end_radius)
        return out
