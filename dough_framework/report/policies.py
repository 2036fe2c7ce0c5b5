"""Experiment H in a report: whole-plan policies side by side.

The runs of an ``experiment=H`` sweep are told apart by their policy (Hydra's choice
of the ``policy`` group) and, for the heuristic, its shrink (``heuristic``,
``heuristic + gated``). Per material and target: final IoU, IoU at 100 s and 200 s
(mean ± population std), the rolls ``lookahead`` needs to reach the heuristic's mean
final IoU (mean over its runs that reach it, and that as a share of the heuristic's
rolls), and, from each look-ahead run's ``lookahead.csv``, the mean absolute error of
the predicted against the next observed metric IoU. The figure shows the mean IoU
over time per policy (a band of ± 1 std), one panel per material and target.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from omegaconf import OmegaConf

from dough_framework.experiments.definitions import label
from dough_framework.report.runs import RunData
from dough_framework.report.stats import fmt, mean_std, rounded, value_at

EXPERIMENT = "H"
#: Policies in table order (labels as the tables print them).
POLICIES = ("heuristic", "heuristic + gated", "lookahead")
_COLORS = {"heuristic": "tab:blue", "heuristic + gated": "tab:orange", "lookahead": "tab:green"}
_TIMES = np.linspace(0.0, 300.0, 121)


def policy_of(run: RunData) -> str:
    """The run's policy label: Hydra's ``policy`` choice (``heuristic`` when the run
    predates policies), with ``+ <shrink>`` for a heuristic that shrinks."""
    choices: dict[str, Any] = {}
    hydra_yaml = run.path / ".hydra" / "hydra.yaml"
    if hydra_yaml.is_file():
        loaded = OmegaConf.to_container(OmegaConf.load(hydra_yaml), resolve=False)
        if isinstance(loaded, dict):
            choices = dict(loaded.get("hydra", {}).get("runtime", {}).get("choices", {}))
    policy = str(choices.get("policy") or "heuristic")
    if policy == "heuristic" and run.condition.shrink != "disabled":
        return f"heuristic + {run.condition.shrink}"
    return policy


def prediction_errors(run: RunData) -> list[float]:
    """|predicted IoU - the next frame's metric IoU| of a look-ahead run, per roll."""
    path = run.path / "lookahead.csv"
    if not path.is_file():
        return []
    with path.open(newline="") as f:
        rows = list(csv.DictReader(f))
    out = []
    for now, nxt in zip(rows, rows[1:], strict=False):
        if now.get("predicted_iou") and nxt.get("iou"):
            out.append(abs(float(now["predicted_iou"]) - float(nxt["iou"])))
    return out


def _first_roll_reaching(run: RunData, level: float) -> float:
    hit = np.flatnonzero(run.iou >= level)
    return float(run.iteration[hit[0]]) if hit.size else math.nan


def _cells(runs: Sequence[RunData]) -> list[tuple[str, str]]:
    return sorted({(r.condition.material, r.condition.target) for r in runs})


def _summary(runs: Sequence[RunData], heuristic: Sequence[RunData]) -> dict[str, Any]:
    final = mean_std(r.final_iou for r in runs)
    at100 = mean_std(value_at(r, 100.0, lambda x: x.iou) for r in runs)
    at200 = mean_std(value_at(r, 200.0, lambda x: x.iou) for r in runs)
    level = mean_std(r.final_iou for r in heuristic)[0] if heuristic else math.nan
    reach = [_first_roll_reaching(r, level) for r in runs]
    reached = [v for v in reach if math.isfinite(v)]
    base_rolls = mean_std(r.rolls for r in heuristic)[0] if heuristic else math.nan
    errors = [e for r in runs for e in prediction_errors(r)]
    return {
        "n": len(runs),
        "final": final,
        "at100": at100,
        "at200": at200,
        "rolls": mean_std(r.rolls for r in runs)[0],
        "reach_rolls": float(np.mean(reached)) if reached else math.nan,
        "reached": len(reached),
        "reach_share": (float(np.mean(reached)) / base_rolls) if reached else math.nan,
        "prediction_mae": float(np.mean(errors)) if errors else math.nan,
    }


