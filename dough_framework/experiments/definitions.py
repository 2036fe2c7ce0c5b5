"""The paper's experiments A-F as data: their fixed setting, the factors they vary and
how they are plotted, and F's synthetic part (a cloud deformed by descent on the DCD).

The grids themselves are run by ``conf/experiment/<name>.yaml``; a report assigns every
run whose condition matches an experiment to it, so runs are shared as in the paper
(B is A without kinetic sand; E's T4.0 runs are A's Play-Doh Highest-Point runs).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from hydra.experimental.callback import Callback
from omegaconf import DictConfig

from dough_framework.dcd import deform_by_sgd
from dough_framework.experiments.conditions import TARGET_INCHES, Condition
from dough_framework.geometry import circle_polygon, fill_polygon
from dough_framework.types import FloatArray

#: Display names of config values, by factor (the paper's spelling).
LABELS: dict[str, dict[str, str]] = {
    "material": {
        "play_doh": "Play-Doh",
        "plasticine": "Plasticine",
        "kinetic_sand": "Kinetic sand",
    },
    "start_point": {
        "centroid_2d": "Centroid-2D",
        "centroid_3d": "Centroid-3D",
        "highest_point": "Highest-Point",
        "dcd": "DCD",
    },
    "end_point": {"target": "Target", "current": "Current"},
    "shrink": {
        "disabled": "Shrink-Disabled",
        "forward": "Forward-Shrink",
        "side": "Side-Shrink",
        "gated": "Gated-Shrink",
    },
    "target": {name: f"T{inch:.1f}" for name, inch in TARGET_INCHES.items()},
}


def label(factor: str, value: str) -> str:
    """The paper's name for a config value (the value itself when it has none)."""
    return LABELS.get(factor, {}).get(value, value)


@dataclass(frozen=True)
class Experiment:
    """One experiment: runs matching ``fixed`` with a factor of ``levels`` in each level.

    ``lines`` is the factor told apart by colour, ``panels`` (optional) the factor with
    one plot panel per level. ``metric`` is what its main figure shows over time:
    ``iou``, ``iou_increase`` (over the run's initial IoU) or ``chamfer``.
    ``shrink_must_fire``: shrink-enabled runs count only if a shrink was executed.
    """

    name: str
    title: str
    fixed: dict[str, str]
    levels: dict[str, tuple[str, ...]]
    lines: str
    panels: str | None = None
    metric: str = "iou"
    shrink_must_fire: bool = False

    def matches(self, condition: Condition) -> bool:
        return all(condition.get(f) == v for f, v in self.fixed.items()) and all(
            condition.get(f) in values for f, values in self.levels.items()
        )

    def setting(self) -> str:
        """The fixed setting in words, e.g. ``T4.0, end Target, Shrink-Disabled``."""
        return ", ".join(label(f, v) for f, v in self.fixed.items())


_MATERIALS = ("play_doh", "plasticine", "kinetic_sand")
_STARTS = ("centroid_2d", "centroid_3d", "highest_point")

EXPERIMENTS: tuple[Experiment, ...] = (
    Experiment(
        "A",
        "Materials x start-point methods",
        {"target": "t4_0", "end_point": "target", "shrink": "disabled"},
        {"material": _MATERIALS, "start_point": _STARTS},
        lines="material",
        panels="start_point",
    ),
    Experiment(
        "B",
        "Start-point methods",
        {"target": "t4_0", "end_point": "target", "shrink": "disabled"},
        {"material": _MATERIALS[:2], "start_point": _STARTS},
        lines="start_point",
        panels="material",
    ),
    Experiment(
        "C",
        "End-point methods",
        {
            "target": "t4_5",
            "material": "play_doh",
            "start_point": "highest_point",
            "shrink": "disabled",
        },
        {"end_point": ("target", "current")},
        lines="end_point",
    ),
    Experiment(
        "D",
        "Shrink action",
        {
            "target": "t3_5",
            "material": "play_doh",
            "start_point": "highest_point",
            "end_point": "target",
        },
        {"shrink": ("disabled", "forward", "side", "gated")},
        lines="shrink",
        shrink_must_fire=True,
    ),
    Experiment(
        "E",
        "Target sizes",
        {
            "material": "play_doh",
            "start_point": "highest_point",
            "end_point": "target",
            "shrink": "disabled",
        },
        {"target": ("t3_5", "t4_0", "t4_5")},
        lines="target",
        metric="iou_increase",
    ),
    Experiment(
        "F",
        "Differentiable (DCD) start point",
        {"target": "t4_5", "start_point": "dcd", "end_point": "target", "shrink": "disabled"},
        {"material": _MATERIALS},
        lines="material",
        metric="chamfer",
    ),
)


@dataclass(frozen=True)
class SyntheticParams:
    """F's synthetic deformation: the top surface of the moulded cylinder (METHOD.md:
    5.6 cm x 1.6 cm) is moved by gradient descent on the DCD toward the target disc of
    the same volume (T4.5: 3.8 mm thick). Both are square lattices of ``spacing_m``.

    Distances are in units of the target radius; the paper's alpha = 1000 gives a
    kernel of 1.8 mm there, far shorter than the 12 mm between the two surfaces, and
    no point moves (every gradient underflows): ``alpha`` = 100 (5.7 mm) does. The loss
    is a mean over points, so ``lr`` (per unit gradient, unit-free) is large.
    """

    source_diameter_m: float = 0.056
    source_height_m: float = 0.016
    target_inch: float = 4.5
    spacing_m: float = 0.0015
    alpha: float = 100.0
    lr: float = 10.0
    steps: int = 300


@dataclass
class SyntheticResult:
    """Source, target and deformed clouds (N x 3, metres) and the loss per step."""

    params: SyntheticParams
    source: FloatArray
    target: FloatArray
    deformed: FloatArray
    loss: FloatArray = field(default_factory=lambda: np.empty(0))


def synthetic_deformation(params: SyntheticParams | None = None) -> SyntheticResult:
    """Run F's synthetic experiment (deterministic: no randomness involved)."""
    p = params or SyntheticParams()
    r_source = p.source_diameter_m / 2.0
    r_target = p.target_inch * 0.0254 / 2.0
    target_height = p.source_height_m * (r_source / r_target) ** 2  # same volume
    src_xy = fill_polygon(circle_polygon((0.0, 0.0), r_source), p.spacing_m)
    tgt_xy = fill_polygon(circle_polygon((0.0, 0.0), r_target), p.spacing_m)
    source = np.column_stack([src_xy, np.full(len(src_xy), p.source_height_m)])
    target = np.column_stack([tgt_xy, np.full(len(tgt_xy), target_height)])
    deformed, loss = deform_by_sgd(source, target, p.steps, p.lr, alpha=p.alpha, scale=r_target)
    return SyntheticResult(p, source, target, deformed, loss)


class PointToCommand(Callback):
    """Hydra callback of an experiment that is not a rolling run (G, tactile): it stops
    ``dough run experiment=G`` before anything runs and names the command to use.

    Hydra turns exceptions in callbacks into warnings, so it exits the way the ``dough``
    command line reports a configuration error: one line on stderr, exit status 2.
    """

    def __init__(self, experiment: str, command: str) -> None:
        self.experiment = experiment
        self.command = command

    def _refuse(self) -> None:
        print(
            f"dough: error: experiment {self.experiment} is not a rolling run: use "
            f"`{self.command}` (see docs/EXPERIMENTS.md)",
            file=sys.stderr,
        )
        raise SystemExit(2)

    def on_run_start(self, config: DictConfig, **kwargs: Any) -> None:
        self._refuse()

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        self._refuse()
