"""The paper's findings (METHOD.md, "Findings to expect") checked on a set of runs."""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any

from dough_framework.experiments.definitions import EXPERIMENTS, Experiment, label
from dough_framework.report.runs import RunData
from dough_framework.report.stats import Group, fmt, mean_std, value_at

#: Time (s) at which experiment E compares how fast the IoU has grown.
EARLY_TIME_S = 100.0


@dataclass
class Finding:
    """One of the paper's findings checked on the runs of one source."""

    claim: str
    experiment: str
    source: str
    holds: bool | None  # None: not enough runs to tell
    numbers: str

    def to_json(self) -> dict[str, Any]:
        return {
            "claim": self.claim,
            "experiment": self.experiment,
            "source": self.source,
            "holds": self.holds,
            "numbers": self.numbers,
        }


class _Cells:
    """Final-IoU (and other) statistics of an experiment's counted runs, by level."""

    def __init__(self, experiment: Experiment, groups: Sequence[Group], source: str) -> None:
        self.experiment = experiment
        self.groups = [g for g in groups if g.source == source and not g.variant]

    def runs(self, **levels: str) -> list[RunData]:
        return [
            r
            for g in self.groups
            if all(g.condition.get(f) == v for f, v in levels.items())
            for r in g.runs
        ]

    def mean(self, value: Callable[[RunData], float], **levels: str) -> float:
        return mean_std(value(r) for r in self.runs(**levels))[0]


def _final(r: RunData) -> float:
    return r.final_iou


def _all_finite(values: Iterable[float]) -> bool:
    vals = list(values)
    return bool(vals) and all(math.isfinite(v) for v in vals)


def findings(experiment_groups: dict[str, list[Group]], sources: Sequence[str]) -> list[Finding]:
    """The paper's findings (METHOD.md) checked on each source's runs."""
    out: list[Finding] = []
    by_name = {e.name: e for e in EXPERIMENTS}
    for source in sources:
        cells = {n: _Cells(by_name[n], experiment_groups.get(n, []), source) for n in by_name}
        checked = [
            _highest_point_wins(cells["B"], source),
            _current_beats_target(cells["C"], source),
            _shrink_lowers_iou(cells["D"], source),
            _play_doh_easier(cells["A"], source),
            _sand_unstable(cells["A"], source),
            _small_targets_faster(cells["E"], source),
            _best_iou(cells["E"], source),
        ]
        out += [f for f in checked if any(g.runs or g.excluded for g in cells[f.experiment].groups)]
    return out


def _highest_point_wins(c: _Cells, source: str) -> Finding:
    parts, verdicts = [], []
    for material in ("play_doh", "plasticine"):
        m = {
            s: c.mean(_final, material=material, start_point=s)
            for s in ("centroid_2d", "centroid_3d", "highest_point")
        }
        if not _all_finite(m.values()):
            continue
        verdicts.append(m["highest_point"] > max(m["centroid_2d"], m["centroid_3d"]))
        parts.append(
            f"{label('material', material)}: HP {fmt(m['highest_point'])}, "
            f"C2D {fmt(m['centroid_2d'])}, C3D {fmt(m['centroid_3d'])}"
        )
    return Finding(
        "Highest-Point beats the 2-D/3-D centroids (final IoU)",
        "B",
        source,
        all(verdicts) if verdicts else None,
        "; ".join(parts) or "no complete start-method comparison",
    )


def _current_beats_target(c: _Cells, source: str) -> Finding:
    cur, tgt = c.mean(_final, end_point="current"), c.mean(_final, end_point="target")
    t_late = EARLY_TIME_S * 2.0
    cur_l = c.mean(lambda r: value_at(r, t_late, lambda x: x.iou), end_point="current")
    tgt_l = c.mean(lambda r: value_at(r, t_late, lambda x: x.iou), end_point="target")
    holds = cur > tgt if _all_finite((cur, tgt)) else None
    return Finding(
        "Current beats Target (especially late in a run)",
        "C",
        source,
        holds,
        f"final IoU Current {fmt(cur)} vs Target {fmt(tgt)}; at {t_late:.0f} s "
        f"{fmt(cur_l)} vs {fmt(tgt_l)}",
    )


