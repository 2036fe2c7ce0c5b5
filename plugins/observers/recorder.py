"""Observer ``recorder``: the run's MCAP recording and its CSV log (on by default).

Everything the run saw and did goes to ``<output_dir>/<file>`` (see
dough_framework/recording/writer.py). Encoding, compression and writing happen in order on
one worker thread, so the loop does not wait for them: an iteration's frame is
compressed while perception and planning run. At ``dough_iteration_end`` (the
complete record) the hook writes the records and the roll, waits until the iteration
is in the file, and only then adds its row to ``<output_dir>/<csv>``, the original rig's
per-run log (dough_framework/recording/csv_log.py): a killed run leaves every completed
iteration readable, and the log never holds an iteration that the recording lacks.
A write that fails on the worker stops every later one (no chunk is written after a
broken frame) and is raised in the loop as a :class:`RecordingError` naming the file.
"""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any

from dough_framework import hookimpl
from dough_framework.context import RunContext, plain_name
from dough_framework.errors import ConfigError, RecordingError
from dough_framework.recording.csv_log import LogWriter, log_params
from dough_framework.recording.writer import RecordingWriter
from dough_framework.registry import Params, Register
from dough_framework.types import Frame, IterationRecord, Metrics, Observation, Target


@dataclass
class RecorderParams(Params):
    """``file``: recording name in the run folder; ``csv``: log name ("" for none);
    ``compression``: zstd, lz4 or none; ``fsync``: force each iteration to disk;
    ``start_time_ns``: offset of every message time, e.g. the Unix time of the start
    (``$(date +%s%N)``) so that viewers show the date; 0 keeps logical time from 0 and
    byte-identical recordings."""

    file: str = "recording.mcap"
    csv: str = "log.csv"
    compression: str = "zstd"
    fsync: bool = False
    start_time_ns: int = 0


class Recorder:
    """Writes the recording and the log of one run."""

    def __init__(self, params: RecorderParams, ctx: RunContext) -> None:
        if not plain_name(params.file):
            raise ConfigError(f"recorder file {params.file!r} must be a plain file name")
        if params.csv and not plain_name(params.csv):
            raise ConfigError(
                f"recorder csv {params.csv!r} must be a plain file name in the run folder "
                '("" for none)'
            )
        self.writer = RecordingWriter(
            ctx.output_dir / params.file,
            compression=params.compression,
            fsync=params.fsync,
            start_time_ns=params.start_time_ns,
        )
        self.writer.write_run(ctx.seed, ctx.config, list(ctx.plugin_versions))
        self._worker = ThreadPoolExecutor(max_workers=1, thread_name_prefix="dough-recorder")
        self._pending: list[Future[None]] = []
        self._failed: BaseException | None = None  # the worker's first error
        self._reported = False
        self._csv_path = ctx.output_dir / params.csv if params.csv else None
        self._log: LogWriter | None = None
        self._config = ctx.config
        self._frame_index: int | None = None
        self._stamp = 0.0

    def _later(self, write: Callable[..., None], *args: Any) -> None:
        self._pending.append(self._worker.submit(self._guarded, write, *args))

    def _guarded(self, write: Callable[..., None], *args: Any) -> None:
        """On the worker: ``write(*args)`` unless an earlier write failed."""
        if self._failed is not None:
            return
        try:
            write(*args)
        except BaseException as exc:
            self._failed = exc
            raise

    def _wait(self) -> None:
        """Until everything handed to the worker is in the file; a failed write
        becomes a :class:`RecordingError`."""
        pending, self._pending = self._pending, []
        for future in pending:
            future.exception()  # wait for each, in order
        if self._failed is not None and not self._reported:
            self._reported = True
            exc = self._failed
            raise RecordingError(
                f"recording {self.writer.path}: writing failed ({type(exc).__name__}: {exc}); "
                "the file holds the iterations before it"
            ) from exc

    def _open_log(self, target: Target | None) -> None:
        if self._csv_path is not None and self._log is None:
            self._log = LogWriter(self._csv_path, log_params(self._config, target))

    @hookimpl
    def dough_after_capture(self, frame: Frame, ctx: RunContext) -> None:
        self._later(self.writer.write_frame, frame)
        self._later(self.writer.end_chunk)  # compressed during perception and planning
        self._frame_index = frame.index
        self._stamp = frame.stamp

    @hookimpl
    def dough_run_start(self, ctx: RunContext, target: Target) -> None:
        self._later(self.writer.write_target, target, self._stamp)
        self._open_log(target)

    @hookimpl
    def dough_after_evaluate(
        self, observation: Observation, metrics: Metrics, target: Target, ctx: RunContext
    ) -> None:
        self._later(self.writer.write_observation, observation)

    @hookimpl
    def dough_iteration_end(self, record: IterationRecord, ctx: RunContext) -> None:
        self._later(self.writer.write_record, record, self._frame_index)
        if record.roll is not None:
            self._later(self.writer.write_roll, record, record.roll)
        self._later(self.writer.end_chunk)
        self._wait()
        # only now the CSV row: the log never holds an iteration the recording lacks
        self._open_log(None)
        if self._log is not None:
            self._log.write(record)

    @hookimpl
    def dough_run_end(
        self, ctx: RunContext, records: list[IterationRecord], stop_reason: str
    ) -> None:
        try:
            self._wait()
        finally:
            self._worker.shutdown()
            if self._failed is None:
                self.writer.close(stop_reason, len(records))
            else:  # left as a killed run's file: what follows the failure is not written
                self.writer.abandon()
            if self._log is not None:
                self._log.close()


def make_recorder(params: RecorderParams, ctx: RunContext) -> Recorder:
    """Record the run (MCAP) and its log (CSV, the original rig's format)."""
    return Recorder(params, ctx)


@hookimpl
def dough_register_observers(register: Register) -> None:
    register("recorder", make_recorder, config=RecorderParams)
