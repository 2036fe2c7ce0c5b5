"""Recordings: one MCAP file per run, everything the run saw and did.

Layout (format version :data:`FORMAT_VERSION`; see docs/RECORDINGS.md): the MCAP header
profile is :data:`PROFILE`, a ``dough_recording`` metadata record carries the format
version, and each topic of :class:`Topic` is one channel. Camera data uses Foxglove's
protobuf schemas; the run's own data (config, target, records) is JSON. Message times
are logical: nanoseconds of the actuator clock, never wall time, so the same config and
seed give a byte-identical file.

Each iteration is written as MCAP chunks (the frame; observation and records; the
roll), each flushed when it ends, so a killed run leaves a file whose completed
iterations read back (:func:`read_recording` warns and keeps them; an iteration cut
before its plan or during its roll is dropped), and a reader that wants only the
records skips the frame chunks without decompressing them. A recording is
data, never code: the reader only parses JSON and protobuf and never imports or
executes anything named in the file.
"""

from __future__ import annotations

import dataclasses
import io
import json
import math
import os
import struct
import warnings
import zlib
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any, get_args

import lz4.frame
import numpy as np
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.exceptions import EndOfFile, InvalidMagic, RecordLengthLimitExceeded
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, Footer, Header, Message, MessageIndex, Metadata
from mcap.stream_reader import StreamReader

from dough_framework.errors import ConfigError, RecordingError
from dough_framework.recording import foxglove as fx
from dough_framework.recording.chunks import COMPRESSIONS, ChunkWriter
from dough_framework.types import (
    ActionKind,
    Frame,
    IterationRecord,
    Metrics,
    Observation,
    Plan,
    RollResult,
    Stroke,
    Target,
)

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