def _shrink_lowers_iou(c: _Cells, source: str) -> Finding:
    base = c.mean(_final, shrink="disabled")
    parts, verdicts = [f"disabled {fmt(base)}"], []
    for kind in ("forward", "side"):
        runs = c.runs(shrink=kind)
        v = mean_std(r.final_iou for r in runs)[0]
        excluded = sum(len(g.excluded) for g in c.groups if g.condition.shrink == kind)
        parts.append(f"{kind} {fmt(v)} ({len(runs)} runs with a shrink, {excluded} without)")
        if math.isfinite(v) and math.isfinite(base):
            verdicts.append(v < base)
    return Finding(
        "Shrinking as designed lowers IoU (runs where shrink fired)",
        "D",
        source,
        all(verdicts) if verdicts else None,
        "; ".join(parts),
    )


def _play_doh_easier(c: _Cells, source: str) -> Finding:
    parts, verdicts = [], []
    for start in ("centroid_2d", "centroid_3d", "highest_point"):
        pd = c.mean(_final, material="play_doh", start_point=start)
        pl = c.mean(_final, material="plasticine", start_point=start)
        if _all_finite((pd, pl)):
            verdicts.append(pd > pl)
            parts.append(
                f"{label('start_point', start)}: Play-Doh {fmt(pd)} vs plasticine {fmt(pl)}"
            )
    return Finding(
        "Play-Doh is easier than plasticine (final IoU)",
        "A",
        source,
        all(verdicts) if verdicts else None,
        "; ".join(parts) or "no Play-Doh/plasticine pair",
    )


def _sand_unstable(c: _Cells, source: str) -> Finding:
    sand = c.runs(material="kinetic_sand")
    early = [r for r in sand if r.stopped_early]
    other = [r for r in c.runs() if r.condition.material != "kinetic_sand"]
    sd_sand = mean_std(r.final_iou for r in sand)[1]
    sd_other = mean_std(r.final_iou for r in other)[1]
    rolls = mean_std(float(r.rolls) for r in sand)[0]
    return Finding(
        "Kinetic sand is unstable (runs stop early: the sand breaks apart)",
        "A",
        source,
        (2 * len(early) > len(sand)) if sand else None,
        f"{len(early)} of {len(sand)} kinetic-sand runs stopped early "
        f"(mean {fmt(rolls, 1)} rolls); final-IoU std {fmt(sd_sand)} "
        f"vs {fmt(sd_other)} for the doughs",
    )


def _small_targets_faster(c: _Cells, source: str) -> Finding:
    def increase(r: RunData) -> float:
        return value_at(r, EARLY_TIME_S, lambda x: x.iou) - r.initial_iou

    early = [c.mean(increase, target=t) for t in ("t3_5", "t4_0", "t4_5")]
    final = [
        c.mean(lambda r: r.final_iou - r.initial_iou, target=t) for t in ("t3_5", "t4_0", "t4_5")
    ]
    holds = (early[0] > early[1] > early[2]) if _all_finite(early) else None
    return Finding(
        f"Smaller targets gain IoU faster (increase after {EARLY_TIME_S:.0f} s)",
        "E",
        source,
        holds,
        f"T3.5 / T4.0 / T4.5: after {EARLY_TIME_S:.0f} s "
        f"+{' / +'.join(fmt(v) for v in early)}; final +{' / +'.join(fmt(v) for v in final)}",
    )


def _best_iou(c: _Cells, source: str) -> Finding:
    runs = c.runs(target="t3_5")
    best = max((r.max_iou for r in runs if math.isfinite(r.max_iou)), default=math.nan)
    return Finding(
        "Best run IoU reaches 0.90 (T3.5)",
        "E",
        source,
        (best >= 0.90) if math.isfinite(best) else None,
        f"best IoU of {len(runs)} T3.5 runs: {fmt(best)}",
    )
