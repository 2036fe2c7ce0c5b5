"""``dough report``: the paper's tables and figures from runs, sweeps and real logs.

:func:`build_report` collects the runs under some folders
(:mod:`dough_framework.report_runs`), groups them by condition, assigns them to the
paper's experiments (:mod:`dough_framework.experiments`), checks the paper's findings
on them and writes ``report.md``, ``report.json`` and PNG figures into one folder.
Statistics are over runs: mean and population standard deviation (as the reference
README's table), "max IoU" is the best IoU any run reached.
"""

from __future__ import annotations

import json
import math
from collections import Counter
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from dough_framework.experiments import (
    EXPERIMENTS,
    Experiment,
    SyntheticParams,
    SyntheticResult,
    label,
    synthetic_deformation,
)
from dough_framework.report_figures import (
    experiment_figure,
    overview_figure,
    sim_vs_real_figure,
    synthetic_figure,
)
from dough_framework.report_runs import (
    FACTORS,
    Collection,
    Condition,
    ReportError,
    RunData,
    collect,
)

#: Time (s) at which experiment E compares how fast the IoU has grown.
EARLY_TIME_S = 100.0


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


def _num(value: float) -> float | None:
    return None if not math.isfinite(value) else round(value, 6)


def condition_name(condition: Condition, factors: Sequence[str] = FACTORS) -> str:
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
            "initial_iou_mean": _num(self.stat(lambda r: r.initial_iou)[0]),
            "final_iou_mean": _num(fi),
            "final_iou_std": _num(fi_sd),
            "max_iou": _num(best),
            "iou_increase_mean": _num(inc),
            "iou_increase_std": _num(inc_sd),
            "final_max_height_mm_mean": _num(h),
            "final_max_height_mm_std": _num(h_sd),
            "initial_chamfer_mm_mean": _num(ch0),
            "final_chamfer_mm_mean": _num(ch),
            "final_chamfer_mm_std": _num(ch_sd),
            "rolls_mean": _num(float(np.mean(rolls))) if rolls else None,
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


# ---------------------------------------------------------------------- findings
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


def _fmt(v: float, digits: int = 3) -> str:
    return "n/a" if not math.isfinite(v) else f"{v:.{digits}f}"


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
            f"{label('material', material)}: HP {_fmt(m['highest_point'])}, "
            f"C2D {_fmt(m['centroid_2d'])}, C3D {_fmt(m['centroid_3d'])}"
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
        f"final IoU Current {_fmt(cur)} vs Target {_fmt(tgt)}; at {t_late:.0f} s "
        f"{_fmt(cur_l)} vs {_fmt(tgt_l)}",
    )


def _shrink_lowers_iou(c: _Cells, source: str) -> Finding:
    base = c.mean(_final, shrink="disabled")
    parts, verdicts = [f"disabled {_fmt(base)}"], []
    for kind in ("forward", "side"):
        runs = c.runs(shrink=kind)
        v = mean_std(r.final_iou for r in runs)[0]
        excluded = sum(len(g.excluded) for g in c.groups if g.condition.shrink == kind)
        parts.append(f"{kind} {_fmt(v)} ({len(runs)} runs with a shrink, {excluded} without)")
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
                f"{label('start_point', start)}: Play-Doh {_fmt(pd)} vs plasticine {_fmt(pl)}"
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
        f"(mean {_fmt(rolls, 1)} rolls); final-IoU std {_fmt(sd_sand)} "
        f"vs {_fmt(sd_other)} for the doughs",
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
        f"+{' / +'.join(_fmt(v) for v in early)}; final +{' / +'.join(_fmt(v) for v in final)}",
    )


def _best_iou(c: _Cells, source: str) -> Finding:
    runs = c.runs(target="t3_5")
    best = max((r.max_iou for r in runs if math.isfinite(r.max_iou)), default=math.nan)
    return Finding(
        "Best run IoU reaches 0.90 (T3.5)",
        "E",
        source,
        (best >= 0.90) if math.isfinite(best) else None,
        f"best IoU of {len(runs)} T3.5 runs: {_fmt(best)}",
    )


# ---------------------------------------------------------------------- markdown
def _pm(mean: float | None, std: float | None, digits: int = 3) -> str:
    if mean is None:
        return "–"
    return f"{mean:.{digits}f} ± {std:.{digits}f}" if std is not None else f"{mean:.{digits}f}"


