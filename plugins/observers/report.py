"""Observer ``report`` (on by default): what a person looks at after a run.

In the run's output folder: ``<plot>``, IoU and max height over time (drawn with
OpenCV, :mod:`dough_framework.chart`), and ``<frames>/iter_NNN.jpg``, the annotated
"planned roll" frame of every iteration as the original application showed it (method,
iteration, time, IoU, heights, roll angle on the colour frame).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2

from dough_framework import hookimpl
from dough_framework.chart import BLUE, ORANGE, RED, Panel, Series, draw_chart
from dough_framework.context import RunContext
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
    metrics = [r.metrics for r in records if r.metrics is not None]
    t = [r.time_s for r in records if r.metrics is not None]
    iou = Panel(
        [
            Series([m.iou for m in metrics], "IoU", BLUE),
            Series([m.iou_px for m in metrics], "IoU (px)", ORANGE, dashed=True, marker_px=1.5),
        ],
        "IoU",
        ylim=(0.0, 1.0),
        legend=True,
    )
    height = Panel(
        [Series([m.max_height * 1e3 for m in metrics], "", RED)], "max dough height (mm)"
    )
    if not cv2.imwrite(str(path), draw_chart(t, [iou, height], title, "time (s)")):
        raise OSError(f"could not write the report plot {path}")


class Report:
    """Collects frames and observations of a run and draws them."""

    def __init__(self, params: ReportParams, ctx: RunContext) -> None:
        for value in (params.plot, params.frames):
            if "/" in value or value in (".", ".."):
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
