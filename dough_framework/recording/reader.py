"""Reading a recording: :func:`read_recording` into a :class:`Recording` (format in
:mod:`~dough_framework.recording.format`; the tolerant scan of cut files in
:mod:`~dough_framework.recording.salvage`).

A recording is data, never code: the reader only parses JSON and protobuf and never
imports or executes anything named in the file.
"""

from __future__ import annotations

import dataclasses
import json
import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from foxglove_schemas_protobuf.RawImage_pb2 import RawImage
from mcap.records import Header, Metadata

from dough_framework.errors import RecordingError
from dough_framework.recording import foxglove as fx
from dough_framework.recording.format import (
    FORMAT_VERSION,
    FRAME_TOPICS,
    JSON_TOPICS,
    METADATA_NAME,
    OBSERVATION_TOPICS,
    PROFILE,
    PROTOBUF_TOPICS,
    RECORD_TOPICS,
    Topic,
    none_or_float,
    plan_from_json,
    target_from_json,
)
from dough_framework.recording.salvage import Msg, scan
from dough_framework.types import Frame, IterationRecord, Metrics, RollResult, Target


class RecordingWarning(UserWarning):
    """A recording was read with losses (truncated file, missing frame)."""


@dataclass
class RecordedObservation:
    """What perception saw in one recorded frame."""

    frame_index: int
    n_fragments: int
    fragment_areas_m2: list[float]
    outline: np.ndarray
    cloud: np.ndarray | None = None


@dataclass
class Recording:
    """The content of one recording file.

    ``frames`` holds every complete frame in order; ``records`` the iteration records
    (metrics, plan and roll joined); ``frame_of[i]`` the index of the frame iteration
    ``i`` was computed from; ``start_time_ns`` the offset of every message time (0:
    logical time). ``complete`` is False when the run never closed the file
    (killed) or the file was cut; ``warnings`` lists what was lost.
    """

    path: Path
    format_version: int
    seed: int
    config: dict[str, Any]
    plugins: list[dict[str, str]]
    start_time_ns: int = 0
    target: Target | None = None
    frames: list[Frame] = field(default_factory=list)
    sources: dict[int, str] = field(default_factory=dict)
    records: list[IterationRecord] = field(default_factory=list)
    frame_of: dict[int, int] = field(default_factory=dict)
    observations: dict[int, RecordedObservation] = field(default_factory=dict)
    stop_reason: str | None = None
    complete: bool = False
    warnings: list[str] = field(default_factory=list)

    def frame(self, index: int) -> Frame | None:
        """The recorded frame with ``index`` (None when it is missing)."""
        return next((f for f in self.frames if f.index == index), None)


@dataclass
class _Parts:
    """Messages of one recording before they are joined."""

    frame_meta: dict[int, dict[str, Any]] = field(default_factory=dict)
    frame_msgs: dict[int, dict[str, Any]] = field(default_factory=dict)  # index -> topic -> msg
    plans: list[dict[str, Any]] = field(default_factory=list)
    metrics: dict[int, dict[str, Any]] = field(default_factory=dict)
    rolls: dict[int, dict[str, Any]] = field(default_factory=dict)
    observations: dict[int, dict[str, Any]] = field(default_factory=dict)
    clouds: dict[int, Any] = field(default_factory=dict)
    last_frame: int | None = None  # camera messages belong to the frame message before them
    last_observation: int | None = None
    run: dict[str, Any] | None = None
    target: dict[str, Any] | None = None
    end: dict[str, Any] | None = None


