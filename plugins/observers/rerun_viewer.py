"""Observer ``rerun``: the run in the Rerun viewer, live (``spawn=true``) and/or as an
``.rrd`` file in the run folder (the default; tests and CI never spawn).

Entities: ``camera/color`` (the colour frame) with ``target``, ``dough`` and
``stroke`` drawn on it in pixels, ``camera/depth``; in 3-D (base frame, metres)
``world/cloud`` (filtered dough cloud), ``world/target``, ``world/dough``,
``world/stroke``, ``world/pin_path`` (every executed stroke so far) and
``world/camera`` (pose and pinhole when known); ``metrics/iou``, ``metrics/iou_px``
and ``metrics/max_height_mm`` as time series. Timelines are logical only:
``iteration`` and ``time`` (actuator clock); Rerun's wall-clock timelines are off.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass
from typing import Any

import numpy as np

from dough_framework import hookimpl
from dough_framework.context import RunContext, plain_name
from dough_framework.errors import ConfigError
from dough_framework.overlay import dough_contours, run_rig, to_px
from dough_framework.recording.format import dumps
from dough_framework.registry import Params, Register
from dough_framework.types import (
    FloatArray,
    Frame,
    IterationRecord,
    Metrics,
    Observation,
    RollResult,
    Target,
)


@dataclass
class RerunParams(Params):
    """``file``: ``.rrd`` name in the run folder ("" for none); ``spawn``: also open a
    live viewer (needs a display; never in tests)."""

    file: str = "run.rrd"
    spawn: bool = False


def _closed(points: FloatArray) -> FloatArray:
    return np.vstack([points, points[:1]]) if len(points) else points


class RerunViewer:
    """Logs one run to a Rerun recording stream."""

    def __init__(self, params: RerunParams, ctx: RunContext) -> None:
        import rerun as rr  # 0.6 s: imported when a viewer is used, not at load

        if params.file and not plain_name(params.file):
            raise ConfigError(f"rerun file {params.file!r} must be a plain name in the run folder")
        if not params.file and not params.spawn:
            raise ConfigError("observer rerun needs file=NAME.rrd or spawn=true")
        run_id = f"dough-{ctx.seed}-{zlib.crc32(dumps(ctx.config)):08x}"
        self.rec = rr.RecordingStream("dough_framework", recording_id=run_id, send_properties=False)
        self.rec.set_log_time_enabled(False)
        self.rec.set_log_tick_enabled(False)
        sinks: list[Any] = []
        if params.file:
            self.path = ctx.output_dir / params.file
            sinks.append(rr.FileSink(str(self.path)))
        if params.spawn:
            self.rec.spawn(connect=False)
            sinks.append(rr.GrpcSink())
        self.rec.set_sinks(*sinks)
        self.rig = run_rig(ctx)
        self._frame: Frame | None = None
        self._iteration = 0
        self._pin_path: list[FloatArray] = []

    def _time(self, seconds: float) -> None:
        self.rec.set_time("iteration", sequence=self._iteration)
        self.rec.set_time("time", duration=seconds)

    def _px(self, xy: FloatArray) -> FloatArray:
        assert self._frame is not None
        return to_px(self.rig, xy, self._frame)

    @hookimpl
    def dough_after_capture(self, frame: Frame, ctx: RunContext) -> None:
        import rerun as rr

        self._frame = frame
        self._time(frame.stamp)
        self.rec.log("camera/color", rr.Image(frame.color, color_model="BGR"))
        if frame.depth is not None:
            scale = frame.intrinsics.depth_scale if frame.intrinsics else 0.001
            self.rec.log("camera/depth", rr.DepthImage(frame.depth, meter=1.0 / scale))
        if frame.camera_to_base is not None:
            m = frame.camera_to_base
            self.rec.log("world/camera", rr.Transform3D(translation=m[:3, 3], mat3x3=m[:3, :3]))
            if frame.intrinsics is not None:
                k = frame.intrinsics
                self.rec.log(
                    "world/camera",
                    rr.Pinhole(
                        image_from_camera=k.as_matrix(),
                        resolution=[k.width, k.height],
                        image_plane_distance=0.05,
                    ),
                )

    @hookimpl
    def dough_run_start(self, ctx: RunContext, target: Target) -> None:
        import rerun as rr

        outline = _closed(target.outline)
        z = np.zeros((len(outline), 1))
        self.rec.log("world/target", rr.LineStrips3D([np.hstack([outline, z])]), static=True)
        if self._frame is not None:
            self.rec.log("camera/color/target", rr.LineStrips2D([self._px(outline)]), static=True)

    @hookimpl
    def dough_after_evaluate(
        self, observation: Observation, metrics: Metrics, target: Target, ctx: RunContext
    ) -> None:
        import rerun as rr

        cloud = observation.cloud
        if len(cloud):
            self.rec.log("world/cloud", rr.Points3D(cloud, radii=0.001))
        outline = _closed(observation.outline)
        if len(outline):
            z = np.zeros((len(outline), 1))
            self.rec.log("world/dough", rr.LineStrips3D([np.hstack([outline, z])]))
        self.rec.log("camera/color/dough", rr.LineStrips2D(dough_contours(observation)))
        self.rec.log("metrics/iou", rr.Scalars(metrics.iou))
        self.rec.log("metrics/iou_px", rr.Scalars(metrics.iou_px))
        self.rec.log("metrics/max_height_mm", rr.Scalars(metrics.max_height * 1e3))

    @hookimpl
    def dough_iteration_end(self, record: IterationRecord, ctx: RunContext) -> None:
        import rerun as rr

        self._time(record.time_s)
        if record.plan is None:
            self.rec.log("world/stroke", rr.Clear(recursive=False))
            self.rec.log("camera/color/stroke", rr.Clear(recursive=False))
        else:
            s = np.asarray(record.plan.stroke.start)
            e = np.asarray(record.plan.stroke.end)
            self.rec.log("world/stroke", rr.Arrows3D(origins=[s], vectors=[e - s]))
            if self._frame is not None:
                a, b = self._px(np.array([s[:2], e[:2]]))
                self.rec.log("camera/color/stroke", rr.Arrows2D(origins=[a], vectors=[b - a]))
        self._iteration += 1

    @hookimpl
    def dough_after_roll(
        self, record: IterationRecord, result: RollResult, ctx: RunContext
    ) -> None:
        import rerun as rr

        if record.plan is None or not result.ok:
            return
        stroke = record.plan.stroke
        z = result.pin_bottom_z if result.pin_bottom_z is not None else stroke.start[2]
        self._pin_path.append(np.array([[*stroke.start[:2], z], [*stroke.end[:2], z]]))
        self.rec.log("world/pin_path", rr.LineStrips3D(self._pin_path))

    @hookimpl
    def dough_run_end(
        self, ctx: RunContext, records: list[IterationRecord], stop_reason: str
    ) -> None:
        self.rec.flush()
        self.rec.disconnect()


def make_rerun(params: RerunParams, ctx: RunContext) -> RerunViewer:
    """The run in Rerun: an .rrd file in the run folder and/or a live viewer."""
    return RerunViewer(params, ctx)


@hookimpl
def dough_register_observers(register: Register) -> None:
    register("rerun", make_rerun, config=RerunParams)
