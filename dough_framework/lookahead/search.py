"""The look-ahead search: every candidate rolled once, then a beam of the best k.

Step one predicts every candidate on a copy of the estimated field and drops those
whose predicted force reaches ``force_limit_n``. Its value is the predicted grid-IoU
gain per second of arm time ``gain_1 / T``. The ``beam`` best by that value get a
second stroke searched on their predicted field (the roll candidates of ``second``
params) and count ``(gain_1 + discount * max(gain_2, 0)) / (2 T)``, so a stroke that
sets up a good next one wins over a greedy one; the best of them is the plan
(``beam = 0``: the greedy best).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

from dough_framework.lookahead.candidates import CandidateParams, rolls
from dough_framework.lookahead.model import DoughModel, Prediction, field_outline, grid_iou
from dough_framework.planning import PressParams
from dough_framework.sim.heightfield import HeightField
from dough_framework.types import BoolArray, FloatArray, Plan


@dataclass(frozen=True)
class SearchParams:
    """``beam``: first strokes given a second step (0: greedy); ``discount`` of the
    second gain; ``force_limit_n``: candidates predicted to press this hard are out."""

    beam: int = 3
    discount: float = 0.9
    force_limit_n: float = 40.0
    second: CandidateParams = field(
        default_factory=lambda: CandidateParams(
            n_directions=2, n_crests=1, n_heights=1, fractions=(1.0, 0.5)
        )
    )


@dataclass(frozen=True)
class Choice:
    """The chosen plan, its prediction and the search's bookkeeping."""

    plan: Plan
    prediction: Prediction
    value: float
    evaluated: int


def search(
    field: HeightField,
    candidates: Sequence[Plan],
    model: DoughModel,
    target_mask: BoolArray,
    target_outline: FloatArray,
    press: PressParams,
    params: SearchParams,
) -> Choice | None:
    """The best candidate by the look-ahead value (None without a feasible one)."""
    now = grid_iou(field, target_mask)
    t = model.stroke_s
    first = []
    for plan in candidates:
        pred = model.predict(field, plan.stroke, target_mask)
        if pred.physics.max_force_n < params.force_limit_n:
            first.append((plan, pred))
    evaluated = len(candidates)
    first.sort(key=lambda c: -c[1].iou)
    best: Choice | None = None
    for plan, pred in first[: max(params.beam, 1)]:
        value = (pred.iou - now) / t
        if params.beam > 0:
            follow = rolls(
                pred.field, field_outline(pred.field), target_outline, press, params.second
            )
            gain2 = 0.0
            for nxt in follow:
                p2 = model.predict(pred.field, nxt.stroke, target_mask)
                if p2.physics.max_force_n < params.force_limit_n:
                    gain2 = max(gain2, p2.iou - pred.iou)
            evaluated += len(follow)
            value = (pred.iou - now + params.discount * gain2) / (2 * t)
        if best is None or value > best.value:
            best = Choice(plan, pred, value, 0)
    if best is None:
        return None
    return Choice(best.plan, best.prediction, best.value, evaluated)
