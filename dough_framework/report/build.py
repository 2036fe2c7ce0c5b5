"""``dough report``: the paper's tables and figures from runs, sweeps and real logs.

:func:`build_report` collects the runs under some folders
(:mod:`dough_framework.report.runs`), groups them by condition, assigns them to the
paper's experiments (:mod:`dough_framework.experiments.definitions`), checks the paper's findings
on them and writes ``report.md``, ``report.json`` and PNG figures into one folder.
Statistics are over runs: mean and population standard deviation (as the reference
README's table), "max IoU" is the best IoU any run reached.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dough_framework.experiments.definitions import (
    EXPERIMENTS,
    Experiment,
    SyntheticParams,
    SyntheticResult,
    label,
    synthetic_deformation,
)
from dough_framework.progress import Progress
from dough_framework.report.figures import (
    experiment_figure,
    overview_figure,
    sim_vs_real_figure,
    synthetic_figure,
)
from dough_framework.report.findings import findings
from dough_framework.report.policies import policy_section
from dough_framework.report.runs import (
    FACTORS,
    Collection,
    Condition,
    ReportError,
    RunData,
    collect,
)
from dough_framework.report.stats import Group, condition_name, fmt, group_runs, rounded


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
    progress: Progress | None = None,
) -> Report:
    """Collect the runs under ``roots`` and write the report into ``out``.

    ``synthetic``: run F's synthetic DCD deformation (None: when F has runs);
    ``progress`` counts the runs read.
    """
    out.mkdir(parents=True, exist_ok=True)
    found: Collection = collect(list(roots), exclude=out, progress=progress)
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
                fmt(r.initial_iou),
                fmt(r.final_iou),
                fmt(r.final_max_height_m * 1000.0, 1),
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
    policies_md, policies_json = policy_section(valid, out, figures)
    md += policies_md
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
        "policies": policies_json,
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
        "initial_iou": rounded(r.initial_iou),
        "final_iou": rounded(r.final_iou),
        "max_iou": rounded(r.max_iou),
        "final_max_height_m": rounded(r.final_max_height_m),
        "final_chamfer_m": rounded(r.final_chamfer_m),
        "rolls": r.rolls,
        "ended": r.end_reason,
        "stopped_early": r.stopped_early,
        "shrink_used": r.shrink_used,
    }
