"""The typed top-level run configuration (plugin groups are added by the Hydra app)."""

from __future__ import annotations

import dataclasses
import difflib
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from dough_framework.errors import ConfigError
from dough_framework.perception.params import PerceptionParams
from dough_framework.planning import PressParams
from dough_framework.validation import bounded, check_params, typed_params


@dataclass
class StopParams:
    """When the fragmentation stop fires: more than ``max_fragments`` pieces of at
    least ``min_fragment_area_m2`` each (the real kinetic-sand runs stopped so)."""

    enabled: bool = True
    max_fragments: int = bounded(1, ge=1)
    min_fragment_area_m2: float = bounded(1.0e-4, ge=0.0)

    def __post_init__(self) -> None:
        check_params(self, "stop.")


@dataclass
class WorkspaceParams:
    """The box (base frame, metres) every commanded end-effector position of a stroke
    must stay inside; checked before anything moves."""

    x_min: float = 0.05
    x_max: float = 0.32
    y_min: float = -0.16
    y_max: float = 0.16
    z_min: float = 0.03
    z_max: float = 0.25

    def violation(self, x: float, y: float, z: float) -> str | None:
        """Why the point (x, y, z) is outside the box (which axis), None when inside."""
        for axis, value, lo, hi in (
            ("x", x, self.x_min, self.x_max),
            ("y", y, self.y_min, self.y_max),
            ("z", z, self.z_min, self.z_max),
        ):
            if not (math.isfinite(value) and lo <= value <= hi):
                return f"{axis} = {value:.4f} m is outside the workspace [{lo:.3f}, {hi:.3f}] m"
        return None

    def __post_init__(self) -> None:
        check_params(self, "workspace.")


@dataclass
class RunParams:
    """Everything of a run that is not a plugin choice."""

    seed: int = bounded(0, ge=0)
    t_max: float = bounded(300.0, gt=0.0)
    iou_min: float = bounded(0.95, ge=0.0, le=1.0)
    max_rolls: int | None = bounded(None, ge=0)
    press: PressParams = field(default_factory=PressParams)
    stop: StopParams = field(default_factory=StopParams)
    workspace: WorkspaceParams = field(default_factory=WorkspaceParams)
    perception: PerceptionParams = field(default_factory=PerceptionParams)
    # Plugin choices: filled by their config groups (each a plugin's params dataclass).
    policy: Any = None
    start_point: Any = None
    end_point: Any = None
    shrink: Any = None
    sensor: Any = None
    actuator: Any = None
    target: Any = None
    rig: Any = None
    material: Any = None
    observers: Any = None

    def __post_init__(self) -> None:
        check_params(self)

    @classmethod
    def from_config(cls, config: Mapping[str, Any]) -> RunParams:
        """The typed run params of a resolved config (plain data), hydrated once: the
        run's own sections typed and checked; the plugin sections stay as they are
        (each plugin's registry hydrates its own params when it is built)."""
        unknown = sorted(set(config) - _OWN_FIELDS - _PLUGIN_FIELDS)
        if unknown:  # `+max_roll=3` adds a key that nothing reads
            known = sorted(_OWN_FIELDS | _PLUGIN_FIELDS)
            hints = [
                f"{key} (did you mean {close[0]}?)" if close else key
                for key in unknown
                for close in [difflib.get_close_matches(key, known, n=1)]
            ]
            raise ConfigError(
                f"unknown top-level config key {', '.join(hints)}: nothing reads it; the "
                f"keys are {', '.join(known)}"
            )
        own = {k: v for k, v in config.items() if k in _OWN_FIELDS}
        run: RunParams = typed_params(cls, own)
        return dataclasses.replace(run, **{k: v for k, v in config.items() if k in _PLUGIN_FIELDS})


#: The fields of :class:`RunParams` that hold a plugin choice (or the material preset).
_PLUGIN_FIELDS = frozenset(
    ("policy", "start_point", "end_point", "shrink", "sensor", "actuator", "target", "rig")
    + ("material", "observers")
)
_OWN_FIELDS = frozenset(f.name for f in dataclasses.fields(RunParams)) - _PLUGIN_FIELDS
