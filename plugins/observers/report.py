"""Observer ``report`` (on by default): what a person looks at after a run.

In the run's output folder: ``<plot>``, IoU and max height over time (matplotlib's
Agg canvas), and ``<frames>/iter_NNN.jpg``, the annotated "planned roll" frame of every
iteration as the original application showed it (method, iteration, time, IoU,
heights, roll angle on the colour frame).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2

from dough_framework import hookimpl
from dough_framework.context import RunContext, plain_name
from dough_framework.errors import ConfigError
from dough_framework.overlay import annotate_plan, method_name, run_rig
from dough_framework.registry import Params, Register
from dough_framework.types import Frame, IterationRecord, Metrics, Observation, Target

#: Annotated frames are JPEG (about 0.5 ms to encode at 640 x 480; PNG takes about 10 ms).
JPEG_QUALITY = 90


@dataclass
class ReportParams(Params):
    """``plot``: PNG of IoU and max height over time ("" for none); ``frames``: folder
    of the annotated planned-roll frames ("" for none)."""

    plot: str = "report.png"
    frames: str = "planned"


def plot_run(records: list[IterationRecord], title: str, path: Path) -> None:
    """IoU (loop and pixel) and max height (mm) of every iteration over time."""
    from matplotlib.figure import Figure  # 0.5 s to import: when a plot is drawn, not at load

    rows = [r for r in records if r.metrics is not None]
    t = [r.time_s for r in rows]
    fig = Figure(figsize=(7, 6), dpi=100)  # no pyplot: no global backend or state
    ax_iou, ax_h = fig.subplots(2, 1, sharex=True)
    ax_iou.plot(t, [r.metrics.iou for r in rows if r.metrics], "o-", ms=3, label="IoU")
    ax_iou.plot(t, [r.metrics.iou_px for r in rows if r.metrics], ".--", ms=3, label="IoU (px)")
    ax_iou.set_ylabel("IoU")
    ax_iou.set_ylim(0.0, 1.0)
    ax_iou.legend(loc="lower right")
    ax_iou.grid(alpha=0.3)
    ax_iou.set_title(title)
    ax_h.plot(t, [r.metrics.max_height * 1e3 for r in rows if r.metrics], "o-", ms=3, color="C3")
    ax_h.set_ylabel("max dough height (mm)")
    ax_h.set_xlabel("time (s)")
    ax_h.grid(alpha=0.3)
    # What tight_layout gives for these labels (ticks of at most four characters), fixed:
    # measuring the text for it took a third of the drawing.
    fig.subplots_adjust(left=0.095, right=0.98, bottom=0.1, top=0.94, hspace=0.1)
    fig.savefig(path, metadata={"Software": None})


class Report:
    """Collects frames and observations of a run and draws them."""

    def __init__(self, params: ReportParams, ctx: RunContext) -> None:
        for value in (params.plot, params.frames):
            if value and not plain_name(value):
                raise ConfigError(f"report file {value!r} must be a plain name in the run folder")
        self.params = params
        self.rig = run_rig(ctx)
        self.method = method_name(ctx.config)
        self.frames_dir = ctx.output_dir / params.frames if params.frames else None
        self._frame: Frame | None = None
        self._observation: Observation | None = None
        self._target: Target | None = None

    @hookimpl
    def dough_after_capture(self, frame: Frame, ctx: RunContext) -> None:
        self._frame = frame
        self._observation = None

    @hookimpl
    def dough_run_start(self, ctx: RunContext, target: Target) -> None:
        self._target = target

    @hookimpl
    def dough_after_evaluate(
        self, observation: Observation, metrics: Metrics, target: Target, ctx: RunContext
    ) -> None:
        self._observation = observation

    @hookimpl
    def dough_iteration_end(self, record: IterationRecord, ctx: RunContext) -> None:
        if self.frames_dir is None or self._frame is None:
            return
        img = annotate_plan(
            self._frame, self._observation, self._target, record, self.rig, self.method
        )
        self.frames_dir.mkdir(exist_ok=True)
        path = self.frames_dir / f"iter_{record.iteration:03d}.jpg"
        cv2.imwrite(str(path), img, [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])

    @hookimpl
    def dough_run_end(
        self, ctx: RunContext, records: list[IterationRecord], stop_reason: str
    ) -> None:
        if self.params.plot:
            material = ctx.section("material").get("name", "")
            title = f"{self.method}  ({material}; {stop_reason})"
            plot_run(records, title, ctx.output_dir / self.params.plot)


def make_report(params: ReportParams, ctx: RunContext) -> Report:
    """IoU / max-height plot and the annotated planned-roll frames of a run."""
    return Report(params, ctx)


@hookimpl
def dough_register_observers(register: Register) -> None:
    register("report", make_report, config=ReportParams)