def read_recording(
    path: str | Path, *, frames: bool = True, observations: bool = True
) -> Recording:
    """Read a recording (complete or cut) into a :class:`Recording`.

    ``frames=False`` leaves out the frames (no image is decompressed: the chunks that
    hold only frames are skipped), ``observations=False`` what perception saw; the run
    header, target, records and end are always read. Raises :class:`RecordingError`
    naming the file for anything that is not a readable dough_framework recording of a
    supported version; warns (RecordingWarning) for a cut file or a missing frame and
    keeps everything that is complete. Skipped chunks are not checked against their CRC.
    """
    path = Path(path)
    parts = _Parts()
    version: int | None = None
    topics = None
    if not (frames and observations):
        topics = RECORD_TOPICS | (FRAME_TOPICS if frames else frozenset())
        topics |= OBSERVATION_TOPICS if observations else frozenset()
    found = scan(path, topics, _payload)
    issues = found.issues
    for record in found.items:
        if isinstance(record, Header):
            if record.profile != PROFILE:
                raise RecordingError(
                    f"{path}: MCAP file of profile {record.profile!r}, not a dough_framework "
                    "recording"
                )
        elif isinstance(record, Metadata) and record.name == METADATA_NAME:
            version = _version(path, record.metadata.get("format_version", ""))
        elif isinstance(record, Msg):
            try:
                _collect(parts, record.topic, record.data)
            except (ValueError, KeyError, TypeError) as exc:
                raise RecordingError(
                    f"{path}: bad {record.topic} message at t={record.log_time} ns: {exc}"
                ) from None
    if version is None or parts.run is None:
        raise RecordingError(
            f"{path}: no dough_framework run header (format version and {Topic.RUN}); "
            "the file is foreign or was cut before its first iteration"
            + "".join(f"; {issue}" for issue in issues)
        )
    try:
        rec = Recording(
            path=path,
            format_version=version,
            seed=int(parts.run["seed"]),
            config=dict(parts.run["config"]),
            plugins=list(parts.run["plugins"]),
            start_time_ns=int(parts.run.get("start_time_ns", 0)),
            target=None if parts.target is None else target_from_json(parts.target),
            stop_reason=None if parts.end is None else str(parts.end["stop_reason"]),
            complete=found.finished and parts.end is not None,
        )
    except (KeyError, TypeError, ValueError) as exc:  # an edited header or end message
        raise RecordingError(
            f"{path}: bad {Topic.RUN} or {Topic.END} message ({type(exc).__name__}: {exc})"
        ) from None
    _join(rec, parts, issues)
    rec.warnings = issues
    for issue in issues:
        warnings.warn(RecordingWarning(f"{path}: {issue}"), stacklevel=2)
    return rec


def _version(path: Path, text: str) -> int:
    try:
        version = int(text)
    except ValueError:
        raise RecordingError(f"{path}: format version {text!r} is not a number") from None
    if version > FORMAT_VERSION:
        raise RecordingError(
            f"{path}: recording format version {version} is newer than this dough_framework "
            f"reads ({FORMAT_VERSION}); upgrade dough_framework"
        )
    if version < 1:
        raise RecordingError(f"{path}: recording format version {version} is invalid")
    return version


@dataclass(frozen=True)
class _Image:
    """A camera image decoded as soon as its chunk was split: the RawImage without
    its pixels, and the numpy image."""

    msg: RawImage
    image: np.ndarray


def _payload(topic: str, data: memoryview) -> Any:
    """What the reader keeps of a message's payload while it reads on: camera images
    decoded, anything else copied (small), so that no view holds on to a chunk and its
    memory serves the next one. An image that does not decode stays the view: it is
    decoded again where the reader takes it, and fails there as it would have."""
    if topic in (Topic.COLOR, Topic.DEPTH):
        try:
            msg, pixels = fx.split_raw_image(data)
            return _Image(msg, fx.image_from_message(msg, pixels))
        except Exception:  # raised again, in its place, by _collect or _frame
            return data
    return bytes(data)


def _image(entry: _Image | tuple[RawImage, memoryview]) -> np.ndarray:
    """The numpy image of a camera message as _collect keeps it."""
    return entry.image if isinstance(entry, _Image) else fx.image_from_message(*entry)


def _collect(parts: _Parts, topic: str, data: Any) -> None:
    if topic in JSON_TOPICS:
        value = json.loads(bytes(data))
        if not isinstance(value, dict):
            raise ValueError("JSON message is not an object")
        if topic == Topic.RUN:
            parts.run = value
        elif topic == Topic.TARGET:
            parts.target = value
        elif topic == Topic.FRAME:
            parts.last_frame = int(value["index"])
            parts.frame_meta[parts.last_frame] = value
            parts.frame_msgs[parts.last_frame] = {}
        elif topic == Topic.OBSERVATION:
            parts.last_observation = int(value["frame_index"])
            parts.observations[parts.last_observation] = value
        elif topic == Topic.METRICS:
            parts.metrics[int(value["iteration"])] = value
        elif topic == Topic.PLAN:
            parts.plans.append(value)
        elif topic == Topic.ROLL:
            parts.rolls[int(value["iteration"])] = value
        elif topic == Topic.END:
            parts.end = value
        return
    name = PROTOBUF_TOPICS.get(topic)
    if name is None:
        return  # a topic this version does not know: ignored
    if topic in (Topic.COLOR, Topic.DEPTH):
        msg: Any = data if isinstance(data, _Image) else fx.split_raw_image(data)
    else:
        msg = fx.SCHEMAS[name]()
        msg.ParseFromString(data)
    if topic == Topic.CLOUD:
        if parts.last_observation is None:
            raise ValueError("dough cloud before any observation")
        parts.clouds[parts.last_observation] = fx.points_from_message(msg)
    else:
        if parts.last_frame is None:
            raise ValueError("camera message before any frame message")
        parts.frame_msgs[parts.last_frame][topic] = msg


