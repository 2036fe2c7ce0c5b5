"""Statistics over runs: groups by (source, condition, variant), mean and population
standard deviation (as the reference README's table), values at a given time."""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from dough_framework.experiments.conditions import FACTORS, Condition
from dough_framework.experiments.definitions import Experiment, label
from dough_framework.report.runs import RunData


def mean_std(values: Iterable[float]) -> tuple[float, float]:
    """Mean and population standard deviation of the finite values (NaN, NaN if none)."""
    arr = np.asarray([v for v in values if math.isfinite(v)], dtype=np.float64)
    if arr.size == 0:
        return math.nan, math.nan
    return float(arr.mean()), float(arr.std())


def value_at(run: RunData, t: float, series: Callable[[RunData], np.ndarray]) -> float:
    """A run's series at time ``t`` (linear between iterations, last value after its end)."""
    y = series(run)
    ok = ~np.isnan(y)
    if not ok.any():
        return math.nan
    return float(np.interp(t, run.time_s[ok], y[ok]))


def fmt(v: float, digits: int = 3) -> str:
    """A number for the tables ("n/a" when not finite)."""
    return "n/a" if not math.isfinite(v) else f"{v:.{digits}f}"


def rounded(value: float) -> float | None:
    """A number for JSON: rounded to 6 digits, None when not finite."""
    return None if not math.isfinite(value) else round(value, 6)


def condition_name(condition: Condition, factors: Sequence[str] = FACTORS) -> str:
    """``Play-Doh / Highest-Point / ...``: the paper's names of the factors."""
    return " / ".join(label(f, condition.get(f)) for f in factors)


@dataclass
class Group:
    """The runs of one (source, condition, variant)."""

    source: str
    condition: Condition
    variant: str
    runs: list[RunData] = field(default_factory=list)
    excluded: list[RunData] = field(default_factory=list)  # D: shrink never executed

    def stat(self, value: Callable[[RunData], float]) -> tuple[float, float]:
        return mean_std(value(r) for r in self.runs)

    @property
    def early(self) -> Counter[str]:
        return Counter(r.end_reason for r in self.runs if r.stopped_early)

    def summary(self) -> dict[str, Any]:
        """Everything the tables show, as JSON data."""
        fi, fi_sd = self.stat(lambda r: r.final_iou)
        inc, inc_sd = self.stat(lambda r: r.final_iou - r.initial_iou)
        h, h_sd = self.stat(lambda r: r.final_max_height_m * 1000.0)
        ch, ch_sd = self.stat(lambda r: r.final_chamfer_m * 1000.0)
        ch0, _ = self.stat(
            lambda r: (
                math.nan if r.chamfer_m is None or not r.chamfer_m.size else r.chamfer_m[0] * 1000.0
            )
        )
        rolls = [r.rolls for r in self.runs]
        best = max((r.max_iou for r in self.runs if math.isfinite(r.max_iou)), default=math.nan)
        return {
            "source": self.source,
            "condition": {f: self.condition.get(f) for f in FACTORS},
            "variant": self.variant,
            "runs": len(self.runs),
            "initial_iou_mean": rounded(self.stat(lambda r: r.initial_iou)[0]),
            "final_iou_mean": rounded(fi),
            "final_iou_std": rounded(fi_sd),
            "max_iou": rounded(best),
            "iou_increase_mean": rounded(inc),
            "iou_increase_std": rounded(inc_sd),
            "final_max_height_mm_mean": rounded(h),
            "final_max_height_mm_std": rounded(h_sd),
            "initial_chamfer_mm_mean": rounded(ch0),
            "final_chamfer_mm_mean": rounded(ch),
            "final_chamfer_mm_std": rounded(ch_sd),
            "rolls_mean": rounded(float(np.mean(rolls))) if rolls else None,
            "rolls_min": min(rolls, default=None),
            "rolls_max": max(rolls, default=None),
            "stopped_early": sum(self.early.values()),
            "stop_reasons": dict(self.early),
            "shrink_excluded": len(self.excluded),
            "paths": [str(r.path) for r in self.runs],
        }


def group_runs(runs: Iterable[RunData], experiment: Experiment | None = None) -> list[Group]:
    """Runs grouped by (source, condition, variant), in a stable order; with
    ``experiment.shrink_must_fire``, shrink-enabled runs without a shrink are set aside."""
    groups: dict[tuple[str, Condition, str], Group] = {}
    for run in runs:
        key = (run.source, run.condition, run.variant)
        group = groups.setdefault(key, Group(*key))
        fired = run.shrink_used
        if (
            experiment is not None
            and experiment.shrink_must_fire
            and run.condition.shrink != "disabled"
            and fired is False
        ):
            group.excluded.append(run)
        else:
            group.runs.append(run)
    order = {"sim": 0, "real": 1}

    def sort_key(g: Group) -> tuple[Any, ...]:
        levels = []
        for f in FACTORS:
            values = experiment.levels.get(f, ()) if experiment else ()
            v = g.condition.get(f)
            levels.append(values.index(v) if v in values else len(values))
        return (order.get(g.source, 2), *levels, g.condition, g.variant)

    return sorted(groups.values(), key=sort_key)
