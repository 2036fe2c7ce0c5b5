"""Centroid-2D start point: the area centroid of the dough outline, z from the cloud."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from dough_framework import hookimpl
from dough_framework.context import RunContext
from dough_framework.errors import ConfigError
from dough_framework.geometry import polygon_area, polygon_centroid
from dough_framework.perception.metrics import height_at
from dough_framework.registry import Params, Register
from dough_framework.types import Observation, StartChoice, Target


@dataclass
class Centroid2DParams(Params):
    """``k``: cloud points (nearest in xy) whose mean z is the height at S (paper: 3)."""

    name: str = "centroid_2d"
    k: int = 3


def make_centroid_2d(
    params: Centroid2DParams, ctx: RunContext
) -> Callable[[Observation, Target], StartChoice | None]:
    """S = area centroid of the largest fragment's outline; z = mean z of its k-NN."""
    if params.k < 1:
        raise ConfigError(f"start_point centroid_2d: k must be >= 1, got {params.k}")

    def start(obs: Observation, target: Target) -> StartChoice | None:
        if len(obs.outline) < 3 or len(obs.cloud) == 0 or polygon_area(obs.outline) <= 0.0:
            return None
        xy = polygon_centroid(obs.outline)
        z = height_at(obs.cloud, xy, k=params.k)
        return StartChoice(point=(float(xy[0]), float(xy[1]), z))

    return start


@hookimpl
def dough_register_start_points(register: Register) -> None:
    register(
        "centroid_2d",
        make_centroid_2d,
        config=Centroid2DParams,
        description="2-D area centroid of the dough outline; z from the k nearest cloud points",
    )