def _table(header: Sequence[str], rows: Iterable[Sequence[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return lines + [""]


def _early_text(s: dict[str, Any]) -> str:
    if not s["stopped_early"]:
        return "0"
    reasons = ", ".join(f"{reason} ({n})" for reason, n in s["stop_reasons"].items())
    return f"{s['stopped_early']}: {reasons}"


def _group_rows(
    groups: Sequence[Group], factors: Sequence[str], experiment: Experiment | None
) -> tuple[list[str], list[list[str]]]:
    variants = any(g.variant for g in groups)
    header = [f.replace("_", " ") for f in factors] + ["source"] + (["variant"] if variants else [])
    header += [
        "runs",
        "initial IoU",
        "final IoU",
        "max IoU",
        "final max height (mm)",
        "rolls",
        "stopped early",
    ]
    metric = experiment.metric if experiment else "iou"
    if metric == "iou_increase":
        header.insert(header.index("max IoU"), "IoU increase")
    if metric == "chamfer":
        header += ["Chamfer (mm) first -> last"]
    if experiment is not None and experiment.shrink_must_fire:
        header += ["not counted (no shrink)"]
    rows = []
    for g in groups:
        s = g.summary()
        row = [label(f, g.condition.get(f)) for f in factors] + [g.source]
        row += [g.variant or "–"] if variants else []
        rolls = (
            "–"
            if s["rolls_mean"] is None
            else f"{s['rolls_mean']:.1f} ({s['rolls_min']}-{s['rolls_max']})"
        )
        row += [
            str(s["runs"]),
            _pm(s["initial_iou_mean"], None),
            _pm(s["final_iou_mean"], s["final_iou_std"]),
            _pm(s["max_iou"], None),
            _pm(s["final_max_height_mm_mean"], s["final_max_height_mm_std"], 1),
            rolls,
            _early_text(s),
        ]
        if metric == "iou_increase":
            row.insert(
                header.index("IoU increase"), _pm(s["iou_increase_mean"], s["iou_increase_std"])
            )
        if metric == "chamfer":
            first = _pm(s["initial_chamfer_mm_mean"], None, 1)
            row += [f"{first} -> {_pm(s['final_chamfer_mm_mean'], s['final_chamfer_mm_std'], 1)}"]
        if experiment is not None and experiment.shrink_must_fire:
            row += [str(s["shrink_excluded"])]
        rows.append(row)
    return header, rows


def _pivot(experiment: Experiment, groups: Sequence[Group], source: str) -> list[str]:
    """Final IoU mean ± std with the second factor as rows, the first as columns."""
    col_f, row_f = list(experiment.levels)[:2]
    cells: dict[tuple[str, str], Group] = {
        (g.condition.get(row_f), g.condition.get(col_f)): g
        for g in groups
        if g.source == source and not g.variant and g.runs
    }
    if not cells:
        return []
    rows = []
    for rv in experiment.levels[row_f]:
        row = [label(row_f, rv)]
        for cv in experiment.levels[col_f]:
            g = cells.get((rv, cv))
            if g is None:
                row.append("–")
                continue
            s = g.summary()
            text = _pm(s["final_iou_mean"], s["final_iou_std"])
            if s["runs"] != 3:
                text += f" (n={s['runs']})"
            if s["stopped_early"]:
                text += f" ({s['stopped_early']} stopped early)"
            row.append(text)
        rows.append(row)
    header = [f"final IoU ({source})"] + [label(col_f, v) for v in experiment.levels[col_f]]
    return _table(header, rows)


@dataclass
class Report:
    """What :func:`build_report` wrote."""

    out: Path
    markdown: str
    data: dict[str, Any]
    figures: list[Path]


def _experiment_section(
    experiment: Experiment, groups: list[Group], out: Path, figures: list[Path]
) -> list[str]:
    runs = [r for g in groups for r in g.runs]
    lines = [
        f"## Experiment {experiment.name}: {experiment.title}",
        "",
        f"Setting: {experiment.setting()}.",
        "",
    ]
    varied = list(experiment.levels)
    if len(varied) == 2:
        for source in ("sim", "real"):
            lines += _pivot(experiment, groups, source)
    header, rows = _group_rows(groups, varied, experiment)
    lines += _table(header, rows)
    if experiment.shrink_must_fire:
        lines += [
            "Shrink-enabled runs count only if a shrink action was executed (as in the paper); "
            "runs without a recording count (shrink use unknown).",
            "",
        ]
    quantities = {
        "iou": ["iou", "height"],
        "iou_increase": ["iou_increase", "iou", "height"],
        "chamfer": ["chamfer", "iou", "height"],
    }
    plain = [r for r in runs if not r.variant]
    for q in quantities[experiment.metric]:
        if runs:
            path = experiment_figure(
                experiment, plain or runs, q, out / f"{experiment.name}_{q}.png"
            )
            figures.append(path)
            lines += [f"![{experiment.name} {q}]({path.name})", ""]
    return lines


def _sim_vs_real(groups: Sequence[Group]) -> list[tuple[Condition, Group, list[Group]]]:
    sim = {g.condition: g for g in groups if g.source == "sim" and not g.variant and g.runs}
    pairs = []
    for condition, sg in sorted(sim.items()):
        real = [g for g in groups if g.source == "real" and g.condition == condition and g.runs]
        if real:
            pairs.append((condition, sg, real))
    return pairs


def _both(s: dict[str, Any], r: dict[str, Any], key: str, digits: int = 3) -> str:
    """``sim / real`` of one summary entry (with its std where there is one)."""
    std = key.replace("_mean", "_std")
    return " / ".join(_pm(d[key], d.get(std), digits) for d in (s, r))


def _sim_vs_real_section(
    pairs: Sequence[tuple[Condition, Group, list[Group]]], out: Path, figures: list[Path]
) -> list[str]:
    rows = []
    for condition, sg, real in pairs:
        s = sg.summary()
        for rg in real:
            r = rg.summary()
            rows.append(
                [
                    condition_name(condition) + (f" [{rg.variant}]" if rg.variant else ""),
                    f"{s['runs']} / {r['runs']}",
                    _both(s, r, "initial_iou_mean"),
                    _both(s, r, "final_iou_mean"),
                    _both(s, r, "final_max_height_mm_mean", 1),
                    f"{_pm(s['rolls_mean'], None, 1)} / {_pm(r['rolls_mean'], None, 1)}",
                    f"{s['stopped_early']} / {r['stopped_early']}",
                ]
            )
    header = ["condition", "runs sim / real", "initial IoU", "final IoU (sim / real)"]
    header += ["final max height (mm)", "rolls", "stopped early"]
    lines = ["## Simulated vs real (conditions in both)", "", *_table(header, rows)]
    plots = [(condition_name(c), sg.runs, real[0].runs) for c, sg, real in pairs]  # plain first
    path = sim_vs_real_figure(plots, out / "sim_vs_real_iou.png")
    figures.append(path)
    return lines + [f"![sim vs real]({path.name})", ""]


def build_report(
    roots: Sequence[Path],
    out: Path,
    synthetic: bool | None = None,
    synthetic_params: SyntheticParams | None = None,
) -> Report:
    """Collect the runs under ``roots`` and write the report into ``out``.

    ``synthetic``: run F's synthetic DCD deformation (None: when F has runs).
    """
    out.mkdir(parents=True, exist_ok=True)
    found: Collection = collect(list(roots), exclude=out)
    valid = [r for r in found.runs if not r.failed and r.time_s.size]
    failed = [r for r in found.runs if r.failed or not r.time_s.size]
    if not valid and not failed:
        raise ReportError("no runs with logged iterations")
    figures: list[Path] = []
    groups = group_runs(valid)
    sources = [s for s in ("sim", "real") if any(r.source == s for r in valid)]
    md = ["# Dough shaping report", ""]
    md += [
        f"Read {', '.join(str(r) for r in roots)}: {len(valid)} runs "
        f"({', '.join(f'{sum(r.source == s for r in valid)} {s}' for s in sources) or 'none'}), "
        f"{len(failed)} failed, {len(found.skipped)} files skipped, "
        f"{len(found.duplicates)} duplicate runs.",
        "",
        "IoU is the paper's pixel IoU of the CSV logs; ± is the population standard "
        "deviation over runs; max IoU is the best any run reached; rolls = last iteration.",
        "",
        "## All conditions",
        "",
    ]
    header, rows = _group_rows(groups, FACTORS, None)
    md += _table(header, rows)
    if valid:
        names = [
            condition_name(r.condition)
            + (f" [{r.variant}]" if r.variant else "")
            + f" ({r.source})"
            for r in valid
        ]
        figures.append(overview_figure(valid, names, out / "overview.png"))
        md += ["![overview](overview.png)", ""]
    md += ["## Runs", ""]
    md += _table(
        [
            "run",
            "source",
            "condition",
            "seed",
            "initial IoU",
            "final IoU",
            "final max height (mm)",
            "rolls",
            "ended",
        ],
        [
            [
                f"`{r.path}`",
                r.source,
                condition_name(r.condition) + (f" [{r.variant}]" if r.variant else ""),
                "–" if r.seed is None else str(r.seed),
                _fmt(r.initial_iou),
                _fmt(r.final_iou),
                _fmt(r.final_max_height_m * 1000.0, 1),
                str(r.rolls),
                r.end_reason,
            ]
            for r in valid
        ],
    )
    experiment_groups: dict[str, list[Group]] = {}
    experiments_json: dict[str, Any] = {}
    for experiment in EXPERIMENTS:
        runs = [r for r in valid if experiment.matches(r.condition)]
        if not runs:
            continue
        eg = group_runs(runs, experiment)
        experiment_groups[experiment.name] = eg
        before = len(figures)
        md += _experiment_section(experiment, eg, out, figures)
        experiments_json[experiment.name] = {
            "title": experiment.title,
            "setting": experiment.setting(),
            "groups": [g.summary() for g in eg],
            "figures": [p.name for p in figures[before:]],
        }
    synthetic_result: SyntheticResult | None = None
    if synthetic or (synthetic is None and "F" in experiment_groups):
        synthetic_result = synthetic_deformation(synthetic_params)
        path = synthetic_figure(synthetic_result, out / "F_dcd_synthetic.png")
        figures.append(path)
        loss = synthetic_result.loss
        md += [
            "## Experiment F, synthetic: deforming a cloud by descent on the DCD",
            "",
            f"DCD loss {loss[0]:.3f} -> {loss[-1]:.3f} in {len(loss) - 1} steps "
            f"({synthetic_result.params}).",
            "",
            f"![F synthetic]({path.name})",
            "",
        ]
    pairs = _sim_vs_real(groups)
    if pairs:
        md += _sim_vs_real_section(pairs, out, figures)
    checked = findings(experiment_groups, sources) if experiment_groups else []
    if checked:
        md += ["## The paper's findings in these runs", ""]
        verdict = {True: "yes", False: "no", None: "not enough runs"}
        md += _table(
            ["finding", "exp.", "source", "holds", "numbers"],
            [[f.claim, f.experiment, f.source, verdict[f.holds], f.numbers] for f in checked],
        )
    if failed:
        md += ["## Failed runs", ""]
        md += [f"- `{r.path}`: {r.error or 'no iterations logged'}" for r in failed] + [""]
    if found.skipped:
        md += ["## Skipped files", ""]
        md += [f"- `{p}`: {reason}" for p, reason in found.skipped] + [""]
    if found.duplicates:
        md += ["## Duplicate runs (same condition and seed as a run above; not counted)", ""]
        md += [f"- `{p}`" for p in found.duplicates] + [""]
    data: dict[str, Any] = {
        "roots": [str(r) for r in roots],
        "groups": [g.summary() for g in groups],
        "experiments": experiments_json,
        "findings": [f.to_json() for f in checked],
        "sim_vs_real": [
            {
                "condition": {f: c.get(f) for f in FACTORS},
                "sim": sg.summary(),
                "real": [rg.summary() for rg in real],
            }
            for c, sg, real in pairs
        ],
        "runs": [_run_json(r) for r in valid],
        "failed": [
            {"path": str(r.path), "error": r.error or "no iterations logged"} for r in failed
        ],
        "skipped": [{"path": str(p), "reason": reason} for p, reason in found.skipped],
        "duplicates": [str(p) for p in found.duplicates],
        "figures": [p.name for p in figures],
    }
    if synthetic_result is not None:
        data["dcd_synthetic"] = {
            "params": vars(synthetic_result.params),
            "loss": [round(float(v), 6) for v in synthetic_result.loss],
        }
    text = "\n".join(md).rstrip() + "\n"
    (out / "report.md").write_text(text)
    (out / "report.json").write_text(json.dumps(data, indent=1) + "\n")
    return Report(out, text, data, figures)


def _run_json(r: RunData) -> dict[str, Any]:
    return {
        "path": str(r.path),
        "source": r.source,
        "condition": {f: r.condition.get(f) for f in FACTORS},
        "variant": r.variant,
        "seed": r.seed,
        "sweep": r.sweep,
        "initial_iou": _num(r.initial_iou),
        "final_iou": _num(r.final_iou),
        "max_iou": _num(r.max_iou),
        "final_max_height_m": _num(r.final_max_height_m),
        "final_chamfer_m": _num(r.final_chamfer_m),
        "rolls": r.rolls,
        "ended": r.end_reason,
        "stopped_early": r.stopped_early,
        "shrink_used": r.shrink_used,
    }
