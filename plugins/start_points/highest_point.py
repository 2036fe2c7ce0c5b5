"""Highest-Point start point: the top of the dough cloud after a spike filter."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dough_framework import hookimpl
from dough_framework.context import RunContext
from dough_framework.protocols import StartPolicy
from dough_framework.registry import Params, Register
from dough_framework.types import FloatArray, Observation, StartChoice, Target
from dough_framework.validation import bounded


@dataclass
class HighestPointParams(Params):
    """``neighbours``: each point's height is the median z of its ``neighbours`` nearest
    cloud points in xy (itself included) before the maximum is taken; the default 9 is a
    3 x 3 patch of the cloud's grid, so single-point spikes and holes cannot win.
    ``plateau_m``: points within this height of the maximum count as tied and S is the
    tied point nearest their mean xy (the real clouds' z sit on a 1 mm lattice, so a flat
    top has many maxima). ``neighbours=1, plateau_m=0`` is the original's raw extreme
    point."""

    name: str = "highest_point"
    neighbours: int = bounded(9, ge=1)
    plateau_m: float = bounded(0.0005, ge=0.0)


def smoothed_heights(cloud: FloatArray, neighbours: int) -> FloatArray:
    """Median z of each point's ``neighbours`` nearest points in xy."""
    from dough_framework.perception.neighbours import nearest  # numba: 0.5 s to import

    k = min(neighbours, len(cloud))
    if k == 1:
        return np.asarray(cloud[:, 2].copy())
    _, idx = nearest(cloud[:, :2], cloud[:, :2], k)
    return np.asarray(np.median(cloud[idx, 2], axis=1))


def make_highest_point(params: HighestPointParams, ctx: RunContext) -> StartPolicy:
    """S = highest point of the filtered cloud (median height over xy neighbours)."""

    def start(obs: Observation, target: Target) -> StartChoice | None:
        if len(obs.cloud) == 0:
            return None
        h = smoothed_heights(obs.cloud, params.neighbours)
        top = float(h.max())
        tied = np.flatnonzero(h >= top - params.plateau_m)
        xy = obs.cloud[tied, :2]
        best = tied[int(np.argmin(np.sum((xy - xy.mean(axis=0)) ** 2, axis=1)))]
        x, y = (float(v) for v in obs.cloud[best, :2])
        return StartChoice(point=(x, y, float(h[best])))

    return start


@hookimpl
def dough_register_start_points(register: Register) -> None:
    register(
        "highest_point",
        make_highest_point,
        config=HighestPointParams,
        description="highest point of the dough cloud after a median spike filter",
    )
