"""Deterministic replay: a recording's frames go back through perception and planning,
and what the framework decides now is compared with what it decided then.

:class:`ReplaySession` is what the ``replay`` sensor and actuator share (one per
recording and run): the sensor serves the recorded frames in order, the actuator
answers with the recorded clock and roll results and notes every stroke that differs
from the recorded one. :func:`check_replay` runs the kernel on a recording with its own
stored config (sensor and actuator swapped for replay) and lists every divergence.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import tempfile
import warnings
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dough_framework import hookimpl
from dough_framework.context import RunContext
from dough_framework.errors import ConfigError, RecordingError
from dough_framework.kernel import Kernel, RunResult
from dough_framework.plugin_manager import DoughPluginManager, build_plugin_manager
from dough_framework.recording.mcap_file import Recording, RecordingWarning, read_recording
from dough_framework.registry import KINDS
from dough_framework.types import Frame, IterationRecord, RollResult, Stroke

#: Name of the replay sensor and actuator plugins.
REPLAY = "replay"
#: Default tolerance (relative and absolute) for comparing floats.
TOLERANCE = 1e-9
#: Words in the sensor error at the end of the recorded frames.
END_OF_RECORDING = "end of recording"
#: Config sections that name a plugin replay uses as recorded (sensor, actuator and
#: observers are replaced).
_POLICY_SECTIONS = ("start_point", "end_point", "shrink", "target", "rig")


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


def _key(path: str | Path) -> str:
    return f"replay:{Path(path).expanduser().resolve()}"


def session(ctx: RunContext, path: str) -> ReplaySession:
    """The run's replay session of the recording at ``path`` (shared by the replay
    sensor and actuator; read once per run)."""
    if not path:
        raise ConfigError("replay needs the recording to play: sensor.recording=PATH")
    return ctx.shared(_key(path), lambda: ReplaySession(_read(Path(path).expanduser())))


def _read(path: Path) -> Recording:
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


# ------------------------------------------------------------------ config
def _walk(value: Any, where: str) -> Iterator[tuple[str, Any, Any]]:
    if isinstance(value, dict):
        for k, v in value.items():
            yield f"{where}.{k}" if where else str(k), k, v
            yield from _walk(v, f"{where}.{k}" if where else str(k))
    elif isinstance(value, list):
        for i, v in enumerate(value):
            yield from _walk(v, f"{where}[{i}]")


def check_stored_config(config: dict[str, Any], pm: DoughPluginManager, path: Path) -> None:
    """Refuse a stored config that could name code: Hydra/OmegaConf special keys
    (``_target_`` and the like), interpolations, or plugins that are not registered."""
    for where, key, value in _walk(config, ""):
        if isinstance(key, str) and key.startswith("_") and key.endswith("_"):
            raise RecordingError(
                f"{path}: stored config key {where!r} looks like an import directive; "
                "a recording's config may only hold data"
            )
        if isinstance(value, str) and "${" in value:
            raise RecordingError(
                f"{path}: stored config value at {where!r} is an interpolation ({value!r}); "
                "a recording's config must be resolved data"
            )
    kinds = {group: kind for kind, group in KINDS.items()}
    for section in _POLICY_SECTIONS:
        value = config.get(section)
        name = value.get("name") if isinstance(value, dict) else None
        registry = pm.registry(kinds[section])
        if not isinstance(name, str) or name not in registry.names():
            raise RecordingError(
                f"{path}: stored config names {section} {name!r}, which is not a registered "
                f"plugin (available: {', '.join(registry.names()) or 'none'})"
            )


def replay_config(recording: Recording, pm: DoughPluginManager) -> dict[str, Any]:
    """The recording's own config with sensor and actuator replaced by ``replay`` and
    no observers; raises RecordingError when the stored config is not plain data."""
    check_stored_config(recording.config, pm, recording.path)
    cfg = copy.deepcopy(recording.config)
    path = str(recording.path.resolve())
    cfg["sensor"] = {"name": REPLAY, "recording": path}
    cfg["actuator"] = {"name": REPLAY, "recording": path}
    cfg["observers"] = {}
    return cfg


# ------------------------------------------------------------------ check
class _FrameLog:
    """Notes the frame each replayed iteration was computed from."""

    def __init__(self) -> None:
        self.frames: list[int] = []

    @hookimpl
    def dough_after_capture(self, frame: Frame, ctx: RunContext) -> None:
        self.frames.append(frame.index)


@dataclass
class ReplayReport:
    """A replayed recording and how it diverged from what was recorded."""

    recording: Recording
    result: RunResult
    divergences: list[Divergence]


def check_replay(
    path: str | Path,
    pm: DoughPluginManager | None = None,
    tolerance: float = TOLERANCE,
    output_dir: Path | None = None,
) -> ReplayReport:
    """Replay ``path`` with its own config and compare every iteration: metrics, S, E,
    action, stroke, stop reason (floats within ``tolerance``, relative and absolute)."""
    recording = _read(Path(path))
    if not recording.records:
        raise RecordingError(f"{recording.path}: no iteration records to check a replay against")
    pm = pm or build_plugin_manager()
    config = replay_config(recording, pm)
    config["actuator"]["tolerance"] = tolerance
    frame_log = _FrameLog()
    pm.register(frame_log, name="replay-check")
    try:
        if output_dir is None:
            with tempfile.TemporaryDirectory(prefix="dough-replay-") as tmp:
                result = _run(config, Path(tmp), pm, recording)
        else:
            result = _run(config, output_dir, pm, recording)
    finally:
        pm.unregister(frame_log)
    return ReplayReport(recording, result, _diff(recording, result, frame_log.frames, tolerance))


def _run(
    config: dict[str, Any], output_dir: Path, pm: DoughPluginManager, recording: Recording
) -> RunResult:
    """The kernel's run of ``config`` with the replay session of the already read
    ``recording`` in place (the file is read once)."""
    kernel = Kernel(config, output_dir, pm)
    kernel.ctx.shared(_key(recording.path), lambda: ReplaySession(recording))
    return kernel.run()


def _diff(
    recording: Recording, result: RunResult, frames: list[int], tol: float
) -> list[Divergence]:
    """Divergences of a replayed run; iteration ``k`` of the replay was computed from
    recorded frame ``frames[k]``. A cut or interrupted recording is expected to run
    out of frames (or rolls) at its end; that is not a divergence."""
    by_frame = {
        recording.frame_of[r.iteration]: r
        for r in recording.records
        if r.iteration in recording.frame_of
    }
    cut = not recording.complete or recording.stop_reason == "interrupted"
    ran_out = cut and END_OF_RECORDING in result.stop_reason
    out: list[Divergence] = []
    played: set[int] = set()
    for k, now in enumerate(result.records):
        if k >= len(frames):  # the capture after the last recorded frame
            if not ran_out:
                out.append(Divergence(now.iteration, "iteration", None, now.stop_reason))
            break
        played.add(frames[k])
        recorded = by_frame.get(frames[k])
        if recorded is None:
            out.append(Divergence(now.iteration, "iteration", None, "an iteration not recorded"))
            continue
        if ran_out and k == len(result.records) - 1:
            now = dataclasses.replace(now, stop_reason=recorded.stop_reason, error=recorded.error)
        out += compare_values(recorded.iteration, record_fields(recorded), record_fields(now), tol)
    for fi, recorded in sorted(by_frame.items()):
        if fi not in played and recording.frame(fi) is not None:
            out.append(Divergence(recorded.iteration, "iteration", "recorded", "not replayed"))
    if not cut and recording.stop_reason != result.stop_reason:
        last = by_frame[frames[-1]].iteration if frames and frames[-1] in by_frame else 0
        out.append(Divergence(last, "run stop_reason", recording.stop_reason, result.stop_reason))
    return out
