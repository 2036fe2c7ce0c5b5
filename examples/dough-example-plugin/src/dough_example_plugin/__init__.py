"""Example plugins for dough_framework.

A start point: the highest point, nudged by seeded noise (the paper suggests "a little
noise on the start point" so that repeated rolls do not retrace the same line); select
it with ``dough run start_point=jittered_highest``. A whole-plan policy in
:mod:`dough_example_plugin.turning_policy` (``dough run policy=turning``); this module
registers both.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dough_example_plugin import turning_policy
from dough_framework import hookimpl
from dough_framework.context import RunContext
from dough_framework.protocols import StartPolicy
from dough_framework.registry import Params, Register
from dough_framework.types import Observation, StartChoice, Target


@dataclass
class JitteredHighestParams(Params):
    """``sigma_m``: standard deviation of the xy jitter in metres."""

    sigma_m: float = 0.003


def make_jittered_highest(params: JitteredHighestParams, ctx: RunContext) -> StartPolicy:
    """Highest point of the dough cloud plus Gaussian xy noise."""
    rng = ctx.rng("jittered_highest")

    def choose(obs: Observation, target: Target) -> StartChoice | None:
        if len(obs.cloud) == 0:
            return None
        x, y, z = obs.cloud[int(np.argmax(obs.cloud[:, 2]))]
        dx, dy = rng.normal(0.0, params.sigma_m, size=2)
        return StartChoice(point=(float(x + dx), float(y + dy), float(z)))

    return choose


@hookimpl
def dough_register_start_points(register: Register) -> None:
    register("jittered_highest", make_jittered_highest, config=JitteredHighestParams)


@hookimpl
def dough_register_policies(register: Register) -> None:
    turning_policy.dough_register_policies(register)
