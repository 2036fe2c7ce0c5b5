"""Print one progress line per iteration (the `dough run` console output)."""

from __future__ import annotations

import sys
from dataclasses import dataclass
from typing import TextIO

from dough_framework import hookimpl
from dough_framework.context import RunContext
from dough_framework.errors import ConfigError
from dough_framework.registry import Params, Register
from dough_framework.types import IterationRecord


@dataclass
class ProgressParams(Params):
    """``stream``: ``stdout`` or ``stderr``."""

    stream: str = "stdout"


def format_record(record: IterationRecord) -> str:
    """One human-readable line for an iteration record."""
    parts = [f"iter {record.iteration:3d}", f"t {record.time_s:6.1f} s"]
    m = record.metrics
    if m is not None:
        parts += [f"IoU {m.iou:.3f}", f"max h {m.max_height * 1000:5.1f} mm"]
        if m.n_fragments > 1:
            parts.append(f"{m.n_fragments} pieces")
    if record.plan is not None:
        s, e = record.plan.start, record.plan.end
        parts += [
            f"h@S {s[2] * 1000:5.1f} mm",
            f"{record.plan.stroke.kind} S ({s[0]:.3f}, {s[1]:.3f}) -> E ({e[0]:.3f}, {e[1]:.3f})",
        ]
    if record.error:
        parts.append(f"error: {record.error}")
    if record.stop_reason:
        parts.append(f"STOP: {record.stop_reason}")
    return "  ".join(parts)


class Progress:
    """Observer writing :func:`format_record` lines."""

    def __init__(self, stream: TextIO) -> None:
        self.stream = stream

    @hookimpl
    def dough_iteration_end(self, record: IterationRecord, ctx: RunContext) -> None:
        print(format_record(record), file=self.stream, flush=True)

    @hookimpl
    def dough_run_end(
        self, ctx: RunContext, records: list[IterationRecord], stop_reason: str
    ) -> None:
        rolls = sum(1 for r in records if r.roll is not None and r.roll.ok)
        print(
            f"run ended: {stop_reason}; {rolls} rolls; output in {ctx.output_dir}",
            file=self.stream,
            flush=True,
        )


def make_progress(params: ProgressParams, ctx: RunContext) -> Progress:
    """Progress lines on the console."""
    streams = {"stdout": sys.stdout, "stderr": sys.stderr}
    if params.stream not in streams:
        raise ConfigError(f"progress stream {params.stream!r} unknown; use stdout or stderr")
    return Progress(streams[params.stream])


@hookimpl
def dough_register_observers(register: Register) -> None:
    register("progress", make_progress, config=ProgressParams)
