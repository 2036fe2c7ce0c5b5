"""What the ``replay`` sensor and actuator share: a recording's frames in order, the
recorded clock and roll results, and the strokes that differ from the recorded ones.

:mod:`dough_framework.workflows.replay` runs the kernel on a recording with these
plugins and lists every divergence.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dough_framework.context import RunContext
from dough_framework.errors import ConfigError, RecordingError
from dough_framework.recording.reader import Recording, RecordingWarning, read_recording
from dough_framework.types import Frame, IterationRecord, RollResult, Stroke

#: Name of the replay sensor and actuator plugins.
REPLAY = "replay"
#: Default tolerance (relative and absolute) for comparing floats.
TOLERANCE = 1e-9
#: Words in the sensor error at the end of the recorded frames.
END_OF_RECORDING = "end of recording"


@dataclass(frozen=True)
class Divergence:
    """One difference between a recorded and a replayed run."""

    iteration: int
    field: str
    recorded: Any
    now: Any

    def __str__(self) -> str:
        return (
            f"iteration {self.iteration}: {self.field}: "
            f"recorded {self.recorded!r}, now {self.now!r}"
        )


@dataclass
class _Step:
    frame: Frame
    record: IterationRecord | None


def session_key(path: str | Path) -> str:
    return f"replay:{Path(path).expanduser().resolve()}"


def session(ctx: RunContext, path: str) -> ReplaySession:
    """The run's replay session of the recording at ``path`` (shared by the replay
    sensor and actuator; read once per run)."""
    if not path:
        raise ConfigError("replay needs the recording to play: sensor.recording=PATH")
    return ctx.devices.shared(
        session_key(path),
        ReplaySession,
        lambda: ReplaySession(read_for_replay(Path(path).expanduser())),
    )


def read_for_replay(path: Path) -> Recording:
    """What a replay needs of a recording: frames and records, not what perception saw."""
    return read_recording(path, observations=False)


@dataclass
class ReplaySession:
    """The recorded frames in order, a cursor, and the strokes that diverged."""

    recording: Recording
    tolerance: float = TOLERANCE
    divergences: list[Divergence] = field(default_factory=list)
    _steps: list[_Step] = field(default_factory=list)
    _next: int = 0

    def __post_init__(self) -> None:
        rec = self.recording
        by_index = {f.index: f for f in rec.frames}
        if rec.records:
            for r in rec.records:
                frame = by_index.get(rec.frame_of.get(r.iteration, -1))
                if frame is None:
                    msg = f"{rec.path}: iteration {r.iteration} has no frame; skipped"
                    warnings.warn(RecordingWarning(msg), stacklevel=2)
                    continue
                self._steps.append(_Step(frame, r))
        else:  # frames without iterations (an imported capture set)
            self._steps = [_Step(f, None) for f in rec.frames]
        if not self._steps:
            raise RecordingError(f"{rec.path}: the recording holds no frame to replay")

    @property
    def current(self) -> _Step | None:
        """The step whose frame was captured last."""
        return self._steps[self._next - 1] if self._next > 0 else None

    def now(self) -> float:
        """The recorded clock: the time of the iteration about to be captured."""
        if self._next < len(self._steps):
            step = self._steps[self._next]
            return step.frame.stamp if step.record is None else step.record.time_s
        last = self._steps[-1]
        roll = None if last.record is None else last.record.roll
        end = last.frame.stamp if last.record is None else last.record.time_s
        return end + (0.0 if roll is None else roll.duration_s)

    def capture(self) -> Frame:
        """The next recorded frame; RecordingError after the last one."""
        if self._next >= len(self._steps):
            raise RecordingError(
                f"{self.recording.path}: {END_OF_RECORDING} after {len(self._steps)} frames"
            )
        self._next += 1
        return self._steps[self._next - 1].frame

    def execute(self, stroke: Stroke) -> RollResult:
        """The recorded roll result of the current iteration (the stroke is compared)."""
        step = self.current
        if step is None:
            raise RecordingError(f"{self.recording.path}: a stroke before the first frame")
        if step.record is None:
            return RollResult(ok=True, duration_s=0.0)
        it = step.record.iteration
        recorded = None if step.record.plan is None else step.record.plan.stroke
        self.divergences += compare_values(
            it, _stroke_fields(recorded, "stroke"), _stroke_fields(stroke, "stroke"), self.tolerance
        )
        if step.record.roll is None:
            rec = self.recording
            if (not rec.complete or rec.stop_reason == "interrupted") and step is self._steps[-1]:
                raise RecordingError(f"{rec.path}: {END_OF_RECORDING}: no roll was recorded")
            return RollResult(False, 0.0, reason=f"the recording has no roll for iteration {it}")
        return step.record.roll


# ------------------------------------------------------------------ comparison
def _stroke_fields(stroke: Stroke | None, prefix: str) -> dict[str, Any]:
    if stroke is None:
        return {prefix: None}
    return {
        f"{prefix}.kind": stroke.kind,
        f"{prefix}.start": stroke.start,
        f"{prefix}.end": stroke.end,
        f"{prefix}.yaw": stroke.yaw,
        f"{prefix}.pin_along_motion": stroke.pin_along_motion,
    }


def record_fields(record: IterationRecord) -> dict[str, Any]:
    """The compared fields of a record, flattened (``metrics.iou``, ``S``, ``E``, ...)."""
    out: dict[str, Any] = {"time_s": record.time_s}
    m = record.metrics
    for name in ("iou", "iou_px", "max_height", "chamfer", "dough_area_m2", "n_fragments"):
        out[f"metrics.{name}"] = None if m is None else getattr(m, name)
    out["height_at_s"] = record.height_at_s
    out["action"] = record.action
    out["S"] = None if record.plan is None else record.plan.start
    out["E"] = None if record.plan is None else record.plan.end
    out.update(_stroke_fields(None if record.plan is None else record.plan.stroke, "stroke"))
    out["stop_reason"] = record.stop_reason
    out["error"] = record.error
    return out


def _same(a: Any, b: Any, tol: float) -> bool:
    if isinstance(a, tuple | list) and isinstance(b, tuple | list):
        return len(a) == len(b) and all(_same(x, y, tol) for x, y in zip(a, b, strict=True))
    if isinstance(a, bool) or isinstance(b, bool):
        return a == b
    if isinstance(a, int | float) and isinstance(b, int | float):
        if math.isnan(a) and math.isnan(b):
            return True
        return math.isclose(a, b, rel_tol=tol, abs_tol=tol)
    return bool(a == b)


def compare_values(
    iteration: int, recorded: dict[str, Any], now: dict[str, Any], tol: float
) -> list[Divergence]:
    """Divergences between two flattened field dicts (floats within ``tol``)."""
    names = list(recorded) + [n for n in now if n not in recorded]
    return [
        Divergence(iteration, n, recorded.get(n), now.get(n))
        for n in names
        if not _same(recorded.get(n), now.get(n), tol)
    ]