def _pm(pair: tuple[float, float]) -> str:
    return f"{fmt(pair[0])} ± {fmt(pair[1])}"


def policy_section(
    runs: Sequence[RunData], out: Path, figures: list[Path]
) -> tuple[list[str], Any]:
    """The report's H section (markdown lines) and its JSON; empty without H runs."""
    h_runs = [r for r in runs if r.sweep == EXPERIMENT]
    if not h_runs:
        return [], None
    by_policy: dict[tuple[str, str, str], list[RunData]] = {}
    for r in h_runs:
        by_policy.setdefault((r.condition.material, r.condition.target, policy_of(r)), []).append(r)
    md = [
        "## Experiment H: look-ahead planning against the paper's heuristic",
        "",
        "IoU: the paper's pixel IoU (log.csv); rolls to reach: the first roll after "
        "which a look-ahead run's IoU is at least the heuristic's mean final IoU (mean "
        "over the runs that reach it; share: of the heuristic's mean rolls); prediction "
        "MAE: |predicted - next observed| metric IoU per roll (lookahead.csv).",
        "",
        "| material | target | policy | runs | final IoU | IoU at 100 s | IoU at 200 s "
        "| rolls | rolls to reach the heuristic | share | prediction MAE |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    data: list[dict[str, Any]] = []
    for material, target in _cells(h_runs):
        heuristic = by_policy.get((material, target, "heuristic"), [])
        names = sorted(
            {p for m, t, p in by_policy if (m, t) == (material, target)},
            key=lambda p: (POLICIES.index(p) if p in POLICIES else len(POLICIES), p),
        )
        for policy in names:
            s = _summary(by_policy[(material, target, policy)], heuristic)
            reach = (
                "– | –"
                if policy == "heuristic"
                else f"{fmt(s['reach_rolls'], 1)} ({s['reached']}/{s['n']}) "
                f"| {fmt(100 * s['reach_share'], 0)} %"
            )
            md.append(
                f"| {label('material', material)} | {label('target', target)} | {policy} "
                f"| {s['n']} | {_pm(s['final'])} | {_pm(s['at100'])} | {_pm(s['at200'])} "
                f"| {fmt(s['rolls'], 1)} | {reach} "
                f"| {fmt(s['prediction_mae'])} |"
            )
            data.append(
                {
                    "material": material,
                    "target": target,
                    "policy": policy,
                    **{
                        k: ([rounded(x) for x in v] if isinstance(v, tuple) else rounded(v))
                        for k, v in s.items()
                    },
                }
            )
    path = out / "H_iou_over_time.png"
    figures.append(_figure(h_runs, by_policy, path))
    md += ["", f"![H: IoU over time]({path.name})", ""]
    return md, data


def _figure(
    runs: Sequence[RunData], by_policy: dict[tuple[str, str, str], list[RunData]], path: Path
) -> Path:
    cells = _cells(runs)
    fig = Figure(figsize=(4.0 * len(cells), 3.4), layout="constrained")
    axes = fig.subplots(1, len(cells), sharey=True, squeeze=False)[0]
    for ax, (material, target) in zip(axes, cells, strict=True):
        for (m, t, policy), group in sorted(by_policy.items()):
            if (m, t) != (material, target):
                continue
            curves = np.array([[value_at(r, x, lambda q: q.iou) for x in _TIMES] for r in group])
            mean, std = np.nanmean(curves, axis=0), np.nanstd(curves, axis=0)
            color = _COLORS.get(policy, "tab:gray")
            ax.plot(_TIMES, mean, color=color, label=f"{policy} ({len(group)})")
            ax.fill_between(_TIMES, mean - std, mean + std, color=color, alpha=0.2, lw=0)
        ax.set_title(f"{label('material', material)}, {label('target', target)}")
        ax.set_xlabel("time (s)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="lower right")
    axes[0].set_ylabel("IoU")
    fig.savefig(path, dpi=110, bbox_inches="tight")
    return path
