"""The per-run context handed to plugin factories and hooks: what plugins may use.

A plugin gets the run's config, seed and output folder, seeded random generators,
a way to build other plugins by name, and (devices only) a typed channel to share an
object between the devices of one run, e.g. the simulated world that the sim sensor
looks at and the sim actuator rolls. Nothing else: no plugin manager, no registry.
Policies get a context without the device channel, so they cannot reach the simulator.
"""

from __future__ import annotations

import dataclasses
import zlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from dough_framework.config import RunParams
from dough_framework.errors import PluginError

T = TypeVar("T")

#: ``make(kind, section, ctx)``: build plugin ``section["name"]`` of ``kind``.
Maker = Callable[[str, Any, "RunContext"], Any]
#: ``params(kind, section)``: the params dataclass of plugin ``section["name"]``.
ParamsOf = Callable[[str, Any], Any]


def plain_name(name: str) -> bool:
    """Whether ``name`` names a file directly in the run folder (observers' outputs)."""
    return bool(name) and "/" not in name and name not in (".", "..")


class DeviceChannel:
    """Objects shared by the devices (sensors, actuators) of one run, by key and type."""

    def __init__(self) -> None:
        self._objects: dict[str, object] = {}

    def shared(self, key: str, kind: type[T], make: Callable[[], T]) -> T:
        """The run's ``kind`` object under ``key``, made by the first device that asks."""
        if key not in self._objects:
            self._objects[key] = make()
        value = self._objects[key]
        if not isinstance(value, kind):
            raise PluginError(
                f"device channel {key!r} holds a {type(value).__name__}, not a {kind.__name__}"
            )
        return value


@dataclass(frozen=True)
class RunContext:
    """Everything a plugin may use during one run.

    ``config`` is the resolved run configuration as plain data (what recordings keep),
    ``run`` its typed run params (press law, stop, workspace, perception, limits),
    hydrated once from it. Randomness comes only
    from :meth:`rng`: one generator per name, all derived from the run's seed, so the
    same config and seed give the same run whatever order plugins are built in.
    ``plugin_versions`` lists the loaded plugins (for logs and recordings).
    """

    config: dict[str, Any]
    run: RunParams
    seed: int
    output_dir: Path
    make: Maker = field(repr=False)
    params_of: ParamsOf = field(repr=False)
    plugin_versions: tuple[dict[str, str], ...] = ()
    channel: DeviceChannel | None = field(default=None, repr=False)

    def rng(self, name: str) -> np.random.Generator:
        """A child generator for ``name`` (stable across runs with the same seed)."""
        key = zlib.crc32(name.encode("utf-8"))
        return np.random.default_rng(np.random.SeedSequence([self.seed, key]))

    def create(self, kind: str, section: Mapping[str, Any] | Any) -> Any:
        """Build the plugin of ``kind`` (``"start_points"``, ``"sensors"``, ...) that
        ``section`` names (a config section with ``name``, or its params dataclass)."""
        return self.make(kind, section, self)

    def params(self, kind: str, section: Mapping[str, Any] | Any) -> Any:
        """The params dataclass of the plugin of ``kind`` that ``section`` names."""
        return self.params_of(kind, section)

    def section(self, key: str) -> dict[str, Any]:
        """A top-level config section as a dict (empty when absent)."""
        value = self.config.get(key) or {}
        return dict(value)

    @property
    def devices(self) -> DeviceChannel:
        """The channel between the run's devices; only sensors, actuators and the
        plugins they build get it."""
        if self.channel is None:
            raise PluginError(
                "this plugin's context has no device channel: only sensors and actuators "
                "share objects with each other (policies never see the devices)"
            )
        return self.channel

    def without_devices(self) -> RunContext:
        """The same context without the device channel (what policies get)."""
        return dataclasses.replace(self, channel=None)
