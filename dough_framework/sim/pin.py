"""The rolling pin's underside: a cylinder of radius R and length L with rounded ends.

At a point ``(s_r, s_a)`` from the pin centre (``s_r`` across the axis, ``s_a`` along
it) the underside is ``z_b + R - sqrt(R^2 - s_r^2)`` above the plate for a pin bottom at
``z_b``, lifted by a quarter circle over the last ``end_radius`` of each end. The two
rises are scalar numba functions that the compiled sweep (:mod:`dough_framework.sim.sweep`)
calls and :class:`Pin` maps over arrays, so both share one definition. They compile when
first called and load from numba's disk cache after that: importing this module
compiles nothing (an eager ``vectorize`` compiled at every import, even with its cache).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from dough_framework.types import FloatArray


@njit(cache=True)
def across_rise(s_r: float, radius: float) -> float:
    """The circular cross-section's rise at ``s_r`` across the axis (inf beyond R)."""
    rest = radius * radius - s_r * s_r
    if rest <= 0.0:
        return math.inf
    return radius - math.sqrt(rest)


@njit(cache=True)
def along_rise(s_a: float, half_length: float, end_radius: float) -> float:
    """The rounded ends' rise at ``s_a`` along the axis (inf beyond the ends)."""
    over = max(abs(s_a) - (half_length - end_radius), 0.0)
    rest = end_radius * end_radius - over * over
    if rest <= 0.0:
        return math.inf
    return end_radius - math.sqrt(rest)


@njit(cache=True)
def _across_each(s_r: FloatArray, radius: float) -> FloatArray:
    """:func:`across_rise` of every element of a 1-D array."""
    out = np.empty_like(s_r)
    for i in range(s_r.size):
        out[i] = across_rise(s_r[i], radius)
    return out


@njit(cache=True)
def _along_each(s_a: FloatArray, half_length: float, end_radius: float) -> FloatArray:
    """:func:`along_rise` of every element of a 1-D array."""
    out = np.empty_like(s_a)
    for i in range(s_a.size):
        out[i] = along_rise(s_a[i], half_length, end_radius)
    return out


def _flat(values: FloatArray) -> FloatArray:
    """A contiguous 1-D float64 copy or view of ``values``."""
    return np.ascontiguousarray(values, dtype=np.float64).reshape(-1)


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
        return _across_each(_flat(s_r), self.radius).reshape(np.shape(s_r))

    def along(self, s_a: FloatArray) -> FloatArray:
        """The rounded ends' rise at ``s_a`` (inf beyond the ends)."""
        return _along_each(_flat(s_a), 0.5 * self.length, self.end_radius).reshape(np.shape(s_a))