_PROTOBUF_TOPICS: dict[str, str] = {
    Topic.COLOR: "foxglove.RawImage",
    Topic.DEPTH: "foxglove.RawImage",
    Topic.CALIBRATION: "foxglove.CameraCalibration",
    Topic.TF: "foxglove.FrameTransform",
    Topic.POINTS: "foxglove.PointCloud",
    Topic.CLOUD: "foxglove.PointCloud",
}
_JSON_TOPICS: dict[str, str] = {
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


class RecordingWarning(UserWarning):
    """A recording was read with losses (truncated file, missing frame)."""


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


def dumps(value: Any) -> bytes:
    """Canonical JSON bytes (sorted keys, numpy values as plain numbers)."""
    return json.dumps(value, sort_keys=True, separators=(",", ":"), default=_plain).encode()


# ------------------------------------------------------------------ JSON <-> types
def record_to_json(record: IterationRecord, frame_index: int | None) -> dict[str, Any]:
    """The ``/dough/plan`` message of a record (metrics and roll travel separately)."""
    plan = None
    if record.plan is not None:
        plan = {
            "start": record.plan.start,
            "end": record.plan.end,
            "stroke": dataclasses.asdict(record.plan.stroke),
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
    return Plan(start=_xyz(data["start"]), end=_xyz(data["end"]), stroke=stroke)


def _none_or_float(value: Any) -> float | None:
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


def plugin_list(pm: Any) -> list[dict[str, str]]:
    """Name, kind, provider, distribution and version of every registered plugin."""
    return [
        {
            "kind": e.kind,
            "name": e.name,
            "provider": e.provider,
            "distribution": e.distribution,
            "version": e.version,
        }
        for kind in sorted(pm.registries)
        for e in pm.registries[kind].entries()
    ]


# ------------------------------------------------------------------ writer
#: zstd level of the chunks: the noisy colour frame costs ~3.5 ms at level 1 and ~5 ms
#: at the default 3 for 5 % fewer bytes; depth and JSON compress well at any level.
ZSTD_LEVEL = 1


class RecordingWriter:
    """Writes one recording; call :meth:`end_chunk` after each frame, after each plan
    and after each roll (frames and records in separate chunks, so a reader can skip
    the frames) and :meth:`close` at the end (a file that is never closed still reads
    back).

    ``fsync`` also forces each iteration to disk (survives power loss, not only a
    killed process). ``compression`` is ``"zstd"``, ``"lz4"`` or ``"none"``.
    """

    def __init__(self, path: Path, compression: str = "zstd", fsync: bool = False) -> None:
        if compression not in COMPRESSIONS:
            raise ConfigError(f"compression {compression!r} unknown; use zstd, lz4 or none")
        self.path = path
        self._fsync = fsync
        self._stream: IO[bytes] = open(path, "wb")  # noqa: SIM115 (closed in close())
        self._mcap = ChunkWriter(self._stream, compression, ZSTD_LEVEL)
        self._mcap.start(profile=PROFILE, library=f"dough_framework recording v{FORMAT_VERSION}")
        self._mcap.add_metadata(METADATA_NAME, {"format_version": str(FORMAT_VERSION)})
        self._channels: dict[str, int] = {}
        self._sequence: dict[str, int] = {}
        schema_ids: dict[str, int] = {}
        for name, cls in fx.SCHEMAS.items():
            schema_ids[name] = self._mcap.add_schema(name, "protobuf", fx.file_descriptor_set(cls))
        for topic, name in _PROTOBUF_TOPICS.items():
            self._channels[topic] = self._mcap.add_channel(topic, "protobuf", schema_ids[name])
        for topic, name in _JSON_TOPICS.items():
            schema = dumps({"title": name, "type": "object"})
            sid = self._mcap.add_schema(name, "jsonschema", schema)
            self._channels[topic] = self._mcap.add_channel(topic, "json", sid)
        self._last_ns = 0
        self._tf: tuple[bytes, Any] | None = None  # extrinsic -> its message (mostly fixed)
        self.closed = False

    def _write(self, topic: str, data: bytes | list[bytes | memoryview], time_ns: int) -> None:
        seq = self._sequence.get(topic, 0)
        self._sequence[topic] = seq + 1
        self._last_ns = max(self._last_ns, time_ns)
        self._mcap.add_message(self._channels[topic], time_ns, data, time_ns, seq)

    def write_json(self, topic: str, value: dict[str, Any], time_s: float) -> None:
        """One JSON message on ``topic`` at logical time ``time_s``."""
        self._write(topic, dumps(value), to_ns(time_s))

    def write_run(self, seed: int, config: dict[str, Any], plugins: list[dict[str, str]]) -> None:
        """The run header: seed, resolved config, plugins with versions."""
        self.write_json(
            Topic.RUN,
            {"format_version": FORMAT_VERSION, "seed": seed, "config": config, "plugins": plugins},
            0.0,
        )
        self.end_chunk()  # a chunk of its own: a records-only reader skips every frame

    def write_target(self, target: Target, time_s: float) -> None:
        self.write_json(Topic.TARGET, target_to_json(target), time_s)

    def write_frame(self, frame: Frame, source: str = "") -> None:
        """Every part of a frame: colour, depth, intrinsics, extrinsic, cloud, tactile."""
        ns = to_ns(frame.stamp)
        meta: dict[str, Any] = {
            "index": frame.index,
            "stamp": frame.stamp,
            "depth": frame.depth is not None,
            "points": frame.points_camera is not None,
            "intrinsics": frame.intrinsics is not None,
            "depth_scale": None if frame.intrinsics is None else frame.intrinsics.depth_scale,
            "camera_to_base": frame.camera_to_base,
            "tactile_n": frame.tactile_n,
            "source": source,
        }
        self.write_json(Topic.FRAME, meta, frame.stamp)
        self._write(Topic.COLOR, fx.serialized_image(*fx.color_image(frame.color, ns)), ns)
        if frame.depth is not None:
            self._write(Topic.DEPTH, fx.serialized_image(*fx.depth_image(frame.depth, ns)), ns)
        if frame.intrinsics is not None:
            msg = fx.calibration_message(frame.intrinsics, ns)
            self._write(Topic.CALIBRATION, msg.SerializeToString(), ns)
        if frame.camera_to_base is not None:
            key = np.ascontiguousarray(frame.camera_to_base, dtype=np.float64).tobytes()
            if self._tf is None or self._tf[0] != key:
                self._tf = (key, fx.transform_message(frame.camera_to_base, ns))
            msg_tf = self._tf[1]
            msg_tf.timestamp.FromNanoseconds(ns)
            self._write(Topic.TF, msg_tf.SerializeToString(), ns)
        if frame.points_camera is not None:
            cloud = fx.cloud_message(frame.points_camera, ns, fx.CAMERA_FRAME, np.float64)
            self._write(Topic.POINTS, cloud.SerializeToString(), ns)

    def write_observation(self, obs: Observation) -> None:
        """What perception saw: fragments and outline (JSON), the filtered cloud."""
        ns = to_ns(obs.stamp)
        self.write_json(
            Topic.OBSERVATION,
            {
                "frame_index": obs.frame_index,
                "n_fragments": obs.n_fragments,
                "fragment_areas_m2": obs.fragment_areas_m2,
                "outline": obs.outline,
            },
            obs.stamp,
        )
        cloud = fx.cloud_message(obs.cloud, ns, fx.BASE_FRAME, np.float32)
        self._write(Topic.CLOUD, cloud.SerializeToString(), ns)

    def write_record(self, record: IterationRecord, frame_index: int | None) -> None:
        """An iteration's metrics and plan (``/dough/metrics``, ``/dough/plan``)."""
        if record.metrics is not None:
            metrics = {"iteration": record.iteration, "time_s": record.time_s}
            metrics.update(dataclasses.asdict(record.metrics))
            self.write_json(Topic.METRICS, metrics, record.time_s)
        self.write_json(Topic.PLAN, record_to_json(record, frame_index), record.time_s)

    def write_roll(self, record: IterationRecord, result: RollResult) -> None:
        """The actuator's report on the iteration's stroke, at the time it ended."""
        self.write_json(
            Topic.ROLL,
            {"iteration": record.iteration, "result": dataclasses.asdict(result)},
            record.time_s + result.duration_s,
        )

    def end_chunk(self) -> None:
        """Close the current chunk (compressed) and push it to the file: everything
        written so far reads back even if the process dies now."""
        self._mcap.end_chunk()
        self._stream.flush()
        if self._fsync:
            os.fsync(self._stream.fileno())

    def close(self, stop_reason: str, iterations: int) -> None:
        """Write the end message and the MCAP summary; the file is complete."""
        if self.closed:
            return
        end = {"stop_reason": stop_reason, "iterations": iterations}
        self._write(Topic.END, dumps(end), self._last_ns)
        self._mcap.finish()
        self._stream.close()
        self.closed = True


# ------------------------------------------------------------------ reader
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
    ``i`` was computed from. ``complete`` is False when the run never closed the file
    (killed) or the file was cut; ``warnings`` lists what was lost.
    """

    path: Path
    format_version: int
    seed: int
    config: dict[str, Any]
    plugins: list[dict[str, str]]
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


@dataclass(frozen=True)
class _Msg:
    """One message: its topic, log time and payload (a view into the chunk)."""

    topic: str
    log_time: int
    data: memoryview


class _ChunkReader:
    """Decompresses and checks chunks and splits them into messages without copying."""

    def __init__(self, channels: dict[int, Channel]) -> None:
        self.channels = channels
        self._zstd = zstandard.ZstdDecompressor()

    def data(self, chunk: Chunk) -> bytes:
        if chunk.compression == "zstd":
            data = self._zstd.decompress(chunk.data, max_output_size=chunk.uncompressed_size)
        elif chunk.compression == "lz4":
            data = lz4.frame.decompress(chunk.data)
        elif chunk.compression == "":
            data = chunk.data
        else:
            raise ValueError(f"chunk compression {chunk.compression!r} is unknown")
        if len(data) != chunk.uncompressed_size:
            raise ValueError(f"chunk of {len(data)} bytes, {chunk.uncompressed_size} declared")
        if chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc:
            raise ValueError("chunk CRC mismatch")
        return data

    def messages(self, chunk: Chunk, topics: frozenset[str] | None) -> list[_Msg | Channel]:
        """The channels and messages of ``chunk`` (only those on ``topics`` if given)."""
        data = self.data(chunk)
        view = memoryview(data)
        out: list[_Msg | Channel] = []
        pos = 0
        while pos < len(data):
            opcode, length = _RECORD.unpack_from(data, pos)
            body, pos = pos + _RECORD.size, pos + _RECORD.size + length
            if pos > len(data):
                raise ValueError("a record runs past the end of its chunk")
            if opcode == Opcode.CHANNEL:
                channel = Channel.read(ReadDataStream(io.BytesIO(data[body:pos])))
                self.channels[channel.id] = channel
                out.append(channel)
            elif opcode == Opcode.MESSAGE:
                channel_id, _, log_time, _ = _MESSAGE_HEAD.unpack_from(data, body)
                known = self.channels.get(channel_id)
                if known is None:
                    raise RecordingError(f"message on undeclared channel {channel_id}")
                if topics is None or known.topic in topics:
                    out.append(_Msg(known.topic, log_time, view[body + _MESSAGE_HEAD.size : pos]))
        return out

    def needed(self, channel_ids: set[int], topics: frozenset[str] | None) -> bool:
        """Whether a chunk whose message indexes name ``channel_ids`` holds any of
        ``topics`` (True when unsure: no index seen, or a channel not yet declared)."""
        if topics is None or not channel_ids:
            return True
        return any(i not in self.channels or self.channels[i].topic in topics for i in channel_ids)


_RECORD = struct.Struct("<BQ")
_MESSAGE_HEAD = struct.Struct("<HIQQ")


def _messages(path: Path, issues: list[str], topics: frozenset[str] | None) -> Iterator[Any]:
    """The header, metadata, channels, footer and messages (:class:`_Msg`, only those on
    ``topics`` if given) of ``path`` in file order. A chunk is decompressed only when its
    message indexes (written after it) name a wanted channel, or are missing. A cut file
    ends the iteration after its last complete chunk with a note in ``issues``."""
    try:
        stream = open(path, "rb")  # noqa: SIM115 (closed below)
    except OSError as exc:
        raise RecordingError(f"{path}: cannot open recording: {exc.strerror}") from None
    with stream:
        size = os.fstat(stream.fileno()).st_size
        # chunks are checked against their CRC when decompressed (the stream-wide CRC
        # is not written, so the reader's own validation would only cost time)
        records = StreamReader(stream, emit_chunks=True, record_size_limit=size).records
        chunks = _ChunkReader({})
        pending: Chunk | None = None
        indexed: set[int] = set()
        while True:
            try:
                record = next(records, None)
                if isinstance(record, MessageIndex):
                    indexed.add(record.channel_id)
                    continue
                inner = (
                    chunks.messages(pending, topics)
                    if pending is not None and chunks.needed(indexed, topics)
                    else []
                )
            except InvalidMagic:
                raise RecordingError(
                    f"{path}: not an MCAP file (bad magic bytes); give a .mcap recording"
                ) from None
            except (EndOfFile, struct.error, RecordLengthLimitExceeded):
                # a record running past the end of the file: the writer was stopped
                if stream.tell() <= 8:
                    raise RecordingError(f"{path}: empty or not an MCAP file") from None
                issues.append(
                    f"file is truncated after byte {stream.tell()} (the run did not finish); "
                    "every complete iteration before it is kept"
                )
                record, inner = None, []
                if pending is not None and chunks.needed(indexed, topics):
                    inner = _last_chunk(path, chunks, pending, topics)
            except RecordingError as exc:
                raise RecordingError(f"{path}: {exc}") from None
            except Exception as exc:  # anything the MCAP parser raises on bad bytes
                raise RecordingError(
                    f"{path}: corrupt recording near byte {stream.tell()}: "
                    f"{type(exc).__name__}: {exc}"
                ) from None
            yield from inner
            pending = None
            if record is None:
                return
            if isinstance(record, Chunk):
                pending, indexed = record, set()
            elif isinstance(record, Message):  # a message outside chunks
                channel = chunks.channels.get(record.channel_id)
                if channel is None:
                    raise RecordingError(
                        f"{path}: message on undeclared channel {record.channel_id}"
                    )
                if topics is None or channel.topic in topics:
                    yield _Msg(channel.topic, record.log_time, memoryview(record.data))
            else:
                if isinstance(record, Channel):
                    chunks.channels[record.id] = record
                yield record


def _last_chunk(
    path: Path, chunks: _ChunkReader, chunk: Chunk, topics: frozenset[str] | None
) -> list[_Msg | Channel]:
    """The messages of the complete chunk before the cut of a truncated file."""
    try:
        return chunks.messages(chunk, topics)
    except Exception as exc:
        raise RecordingError(f"{path}: corrupt recording: {type(exc).__name__}: {exc}") from None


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
    issues: list[str] = []
    parts = _Parts()
    version: int | None = None
    saw_footer = False
    topics = None
    if not (frames and observations):
        topics = RECORD_TOPICS | (FRAME_TOPICS if frames else frozenset())
        topics |= OBSERVATION_TOPICS if observations else frozenset()
    for record in _messages(path, issues, topics):
        if isinstance(record, Header):
            if record.profile != PROFILE:
                raise RecordingError(
                    f"{path}: MCAP file of profile {record.profile!r}, not a dough_framework "
                    "recording"
                )
        elif isinstance(record, Metadata) and record.name == METADATA_NAME:
            version = _version(path, record.metadata.get("format_version", ""))
        elif isinstance(record, Footer):
            saw_footer = True
        elif isinstance(record, _Msg):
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
        )
    rec = Recording(
        path=path,
        format_version=version,
        seed=int(parts.run["seed"]),
        config=dict(parts.run["config"]),
        plugins=list(parts.run["plugins"]),
        target=None if parts.target is None else target_from_json(parts.target),
        stop_reason=None if parts.end is None else str(parts.end["stop_reason"]),
        complete=saw_footer and parts.end is not None,
    )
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


def _collect(parts: _Parts, topic: str, data: memoryview) -> None:
    if topic in _JSON_TOPICS:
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
    name = _PROTOBUF_TOPICS.get(topic)
    if name is None:
        return  # a topic this version does not know: ignored
    if topic in (Topic.COLOR, Topic.DEPTH):
        msg: Any = fx.split_raw_image(data)  # (message, pixel bytes)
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
        color=fx.image_from_message(*color),  # type: ignore[arg-type]
        depth=None if depth is None else fx.image_from_message(*depth),  # type: ignore[arg-type]
        intrinsics=None
        if calib is None
        else fx.intrinsics_from_message(calib, float(meta["depth_scale"])),
        camera_to_base=None if c2b is None else np.asarray(c2b, dtype=np.float64).reshape(4, 4),
        points_camera=None if points is None else fx.points_from_message(points),
        tactile_n=_none_or_float(meta["tactile_n"]),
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
                height_at_s=_none_or_float(p["height_at_s"]),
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
    roll) are not complete."""
    if not rec.complete and rec.records and rec.frame_of:
        planned = max(rec.frame_of.values())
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
