"""The recording format: version, profile, topics and their encodings, and the JSON
form of the run's own data (shared by :mod:`~dough_framework.recording.writer` and
:mod:`~dough_framework.recording.reader`; see docs/RECORDINGS.md).

The MCAP header profile is :data:`PROFILE`, a ``dough_recording`` metadata record carries
the format version, and each topic of :class:`Topic` is one channel. Camera data uses
Foxglove's protobuf schemas; the run's own data (config, target, records) is JSON.
Message times are logical: nanoseconds of the actuator clock, never wall time, so the
same config and seed give a byte-identical file.
"""

from __future__ import annotations

import dataclasses
import json
import math
from typing import Any, get_args

import numpy as np

from dough_framework.types import ActionKind, IterationRecord, Plan, Stroke, Target

#: Version of the layout below; readers refuse files with a larger number.
FORMAT_VERSION = 1
#: MCAP header profile of every dough_framework recording.
PROFILE = "dough_framework"
#: Name of the MCAP metadata record holding ``format_version``.
METADATA_NAME = "dough_recording"


class Topic:
    """The channels of a recording (topic names are part of the format)."""

    RUN = "/dough/run"  # JSON: seed, resolved config, plugins (once, t = 0)
    TARGET = "/dough/target"  # JSON: the target of the run (once)
    FRAME = "/dough/frame"  # JSON: frame index, stamp, depth scale, extrinsic, tactile
    COLOR = "/camera/color"  # foxglove.RawImage rgb8
    DEPTH = "/camera/depth"  # foxglove.RawImage 16UC1
    CALIBRATION = "/camera/calibration"  # foxglove.CameraCalibration
    TF = "/tf"  # foxglove.FrameTransform: camera optical frame in the base frame
    POINTS = "/camera/points"  # foxglove.PointCloud: a sensor's own cloud (camera frame)
    OBSERVATION = "/dough/observation"  # JSON: fragments and outline of the dough
    CLOUD = "/dough/cloud"  # foxglove.PointCloud: filtered dough cloud (base frame)
    METRICS = "/dough/metrics"  # JSON: metrics of an iteration
    PLAN = "/dough/plan"  # JSON: the iteration record (S, E, stroke, stop reason)
    ROLL = "/dough/roll"  # JSON: what the actuator reported
    END = "/dough/end"  # JSON: why the run ended (absent when it was killed)


PROTOBUF_TOPICS: dict[str, str] = {
    Topic.COLOR: "foxglove.RawImage",
    Topic.DEPTH: "foxglove.RawImage",
    Topic.CALIBRATION: "foxglove.CameraCalibration",
    Topic.TF: "foxglove.FrameTransform",
    Topic.POINTS: "foxglove.PointCloud",
    Topic.CLOUD: "foxglove.PointCloud",
}
JSON_TOPICS: dict[str, str] = {
    Topic.RUN: "dough.Run",
    Topic.TARGET: "dough.Target",
    Topic.FRAME: "dough.Frame",
    Topic.OBSERVATION: "dough.Observation",
    Topic.METRICS: "dough.Metrics",
    Topic.PLAN: "dough.Plan",
    Topic.ROLL: "dough.Roll",
    Topic.END: "dough.End",
}


#: What ``read_recording(frames=..., observations=...)`` reads: records are always read.
RECORD_TOPICS = frozenset(
    {Topic.RUN, Topic.TARGET, Topic.METRICS, Topic.PLAN, Topic.ROLL, Topic.END}
)
FRAME_TOPICS = frozenset(
    {Topic.FRAME, Topic.COLOR, Topic.DEPTH, Topic.CALIBRATION, Topic.TF, Topic.POINTS}
)
OBSERVATION_TOPICS = frozenset({Topic.OBSERVATION, Topic.CLOUD})

ACTION_KINDS: tuple[str, ...] = get_args(ActionKind)


def to_ns(seconds: float) -> int:
    """Logical time in integer nanoseconds (MCAP log time)."""
    return max(0, round(seconds * 1e9))


def _plain(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, tuple):
        return list(value)
    raise TypeError(f"{type(value).__name__} is not JSON data")


def _finite(value: Any) -> Any:
    """``value`` with every NaN or infinity replaced by None."""
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple | np.ndarray):
        return [_finite(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def dumps(value: Any) -> bytes:
    """Canonical JSON bytes (sorted keys, numpy values as plain numbers, NaN and
    infinities as null: JSON has neither, and viewers refuse them)."""
    try:
        text = json.dumps(
            value, sort_keys=True, separators=(",", ":"), default=_plain, allow_nan=False
        )
    except ValueError:  # a non-finite float somewhere (rare): the slow path
        text = json.dumps(_finite(value), sort_keys=True, separators=(",", ":"), default=_plain)
    return text.encode()


# ------------------------------------------------------------------ JSON <-> types
def record_to_json(record: IterationRecord, frame_index: int | None) -> dict[str, Any]:
    """The ``/dough/plan`` message of a record (metrics and roll travel separately)."""
    plan = None
    if record.plan is not None:
        plan = {
            "start": record.plan.start,
            "end": record.plan.end,
            "stroke": dataclasses.asdict(record.plan.stroke),
            "predicted_iou": record.plan.predicted_iou,
            "estimates": record.plan.estimates,
        }
    return {
        "iteration": record.iteration,
        "frame_index": frame_index,
        "time_s": record.time_s,
        "height_at_s": record.height_at_s,
        "plan": plan,
        "stop_reason": record.stop_reason,
        "error": record.error,
    }


def _xyz(values: list[float]) -> tuple[float, float, float]:
    x, y, z = (float(v) for v in values)
    return (x, y, z)


def plan_from_json(data: dict[str, Any] | None) -> Plan | None:
    """The Plan of a ``/dough/plan`` message's ``plan`` field."""
    if data is None:
        return None
    s = data["stroke"]
    if s["kind"] not in ACTION_KINDS:
        raise ValueError(f"stroke kind {s['kind']!r} is not one of {', '.join(ACTION_KINDS)}")
    stroke = Stroke(
        kind=s["kind"],
        start=_xyz(s["start"]),
        end=_xyz(s["end"]),
        yaw=float(s["yaw"]),
        pin_along_motion=bool(s["pin_along_motion"]),
    )
    estimates = data.get("estimates") or {}  # both absent in older recordings
    return Plan(
        start=_xyz(data["start"]),
        end=_xyz(data["end"]),
        stroke=stroke,
        predicted_iou=none_or_float(data.get("predicted_iou")),
        estimates={str(k): math.nan if v is None else float(v) for k, v in estimates.items()},
    )


def none_or_float(value: Any) -> float | None:
    return None if value is None else float(value)


def target_to_json(target: Target) -> dict[str, Any]:
    """The ``/dough/target`` message (the pixel mask is not stored: it is re-derived)."""
    return {
        "name": target.name,
        "outline": target.outline,
        "center": target.center,
        "params": target.params,
    }


def target_from_json(data: dict[str, Any]) -> Target:
    """The Target of a ``/dough/target`` message."""
    return Target(
        name=str(data["name"]),
        outline=np.asarray(data["outline"], dtype=np.float64).reshape(-1, 2),
        center=np.asarray(data["center"], dtype=np.float64),
        params=dict(data["params"]),
    )
