"""Drawing what the loop saw and planned on the colour frame (report, viewer).

Base-frame geometry (target outline, S, E) is projected into the image with the run's
rig calibration, so overlays are right for simulated, replayed and real frames alike.
"""

from __future__ import annotations

import math
from typing import Any

import cv2
import numpy as np

from dough_framework.context import RunContext
from dough_framework.perception.rig import Rig
from dough_framework.types import (
    FloatArray,
    Frame,
    IterationRecord,
    Observation,
    Target,
    UInt8Array,
)

TARGET_BGR = (200, 80, 0)
DOUGH_BGR = (0, 170, 0)
STROKE_BGR = (0, 0, 230)
TEXT_BGR = (255, 255, 255)


def run_rig(ctx: RunContext) -> Rig:
    """The run's rig calibration, built from its ``rig`` config section."""
    section = ctx.section("rig")
    rig: Rig = ctx.create("rigs", section)
    return rig


def method_name(config: dict[str, Any]) -> str:
    """``start / end / shrink`` plugin names of a run config."""
    names = []
    for key in ("start_point", "end_point", "shrink"):
        section = config.get(key)
        names.append(str(section.get("name", "?")) if isinstance(section, dict) else "?")
    return " / ".join(names)


def to_px(rig: Rig, xy: FloatArray, frame: Frame) -> FloatArray:
    """Pixels (u, v) of base-frame plate points ``(N, 2)``."""
    return np.asarray(rig.plate_to_pixel(np.asarray(xy, dtype=np.float64).reshape(-1, 2), frame))


def dough_contours(observation: Observation) -> list[np.ndarray]:
    """Outer contours (pixel polylines) of every dough fragment."""
    mask = (observation.labels > 0).astype(np.uint8)
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    return [c.reshape(-1, 2) for c in contours]


def annotate_plan(
    frame: Frame,
    observation: Observation | None,
    target: Target | None,
    record: IterationRecord,
    rig: Rig,
    method: str,
) -> UInt8Array:
    """The "planned roll" view: colour frame with the target, the dough contours and
    the planned stroke S -> E, and the method, iteration, time, IoU, heights and roll
    angle written on it."""
    img = np.ascontiguousarray(frame.color.copy())
    if target is not None:
        px = np.round(to_px(rig, target.outline, frame)).astype(np.int32)
        cv2.polylines(img, [px], True, TARGET_BGR, 1, cv2.LINE_8)
    if observation is not None:
        cv2.polylines(img, dough_contours(observation), True, DOUGH_BGR, 1, cv2.LINE_8)
    lines = [f"{method}", f"iteration {record.iteration}   t = {record.time_s:.1f} s"]
    m = record.metrics
    if m is not None:
        lines.append(f"IoU {m.iou:.3f} (px {m.iou_px:.3f})   max h {m.max_height * 1e3:.1f} mm")
    if record.plan is not None:
        s, e = to_px(rig, np.array([record.plan.start[:2], record.plan.end[:2]]), frame)
        a, b = tuple(int(round(v)) for v in s), tuple(int(round(v)) for v in e)
        cv2.arrowedLine(img, a, b, STROKE_BGR, 2, cv2.LINE_AA, tipLength=0.15)
        cv2.circle(img, a, 3, STROKE_BGR, -1, cv2.LINE_AA)
        angle = math.degrees(record.plan.stroke.yaw)
        lines.append(
            f"{record.plan.stroke.kind}: h@S {record.plan.start[2] * 1e3:.1f} mm   "
            f"angle {angle:.0f} deg"
        )
    if record.stop_reason:
        lines.append(f"stop: {record.stop_reason}")
    scale = max(0.35, img.shape[1] / 1600)
    step = int(round(30 * scale)) + 3
    banner = img[: step * len(lines) + step // 2]
    banner[:] = (banner * 0.35).astype(np.uint8)  # darken the top for legible text
    for i, text in enumerate(lines):
        org = (5, step * (i + 1))
        cv2.putText(img, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, TEXT_BGR, 1, cv2.LINE_AA)
    return img
