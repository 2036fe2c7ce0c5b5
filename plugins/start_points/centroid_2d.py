"""Centroid-2D start point: the area centroid of the dough outline, z from the cloud."""

from __future__ import annotations

from dataclasses import dataclass

from dough_framework import hookimpl
from dough_framework.context import RunContext
from dough_framework.geometry import polygon_area, polygon_centroid
from dough_framework.perception.metrics import height_at
from dough_framework.protocols import StartPolicy
from dough_framework.registry import Params, Register
from dough_framework.types import Observation, StartChoice, Target
from dough_framework.validation import bounded


@dataclass
class Centroid2DParams(Params):
    """``k``: cloud points (nearest in xy) whose mean z is the height at S (paper: 3)."""

    name: str = "centroid_2d"
    k: int = bounded(3, ge=1)


def make_centroid_2d(params: Centroid2DParams, ctx: RunContext) -> StartPolicy:
    """S = area centroid of the largest fragment's outline; z = mean z of its k-NN."""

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
