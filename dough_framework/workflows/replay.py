"""Deterministic replay: a recording's frames go back through perception and planning,
and what the framework decides now is compared with what it decided then.

:func:`check_replay` runs the kernel on a recording with its own
stored config (sensor and actuator swapped for replay) and lists every divergence.
"""

from __future__ import annotations

import copy
import dataclasses
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from omegaconf import OmegaConf

from dough_framework import hookimpl
from dough_framework.config import RunParams
from dough_framework.context import RunContext
from dough_framework.errors import ConfigError, RecordingError
from dough_framework.kernel import Kernel, RunResult
from dough_framework.plugin_manager import DoughPluginManager, build_plugin_manager
from dough_framework.recording.reader import Recording
from dough_framework.recording.replay_session import (
    END_OF_RECORDING,
    REPLAY,
    TOLERANCE,
    Divergence,
    ReplaySession,
    compare_values,
    read_for_replay,
    record_fields,
    session_key,
)
from dough_framework.registry import KINDS
from dough_framework.sim.materials import MaterialParams
from dough_framework.types import Frame
from dough_framework.validation import typed_node, typed_params

#: Config sections that name a plugin replay uses as recorded (sensor, actuator and
#: observers are replaced).
_POLICY_SECTIONS = ("start_point", "end_point", "shrink", "target", "rig")
#: Config sections replay replaces (their stored values are not checked).
_REPLACED = ("sensor", "actuator", "observers")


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
    """Refuse a stored config that could name code (Hydra/OmegaConf special keys such as
    ``_target_``, interpolations, plugins that are not registered) or that is not a
    run config (no ``seed``; an unknown key, a wrong type or a number out of range in a
    section replay uses), with one RecordingError naming the key."""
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
    if "seed" not in config:
        raise RecordingError(f"{path}: stored config has no 'seed'; the recording was edited")
    replayed = {k: v for k, v in config.items() if k not in _REPLACED}
    schemas = _section_schemas(config, pm)
    try:
        _build_sections(replayed, schemas)
    except ConfigError as exc:
        raise RecordingError(
            f"{path}: stored config: {_whole_error(replayed, schemas, exc)}"
        ) from None


def _section_schemas(config: dict[str, Any], pm: DoughPluginManager) -> dict[str, type]:
    """The params dataclass of each section of ``config`` that has one: each plugin
    section's (by the name it holds) and the material's."""
    schemas: dict[str, type] = {}
    for kind, group in KINDS.items():
        section = config.get(group)
        name = section.get("name") if isinstance(section, dict) else None
        if group not in _REPLACED and isinstance(name, str) and name in pm.registry(kind).names():
            schemas[group] = pm.registry(kind).get(name).config
    schemas["material"] = MaterialParams
    return schemas


def _whole_error(
    replayed: dict[str, Any], schemas: dict[str, type], error: ConfigError
) -> ConfigError:
    """The error of OmegaConf's merge of the whole config (it names the first bad
    key in the config's order), else ``error``."""
    schema = OmegaConf.structured(RunParams)
    for group, params in schemas.items():
        schema[group] = OmegaConf.structured(params)
    try:
        OmegaConf.to_object(typed_node(schema, replayed))  # + own rules
    except ConfigError as whole:
        return whole
    return error


def _build_sections(replayed: dict[str, Any], schemas: dict[str, type]) -> None:
    """Build the run's params and each section's (direct where the values already
    have their types: a stored config is what Hydra typed); ConfigError otherwise."""
    typed_params(RunParams, {k: v for k, v in replayed.items() if k not in schemas})
    for group, params in schemas.items():
        section = replayed.get(group)
        if section is None:
            continue
        if not isinstance(section, dict):
            raise ConfigError(f"{group}: not a mapping")
        typed_params(params, section, f"{group}.")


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
    recording = read_for_replay(Path(path))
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
    kernel.ctx.devices.shared(
        session_key(recording.path), ReplaySession, lambda: ReplaySession(recording)
    )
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
