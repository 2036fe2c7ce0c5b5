"""Policy ``lookahead``: model-predictive planning on the calibrated dough model.

Each iteration it estimates the dough's height field from the observation, refits the
model's flow stress on the rolls so far, rolls every candidate (rolls from several
starts, directions, lengths and pin heights in a safe band; the pushes of the
``pushes`` shrink policies when they fire) on a copy of the estimate with the
simulator's own physics, looks a second stroke ahead for the ``beam`` best, and plans
the best by predicted IoU gain per second of arm time (``dough_framework/lookahead/``,
docs/POLICIES.md). It sees only the observation and the run's history: the model's
material is the run's configured preset (``material=...``, not the world's per-run
draw) or the preset named by ``material``. Per iteration it writes the predicted IoU
and its estimates into the Plan and a row of ``lookahead.csv`` in the run folder.
"""

from __future__ import annotations

import csv
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from dough_framework import hookimpl
from dough_framework.context import RunContext
from dough_framework.planning import PressParams
from dough_framework.protocols import ShrinkPolicy
from dough_framework.registry import Params, Register
from dough_framework.robot.arm import PRESS_FORCE_CAP_N
from dough_framework.types import IterationRecord, Observation, Plan, Target
from dough_framework.validation import bounded

if TYPE_CHECKING:  # the model (the sim's compiled physics, scipy) loads with the policy
    from dough_framework.lookahead.policy import LookaheadPolicy, PushPolicy

#: Columns of ``lookahead.csv`` (one row per planned iteration).
LOG_COLUMNS = ("frame", "iou", "predicted_iou", "flow_stress_pa", "candidates", "evaluated")


@dataclass
class LookaheadParams(Params):
    """``material``: the model's preset ("" = the run's configured material);
    ``grid_cell_m``/``grid_size_m``: the planning grid; ``beam``: first strokes given
    a second step (0: greedy), ``discount`` of its gain; ``n_directions``,
    ``n_crests``, ``neighbour_m``, ``n_heights``, ``band_m``: the candidates (pin
    heights from the paper's law down to ``band_m`` lower); ``force_limit_n``: a
    candidate predicted to press this hard is out (the arm's 40 N cap);
    ``pushes``: shrink policies whose push is a candidate; ``adapt``: refit the flow
    stress online; ``tactile``: use the press force read after each roll."""

    name: str = "lookahead"
    material: str = ""
    grid_cell_m: float = 0.002
    grid_size_m: float = 0.24
    beam: int = bounded(3, ge=0)
    discount: float = bounded(0.9, ge=0.0)
    n_directions: int = bounded(3, ge=1)
    n_crests: int = bounded(2, ge=0)
    neighbour_m: float = bounded(0.008, ge=0.0)
    n_heights: int = bounded(3, ge=1)
    band_m: float = bounded(0.005, ge=0.0)
    force_limit_n: float = bounded(PRESS_FORCE_CAP_N, gt=0.0)
    pushes: list[str] = field(default_factory=lambda: ["side"])
    adapt: bool = True
    tactile: bool = True


class LoggedPolicy:
    """A :class:`LookaheadPolicy` that appends each plan's prediction to a CSV."""

    def __init__(self, policy: LookaheadPolicy, log: Path) -> None:
        self.policy = policy
        self.log = log
        with log.open("w", newline="") as f:
            csv.writer(f).writerow(LOG_COLUMNS)

    def plan(
        self, observation: Observation, target: Target, history: Sequence[IterationRecord]
    ) -> Plan | None:
        plan = self.policy.plan(observation, target, history)
        est = {} if plan is None else plan.estimates
        row = (
            observation.frame_index,
            f"{self.policy.observe_iou(observation, target):.6f}",
            "" if plan is None or plan.predicted_iou is None else f"{plan.predicted_iou:.6f}",
            f"{self.policy.model.flow_stress_pa:.1f}",
            int(est.get("candidates", 0)),
            int(est.get("evaluated", 0)),
        )
        with self.log.open("a", newline="") as f:
            csv.writer(f).writerow(row)
        return plan


def _push(shrink: ShrinkPolicy, press: PressParams) -> PushPolicy:
    """A shrink policy as a push candidate under the run's pin-height law."""
    return lambda obs, target: shrink(obs, target, press.z_for)


def make_lookahead(params: LookaheadParams, ctx: RunContext) -> LoggedPolicy:
    """The look-ahead policy for one run (see the module docstring)."""
    from dough_framework.lookahead.candidates import CandidateParams
    from dough_framework.lookahead.estimate import EstimateParams
    from dough_framework.lookahead.model import model_for_run
    from dough_framework.lookahead.policy import LookaheadPolicy
    from dough_framework.lookahead.search import SearchParams

    press = ctx.run.press
    model = model_for_run(ctx, params.material)
    pushes = [_push(ctx.create("shrink", {"name": name}), press) for name in params.pushes]
    perception = ctx.run.perception
    policy = LookaheadPolicy(
        model,
        press,
        perception,
        CandidateParams(
            n_directions=params.n_directions,
            n_crests=params.n_crests,
            neighbour_m=params.neighbour_m,
            n_heights=params.n_heights,
            band_m=params.band_m,
        ),
        SearchParams(
            beam=params.beam, discount=params.discount, force_limit_n=params.force_limit_n
        ),
        pushes=pushes,
        estimate=EstimateParams(voxel_m=perception.voxel_size_m),
        grid_cell_m=params.grid_cell_m,
        grid_size_m=params.grid_size_m,
        adapt=params.adapt,
        tactile=params.tactile,
    )
    return LoggedPolicy(policy, ctx.output_dir / "lookahead.csv")


@hookimpl
def dough_register_policies(register: Register) -> None:
    register(
        "lookahead",
        make_lookahead,
        config=LookaheadParams,
        description="model-predictive: candidates rolled on the estimated field",
    )
