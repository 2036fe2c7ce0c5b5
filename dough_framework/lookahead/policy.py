"""The look-ahead policy's loop state: estimate, adapt, propose, search, plan.

Per iteration: the field is estimated from the observation (the first estimate's
volume is kept and later estimates fill their unobserved cells to it); the previous
roll's evidence (the field before, the stroke, the field now, the press force read)
refits the model's flow stress; the candidates (rolls and the pushes that fire) are
searched; the best becomes the plan, with the predicted metric IoU (this frame's
metric IoU plus the predicted grid-IoU gain) and the estimates it used.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

from dough_framework.lookahead.adapt import FlowStressFit
from dough_framework.lookahead.candidates import CandidateParams, rolls
from dough_framework.lookahead.estimate import (
    Estimate,
    EstimateParams,
    GridSpec,
    estimate_field,
    outline_mask,
)
from dough_framework.lookahead.model import DoughModel, grid_iou
from dough_framework.lookahead.search import SearchParams, search
from dough_framework.perception import metrics
from dough_framework.perception.params import PerceptionParams
from dough_framework.planning import PressParams
from dough_framework.types import IterationRecord, Observation, Plan, Target

PushPolicy = Callable[[Observation, Target], Plan | None]


@dataclass
class _Last:
    """What the previous iteration planned on (for the adaptation)."""

    estimate: Estimate
    plan: Plan


class LookaheadPolicy:
    """Model-predictive planning on the estimated field (see the module docstring)."""

    def __init__(
        self,
        model: DoughModel,
        press: PressParams,
        perception: PerceptionParams,
        candidates: CandidateParams,
        params: SearchParams,
        pushes: Sequence[PushPolicy] = (),
        estimate: EstimateParams | None = None,
        fit: FlowStressFit | None = None,
        grid_cell_m: float = 0.001,
        grid_size_m: float = 0.24,
        adapt: bool = True,
        tactile: bool = True,
    ) -> None:
        self.model = model
        self.press = press
        self.perception = perception
        self.candidates = candidates
        self.params = params
        self.pushes = list(pushes)
        self.estimate_params = estimate or EstimateParams(voxel_m=perception.voxel_size_m)
        self.fit = fit or FlowStressFit()
        self.cell, self.size = grid_cell_m, grid_size_m
        self.adapt, self.tactile = adapt, tactile
        self.volume_m3: float | None = None
        self._last: _Last | None = None

    def observe_iou(self, obs: Observation, target: Target) -> float:
        """The frame's metric IoU, as perception evaluates it."""
        p = self.perception
        return metrics.iou_outlines(
            obs.outline, target.outline, target.center, p.iou_cell_m, p.iou_half_size_m
        )

    def estimate(self, obs: Observation, target: Target) -> Estimate:
        """The field under ``obs`` on the grid around the target centre."""
        grid = GridSpec((float(target.center[0]), float(target.center[1])), self.cell, self.size)
        est = estimate_field(obs, grid, self.estimate_params, self.volume_m3)
        if self.volume_m3 is None and est.mask.any():
            self.volume_m3 = est.field.volume()
        return est

    def _adapt(self, est: Estimate, history: Sequence[IterationRecord]) -> None:
        last, self._last = self._last, None
        if not self.adapt or last is None or not history:
            return
        roll = history[-1].roll
        if roll is None or not roll.ok or history[-1].plan is None:
            return
        force = roll.press_force_n if self.tactile else None
        self.fit.observe(self.model, last.estimate.field, last.plan.stroke, est.field, force)
        self.model.scale = self.fit.estimate()

    def plan(
        self, obs: Observation, target: Target, history: Sequence[IterationRecord]
    ) -> Plan | None:
        """This iteration's plan (None when no candidate is left: the dough covers the
        target and nothing lies outside it, or nothing is feasible)."""
        est = self.estimate(obs, target)
        self._adapt(est, history)
        target_mask = outline_mask(target.outline, est.field)
        cands = rolls(est.field, obs.outline, target.outline, self.press, self.candidates)
        cands += [p for p in (push(obs, target) for push in self.pushes) if p is not None]
        choice = search(
            est.field, cands, self.model, target_mask, target.outline, self.press, self.params
        )
        if choice is None:
            return None
        self._last = _Last(est, choice.plan)
        now = grid_iou(est.field, target_mask)
        predicted = self.observe_iou(obs, target) + choice.prediction.iou - now
        estimates = {
            "flow_stress_pa": self.model.flow_stress_pa,
            "flow_stress_scale": self.model.scale,
            "volume_cm3": est.field.volume() * 1e6,
            "candidates": float(len(cands)),
            "evaluated": float(choice.evaluated),
        }
        return replace(choice.plan, predicted_iou=predicted, estimates=estimates)
