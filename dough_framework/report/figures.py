"""The report's figures (PNG): the paper's per-run curves over time, sim against real,
and F's synthetic DCD loss curve. Figures are drawn on Agg canvases (no display, no
global pyplot state)."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from dough_framework.experiments.definitions import Experiment, SyntheticResult, label
from dough_framework.report.runs import RunData
from dough_framework.types import FloatArray

_COLORS = ("tab:green", "tab:orange", "tab:purple", "tab:blue", "tab:red", "tab:brown")

#: Quantity name -> (y-axis label, series of a run).
QUANTITIES: dict[str, tuple[str, Callable[[RunData], FloatArray]]] = {
    "iou": ("IoU", lambda r: r.iou),
    "iou_increase": ("IoU increase over the initial IoU", lambda r: r.iou - r.initial_iou),
    "height": ("max dough height (mm)", lambda r: r.max_height_m * 1000.0),
    "chamfer": (
        "Chamfer distance (mm)",
        lambda r: (
            np.full(r.time_s.shape, math.nan) if r.chamfer_m is None else r.chamfer_m * 1000.0
        ),
    ),
}


def _save(fig: Figure, path: Path) -> Path:
    fig.savefig(path, dpi=110, bbox_inches="tight")
    return path


def _line_style(run: RunData) -> dict[str, object]:
    return {"linestyle": "-" if run.source == "sim" else "--", "linewidth": 1.2, "alpha": 0.85}


def experiment_figure(
    experiment: Experiment, runs: Sequence[RunData], quantity: str, path: Path
) -> Path:
    """One line per run over time; colour = the experiment's line factor, one panel per
    level of its panel factor; real runs dashed."""
    ylabel, series = QUANTITIES[quantity]
    panel_levels: Sequence[str | None] = (
        experiment.levels[experiment.panels] if experiment.panels else (None,)
    )
    line_levels = experiment.levels[experiment.lines]
    fig = Figure(figsize=(4.2 * len(panel_levels), 3.4), layout="constrained")
    axes = fig.subplots(1, len(panel_levels), sharey=True, squeeze=False)[0]
    for ax, panel in zip(axes, panel_levels, strict=True):
        shown: set[tuple[str, str]] = set()
        for run in runs:
            if (
                panel is not None
                and experiment.panels
                and run.condition.get(experiment.panels) != panel
            ):
                continue
            level = run.condition.get(experiment.lines)
            color = _COLORS[line_levels.index(level) % len(_COLORS)]
            key = (level, run.source)
            name = f"{label(experiment.lines, level)} ({run.source})"
            ax.plot(
                run.time_s,
                series(run),
                color=color,
                label=None if key in shown else name,
                **_line_style(run),
            )
            shown.add(key)
        title = label(experiment.panels, panel) if experiment.panels and panel else ""
        ax.set_title(title)
        ax.set_xlabel("time (s)")
        ax.grid(alpha=0.3)
        if shown:
            ax.legend(fontsize=7)
    axes[0].set_ylabel(ylabel)
    fig.suptitle(f"{experiment.name}: {experiment.title} ({experiment.setting()})", fontsize=9)
    return _save(fig, path)


def overview_figure(runs: Sequence[RunData], names: Sequence[str], path: Path) -> Path:
    """IoU and max height over time of every run, coloured by its condition name."""
    fig = Figure(figsize=(10, 3.6), layout="constrained")
    ax_iou, ax_h = fig.subplots(1, 2)
    distinct = list(dict.fromkeys(names))
    for run, name in zip(runs, names, strict=True):
        color = (
            _COLORS[distinct.index(name) % len(_COLORS)] if len(distinct) <= len(_COLORS) else None
        )
        style = _line_style(run)
        ax_iou.plot(run.time_s, run.iou, color=color, **style)
        ax_h.plot(run.time_s, run.max_height_m * 1000.0, color=color, **style)
    for ax, ylabel in ((ax_iou, "IoU"), (ax_h, "max dough height (mm)")):
        ax.set_xlabel("time (s)")
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
    if len(distinct) <= len(_COLORS):
        handles = [
            ax_iou.plot([], [], color=_COLORS[i], label=n)[0] for i, n in enumerate(distinct)
        ]
        ax_iou.legend(handles=handles, fontsize=7)
    fig.suptitle(f"{len(runs)} runs", fontsize=9)
    return _save(fig, path)


def sim_vs_real_figure(
    pairs: Sequence[tuple[str, Sequence[RunData], Sequence[RunData]]], path: Path
) -> Path:
    """IoU over time per condition: simulated runs (solid) beside real runs (dashed)."""
    cols = min(3, len(pairs))
    rows = math.ceil(len(pairs) / cols)
    fig = Figure(figsize=(4.2 * cols, 3.2 * rows), layout="constrained")
    axes = fig.subplots(rows, cols, sharey=True, squeeze=False).ravel()
    for ax, (title, sim, real) in zip(axes, pairs, strict=False):
        for runs, color, name in ((sim, "tab:blue", "sim"), (real, "tab:red", "real")):
            for i, run in enumerate(runs):
                ax.plot(
                    run.time_s, run.iou, color=color, label=None if i else name, **_line_style(run)
                )
        ax.set_title(title, fontsize=8)
        ax.set_xlabel("time (s)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    for ax in axes[len(pairs) :]:
        ax.set_visible(False)
    for ax in axes[::cols]:
        ax.set_ylabel("IoU")
    return _save(fig, path)


def synthetic_figure(result: SyntheticResult, path: Path) -> Path:
    """F's synthetic part: top views of the source and the deformed cloud over the target
    disc, and the DCD loss per gradient step."""
    fig = Figure(figsize=(12, 3.6), layout="constrained")
    ax_src, ax_def, ax_loss = fig.subplots(1, 3)
    p = result.params
    for ax, cloud, name in (
        (ax_src, result.source, "source"),
        (ax_def, result.deformed, f"after {p.steps} steps"),
    ):
        ax.scatter(result.target[:, 0] * 1000.0, result.target[:, 1] * 1000.0, s=1, color="0.85")
        ax.scatter(cloud[:, 0] * 1000.0, cloud[:, 1] * 1000.0, s=1, color="tab:green")
        ax.set_title(f"{name}: mean z {cloud[:, 2].mean() * 1000:.1f} mm", fontsize=9)
        ax.set_aspect("equal")
        ax.set_xlabel("x (mm)")
    ax_src.set_ylabel("y (mm)")
    ax_loss.plot(np.arange(len(result.loss)), result.loss, color="tab:green")
    ax_loss.set_xlabel("gradient step")
    ax_loss.set_ylabel("DCD loss")
    ax_loss.grid(alpha=0.3)
    fig.suptitle(
        f"F synthetic: cylinder {p.source_diameter_m * 1000:.0f} x "
        f"{p.source_height_m * 1000:.0f} mm -> T{p.target_inch:.1f} disc (grey, "
        f"{result.target[:, 2].mean() * 1000:.1f} mm) by descent on the DCD "
        f"(alpha {p.alpha:g}, lr {p.lr:g})",
        fontsize=9,
    )
    return _save(fig, path)
