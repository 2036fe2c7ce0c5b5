"""Policy ``heuristic`` (the default): the paper's composition of one shrink, one
start-point and one end-point policy and the pin-height law.

Its parts are chosen by the run's own groups, unchanged since the paper's system:
``start_point=...``, ``end_point=...``, ``shrink=...`` and ``press.*``; the policy has
no params of its own and keeps no state.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from dough_framework import hookimpl
from dough_framework.context import RunContext
from dough_framework.planning import Planner
from dough_framework.registry import Params, Register
from dough_framework.types import IterationRecord, Observation, Plan, Target


@dataclass
class HeuristicParams(Params):
    name: str = "heuristic"


class HeuristicPolicy:
    """Shrink when the shrink policy fires, else roll from the start point S to the
    end point E at the pin-height law's z."""

    def __init__(self, planner: Planner) -> None:
        self.planner = planner

    def plan(
        self, observation: Observation, target: Target, history: Sequence[IterationRecord]
    ) -> Plan | None:
        return self.planner.plan(observation, target)


def make_heuristic(params: HeuristicParams, ctx: RunContext) -> HeuristicPolicy:
    """The paper's policies: shrink, else start point -> end point."""
    return HeuristicPolicy(
        Planner(
            start=ctx.create("start_points", ctx.section("start_point")),
            end=ctx.create("end_points", ctx.section("end_point")),
            shrink=ctx.create("shrink", ctx.section("shrink")),
            press=ctx.run.press,
            names={
                k: str(ctx.section(k).get("name")) for k in ("start_point", "end_point", "shrink")
            },
        )
    )


@hookimpl
def dough_register_policies(register: Register) -> None:
    register("heuristic", make_heuristic, config=HeuristicParams)
