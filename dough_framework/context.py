"""The per-run context handed to plugin factories and hooks."""

from __future__ import annotations

import zlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np

if TYPE_CHECKING:
    from dough_framework.plugin_manager import DoughPluginManager

T = TypeVar("T")


@dataclass
class RunContext:
    """Everything a plugin may use during one run.

    ``config`` is the resolved run configuration as plain data. Randomness comes only
    from :meth:`rng`: one generator per name, all derived from the run's seed, so the
    same config and seed give the same run whatever order plugins are built in.
    """

    config: dict[str, Any]
    seed: int
    output_dir: Path
    plugins: DoughPluginManager
    _shared: dict[str, Any] = field(default_factory=dict)

    def rng(self, name: str) -> np.random.Generator:
        """A child generator for ``name`` (stable across runs with the same seed)."""
        key = zlib.crc32(name.encode("utf-8"))
        return np.random.default_rng(np.random.SeedSequence([self.seed, key]))

    def shared(self, key: str, make: Callable[[], T]) -> T:
        """Get or create an object shared by plugins of one run (e.g. the simulated
        world that both the sim sensor and the sim actuator act on)."""
        if key not in self._shared:
            self._shared[key] = make()
        value: T = self._shared[key]
        return value

    def section(self, key: str) -> dict[str, Any]:
        """A top-level config section as a dict (empty when absent)."""
        value = self.config.get(key) or {}
        return dict(value)
