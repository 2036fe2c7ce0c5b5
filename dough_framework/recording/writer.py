"""Writing a recording: :class:`RecordingWriter` (format in
:mod:`~dough_framework.recording.format`).

Each iteration is written as two MCAP chunks (the frame; then observation, records
and roll), each flushed when it ends, so a killed run leaves a file whose completed
iterations read back, and a reader that wants only the records skips the frame chunks
without decompressing them.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path
from typing import IO, Any

import numpy as np

from dough_framework.errors import ConfigError
from dough_framework.recording import foxglove as fx
from dough_framework.recording import schemas
from dough_framework.recording.chunks import COMPRESSIONS, ChunkWriter
from dough_framework.recording.format import (
    FORMAT_VERSION,
    JSON_TOPICS,
    METADATA_NAME,
    PROFILE,
    PROTOBUF_TOPICS,
    Topic,
    dumps,
    record_to_json,
    target_to_json,
    to_ns,
)
from dough_framework.types import (
    FloatArray,
    Frame,
    IterationRecord,
    Observation,
    RollResult,
    Target,
)

#: zstd level of the chunks: the noisy colour frame costs ~3.5 ms at level 1 and ~5 ms
#: at the default 3 for 5 % fewer bytes; depth and JSON compress well at any level.
ZSTD_LEVEL = 1


class RecordingWriter:
    """Writes one recording; call :meth:`end_chunk` after each frame and after each
    iteration's records (frames and records in separate chunks, so a reader can skip
    the frames) and :meth:`close` at the end (a file that is never closed still reads
    back).

    ``fsync`` also forces each iteration to disk (survives power loss, not only a
    killed process). ``compression`` is ``"zstd"``, ``"lz4"`` or ``"none"``.
    ``start_time_ns`` offsets every message time (log, publish and the Foxglove
    messages' own timestamps) by a real start time, e.g. the Unix time of the run's
    start, so that viewers show a date instead of 1970; 0 (the default) keeps logical
    time from 0 and byte-identical files.
    """

    def __init__(
        self, path: Path, compression: str = "zstd", fsync: bool = False, start_time_ns: int = 0
    ) -> None:
        if compression not in COMPRESSIONS:
            raise ConfigError(f"compression {compression!r} unknown; use zstd, lz4 or none")
        if start_time_ns < 0:
            raise ConfigError(
                f"start_time_ns {start_time_ns} is negative; give 0 (logical time) or the "
                "Unix time of the run's start in nanoseconds"
            )
        self.path = path
        self._t0 = int(start_time_ns)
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
        for topic, name in PROTOBUF_TOPICS.items():
            self._channels[topic] = self._mcap.add_channel(topic, "protobuf", schema_ids[name])
        for topic, name in JSON_TOPICS.items():
            schema = dumps(schemas.schema(name))
            sid = self._mcap.add_schema(name, "jsonschema", schema)
            self._channels[topic] = self._mcap.add_channel(topic, "json", sid)
        self._last_ns = self._t0
        self._tf: tuple[bytes, Any] | None = None  # extrinsic -> its message (mostly fixed)
        self.closed = False

    def _write(self, topic: str, data: bytes | list[bytes | memoryview], time_ns: int) -> None:
        seq = self._sequence.get(topic, 0)
        self._sequence[topic] = seq + 1
        self._last_ns = max(self._last_ns, time_ns)
        self._mcap.add_message(self._channels[topic], time_ns, data, time_ns, seq)

    def _ns(self, time_s: float) -> int:
        """The message time of logical time ``time_s``."""
        return self._t0 + to_ns(time_s)

    def write_json(self, topic: str, value: dict[str, Any], time_s: float) -> None:
        """One JSON message on ``topic`` at logical time ``time_s``."""
        self._write(topic, dumps(value), self._ns(time_s))

    def write_run(self, seed: int, config: dict[str, Any], plugins: list[dict[str, str]]) -> None:
        """The run header: seed, resolved config, plugins with versions."""
        self.write_json(
            Topic.RUN,
            {
                "format_version": FORMAT_VERSION,
                "seed": seed,
                "config": config,
                "plugins": plugins,
                "start_time_ns": self._t0,
            },
            0.0,
        )
        self.end_chunk()  # a chunk of its own: a records-only reader skips every frame

    def write_target(self, target: Target, time_s: float) -> None:
        self.write_json(Topic.TARGET, target_to_json(target), time_s)

    def write_frame(
        self, frame: Frame, source: str = "", rig_to_base: FloatArray | None = None
    ) -> None:
        """Every part of a frame: colour, depth, intrinsics, extrinsic, cloud, tactile.
        ``rig_to_base`` is published on ``/tf`` (for viewers) when the frame has no
        extrinsic of its own: the rig's calibration of imported captures."""
        ns = self._ns(frame.stamp)
        meta: dict[str, Any] = {
            "index": frame.index,
            "stamp": frame.stamp,
            "depth": frame.depth is not None,
            "points": frame.points_camera is not None,
            "intrinsics": frame.intrinsics is not None,
            "depth_scale": None if frame.intrinsics is None else frame.intrinsics.depth_scale,
            "camera_to_base": frame.camera_to_base,
            "tactile_n": frame.tactile_n,
            "tactile_saturated": frame.tactile_saturated,
            "source": source,
        }
        self.write_json(Topic.FRAME, meta, frame.stamp)
        self._write(Topic.COLOR, fx.serialized_image(*fx.color_image(frame.color, ns)), ns)
        if frame.depth is not None:
            self._write(Topic.DEPTH, fx.serialized_image(*fx.depth_image(frame.depth, ns)), ns)
        if frame.intrinsics is not None:
            msg = fx.calibration_message(frame.intrinsics, ns)
            self._write(Topic.CALIBRATION, msg.SerializeToString(), ns)
        to_base = frame.camera_to_base if frame.camera_to_base is not None else rig_to_base
        if to_base is not None:
            key = np.ascontiguousarray(to_base, dtype=np.float64).tobytes()
            if self._tf is None or self._tf[0] != key:
                self._tf = (key, fx.transform_message(to_base, ns))
            msg_tf = self._tf[1]
            msg_tf.timestamp.FromNanoseconds(ns)
            self._write(Topic.TF, msg_tf.SerializeToString(), ns)
        if frame.points_camera is not None:
            cloud = fx.cloud_message(frame.points_camera, ns, fx.CAMERA_FRAME, np.float64)
            self._write(Topic.POINTS, cloud.SerializeToString(), ns)

    def write_observation(self, obs: Observation) -> None:
        """What perception saw: fragments and outline (JSON), the filtered cloud."""
        ns = self._ns(obs.stamp)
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

    def abandon(self) -> None:
        """Close the file as it is, without the chunk in progress, the end message and
        the summary (after a failed write; it reads back like a killed run's file)."""
        if not self.closed:
            self.closed = True
            self._stream.close()

    def close(self, stop_reason: str, iterations: int) -> None:
        """Write the end message and the MCAP summary; the file is complete."""
        if self.closed:
            return
        end = {"stop_reason": stop_reason, "iterations": iterations}
        self._write(Topic.END, dumps(end), self._last_ns)
        self._mcap.finish()
        self._stream.close()
        self.closed = True