def _frame(meta: dict[str, Any], msgs: dict[str, Any]) -> tuple[Frame | None, str]:
    """The frame described by ``meta`` from its messages, or None and what is missing."""
    color = msgs.get(Topic.COLOR)
    if color is None:
        return None, "no colour image"
    depth = msgs.get(Topic.DEPTH)
    if meta["depth"] and depth is None:
        return None, "no depth image"
    calib = msgs.get(Topic.CALIBRATION)
    if meta["intrinsics"] and calib is None:
        return None, "no camera calibration"
    points = msgs.get(Topic.POINTS)
    if meta["points"] and points is None:
        return None, "no point cloud"
    c2b = meta["camera_to_base"]
    frame = Frame(
        index=int(meta["index"]),
        stamp=float(meta["stamp"]),
        color=_image(color),
        depth=None if depth is None else _image(depth),
        intrinsics=None
        if calib is None
        else fx.intrinsics_from_message(calib, float(meta["depth_scale"])),
        camera_to_base=None if c2b is None else np.asarray(c2b, dtype=np.float64).reshape(4, 4),
        points_camera=None if points is None else fx.points_from_message(points),
        tactile_n=none_or_float(meta["tactile_n"]),
        tactile_saturated=bool(meta.get("tactile_saturated", False)),  # older files lack it
    )
    if frame.color.ndim != 3:
        return None, "colour image is not 3-channel"
    return frame, ""


def _join(rec: Recording, parts: _Parts, issues: list[str]) -> None:
    for index in sorted(parts.frame_meta):
        meta = parts.frame_meta[index]
        try:
            frame, missing = _frame(meta, parts.frame_msgs[index])
        except (ValueError, KeyError, TypeError) as exc:
            raise RecordingError(f"{rec.path}: frame {index} is corrupt: {exc}") from None
        if frame is None:
            issues.append(f"frame {index} is missing ({missing}); skipped")
            continue
        rec.frames.append(frame)
        if meta.get("source"):
            rec.sources[index] = str(meta["source"])
    for fi, obs in parts.observations.items():
        cloud = parts.clouds.get(fi)
        rec.observations[fi] = RecordedObservation(
            frame_index=fi,
            n_fragments=int(obs["n_fragments"]),
            fragment_areas_m2=[float(a) for a in obs["fragment_areas_m2"]],
            outline=np.asarray(obs["outline"], dtype=np.float64).reshape(-1, 2),
            cloud=cloud,
        )
    for p in parts.plans:
        it = int(p["iteration"])
        m = parts.metrics.get(it)
        roll = parts.rolls.get(it)
        try:
            record = IterationRecord(
                iteration=it,
                time_s=float(p["time_s"]),
                metrics=None if m is None else _metrics(m),
                height_at_s=none_or_float(p["height_at_s"]),
                plan=plan_from_json(p["plan"]),
                roll=None if roll is None else RollResult(**roll["result"]),
                stop_reason=p["stop_reason"],
                error=p["error"],
            )
        except (ValueError, KeyError, TypeError) as exc:
            raise RecordingError(
                f"{rec.path}: record of iteration {it} is corrupt: {exc}"
            ) from None
        rec.records.append(record)
        if p["frame_index"] is not None:
            rec.frame_of[it] = int(p["frame_index"])
    _drop_unfinished(rec, issues)


def _drop_unfinished(rec: Recording, issues: list[str]) -> None:
    """In a cut file, frames after the last planned one (captured, never planned) and
    a last iteration that planned a roll that never reported back (killed during the
    roll) are not complete. (Imported frames, which have a source, are never planned.)"""
    if not rec.complete and not rec.sources:
        planned = max(rec.frame_of.values(), default=-1)
        for f in [f for f in rec.frames if f.index > planned]:
            rec.frames.remove(f)
            rec.observations.pop(f.index, None)
            rec.sources.pop(f.index, None)
            issues.append(f"frame {f.index} was captured but never planned; dropped")
    last = rec.records[-1] if rec.records else None
    if rec.complete or last is None or last.plan is None or last.roll is not None:
        return
    if last.stop_reason is not None or last.error is not None:
        return
    rec.records.pop()
    index = rec.frame_of.pop(last.iteration, None)
    rec.frames = [f for f in rec.frames if f.index != index]
    rec.observations.pop(index if index is not None else -1, None)
    rec.sources.pop(index if index is not None else -1, None)
    issues.append(f"iteration {last.iteration} was cut during its roll; dropped")


def _metrics(m: dict[str, Any]) -> Metrics:
    names = [f.name for f in dataclasses.fields(Metrics)]
    values = {n: m[n] for n in names}
    values["n_fragments"] = int(values["n_fragments"])
    for n in names:
        if n != "n_fragments":
            values[n] = math.nan if values[n] is None else float(values[n])
    return Metrics(**values)
