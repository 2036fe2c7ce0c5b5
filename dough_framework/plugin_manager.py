"""Builds the plugin manager: built-ins, installed distributions, a local folder.

Load order (the ARCHITECTURE.md order): the built-in modules of ``DEFAULT_PLUGINS``,
then every entry point of the group ``dough_framework`` (limited by the environment
variable ``DOUGH_PLUGINS``: a comma-separated list of entry-point names, empty for
none), then every ``*.py`` of a local plugin folder (``DOUGH_PLUGIN_DIR`` or the
``plugin_dir`` argument). A plugin that fails to import, or implements a hook that
does not exist, is reported by name as a warning and left out; the rest keeps working.
"""

from __future__ import annotations

import functools
import importlib
import importlib.util
import os
import sys
import warnings
from collections.abc import Callable, Mapping
from importlib import metadata
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Any

import pluggy

from dough_framework import hookspecs, local_plugins
from dough_framework.errors import ConfigError, PluginError
from dough_framework.registry import KINDS, Entry, Params, Registry

if TYPE_CHECKING:
    from dough_framework.context import RunContext

ENTRY_POINT_GROUP = "dough_framework"
ENV_ALLOW = "DOUGH_PLUGINS"
ENV_DIR = "DOUGH_PLUGIN_DIR"

DEFAULT_PLUGINS: tuple[str, ...] = (
    "dough_framework.plugins.start_points.centroid_2d",
    "dough_framework.plugins.start_points.centroid_3d",
    "dough_framework.plugins.start_points.highest_point",
    "dough_framework.plugins.start_points.dcd",
    "dough_framework.plugins.end_points.rays",
    "dough_framework.plugins.shrink.push",
    "dough_framework.plugins.shrink.gated",
    "dough_framework.plugins.policies.heuristic",
    "dough_framework.plugins.policies.lookahead",
    "dough_framework.plugins.targets.shapes",
    "dough_framework.plugins.rigs",
    "dough_framework.plugins.stops.fragmentation",
    "dough_framework.plugins.stops.workspace",
    "dough_framework.plugins.sensors.sim",
    "dough_framework.plugins.sensors.replay",
    "dough_framework.plugins.sensors.realsense",
    "dough_framework.plugins.sensors.tactile_fsr",
    "dough_framework.plugins.actuators.sim",
    "dough_framework.plugins.actuators.replay",
    "dough_framework.plugins.actuators.widowx",
    "dough_framework.plugins.observers.progress",
    "dough_framework.plugins.observers.recorder",
    "dough_framework.plugins.observers.report",
    "dough_framework.plugins.observers.rerun_viewer",
)


class DoughPluginManager(pluggy.PluginManager):
    """A pluggy manager that also owns one name registry per kind of plugin."""

    def __init__(self) -> None:
        super().__init__(hookspecs.PROJECT)
        self.add_hookspecs(hookspecs)
        self.registries: dict[str, Registry] = {kind: Registry(kind) for kind in KINDS}
        self.load_warnings: list[str] = []
        self._dists: dict[str, tuple[str, str]] = {}

    # ---------------------------------------------------------------- loading
    def add_plugin(self, plugin: object, name: str, dist: tuple[str, str]) -> None:
        """Check one plugin object, register it and collect what it registers.

        A plugin that implements a hook no spec names (a misspelling) is refused whole
        before any of its registration hooks runs, so nothing of it stays selectable.
        """
        unknown = self._unknown_hooks(plugin)
        if unknown:
            raise PluginError(f"it implements unknown hook {unknown[0]!r} (misspelled?)")
        self._dists[name] = dist
        self.register(plugin, name=name)
        for kind in KINDS:
            hook = getattr(plugin, f"dough_register_{kind}", None)
            if hook is not None:
                hook(register=self._register_callback(kind, name, dist))

    def _register_callback(
        self, kind: str, provider: str, dist: tuple[str, str]
    ) -> Callable[..., None]:
        registry = self.registries[kind]

        def register(
            name: str,
            factory: Callable[[Any, Any], Any],
            config: type | None = None,
            description: str = "",
        ) -> None:
            registry.add(
                Entry(
                    kind=kind,
                    name=name,
                    factory=factory,
                    config=config or Params,
                    description=description or (factory.__doc__ or "").strip().split("\n")[0],
                    provider=provider,
                    distribution=dist[0],
                    version=dist[1],
                )
            )

        return register

    def _warn(self, message: str) -> None:
        self.load_warnings.append(message)
        warnings.warn(message, stacklevel=3)

    def _try_add(self, load: Callable[[], object], name: str, dist: tuple[str, str]) -> None:
        try:
            plugin = load()
            self.add_plugin(plugin, name, dist)
        except PluginError as exc:  # duplicate or invalid names: the plugin is at fault
            self._unregister_quietly(name)
            self._warn(f"plugin {name!r} ({dist[0]}) was not loaded: {exc}")
        except Exception as exc:  # a broken third-party plugin must not stop the rest
            self._unregister_quietly(name)
            self._warn(f"plugin {name!r} ({dist[0]}) failed to load: {type(exc).__name__}: {exc}")

    def _unregister_quietly(self, name: str) -> None:
        for registry in self.registries.values():
            registry.remove_provider(name)
        plugin = self.get_plugin(name)
        if plugin is not None:
            self.unregister(plugin)

    def load_builtins(self) -> None:
        dist = ("dough-framework", _version("dough-framework"))
        for module in DEFAULT_PLUGINS:
            self._try_add(functools.partial(importlib.import_module, module), module, dist)

    def load_entry_points(self) -> None:
        allow = os.environ.get(ENV_ALLOW)
        allowed = None if allow is None else {a.strip() for a in allow.split(",") if a.strip()}
        for ep in metadata.entry_points(group=ENTRY_POINT_GROUP):
            if allowed is not None and ep.name not in allowed:
                continue
            dist = (ep.dist.name, ep.dist.version) if ep.dist else ("?", "?")
            self._try_add(ep.load, ep.name, dist)

    def load_folder(self, folder: Path) -> None:
        if not folder.is_dir():
            self._warn(f"plugin folder {folder} does not exist; nothing loaded from it")
            return
        for path in sorted(folder.glob("*.py")):
            name = f"local:{path.stem}"
            self._try_add(functools.partial(_import_file, path), name, (str(folder), "local"))

    def _unknown_hooks(self, plugin: object) -> list[str]:
        """The ``dough_*`` hook implementations of ``plugin`` that match no hookspec."""
        return [
            attr
            for attr in dir(plugin)
            if attr.startswith("dough_")
            and self.parse_hookimpl_opts(plugin, attr) is not None
            and (not hasattr(self.hook, attr) or getattr(self.hook, attr).spec is None)
        ]

    # ---------------------------------------------------------------- queries
    def registry(self, kind: str) -> Registry:
        return self.registries[kind]

    def create(self, kind: str, section: Mapping[str, Any] | Params, ctx: RunContext) -> Any:
        """Build the plugin of ``kind`` that ``section`` names (a config section with
        ``name``, or the plugin's params dataclass) for the run of ``ctx``."""
        name, values = _named(kind, section)
        return self.registries[kind].create(name, ctx, values)

    def params(self, kind: str, section: Mapping[str, Any] | Params) -> Any:
        """The params dataclass of the plugin of ``kind`` that ``section`` names."""
        name, values = _named(kind, section)
        return self.registries[kind].params(name, values)

    def context(
        self, config: Mapping[str, Any], seed: int, output_dir: Path, devices: bool = True
    ) -> RunContext:
        """A run context whose ``create`` builds plugins of this manager (with a fresh
        device channel unless ``devices`` is False)."""
        from dough_framework.config import RunParams
        from dough_framework.context import DeviceChannel, RunContext

        return RunContext(
            config=dict(config),
            run=RunParams.from_config(config),
            seed=int(seed),
            output_dir=output_dir,
            make=self.create,
            params_of=self.params,
            plugin_versions=tuple(self.plugin_versions()),
            channel=DeviceChannel() if devices else None,
        )

    def plugin_versions(self) -> list[dict[str, str]]:
        """Kind, name, provider, distribution and version of every registered plugin."""
        return [
            {
                "kind": e.kind,
                "name": e.name,
                "provider": e.provider,
                "distribution": e.distribution,
                "version": e.version,
            }
            for kind in sorted(self.registries)
            for e in self.registries[kind].entries()
        ]

    def distribution(self, plugin_name: str) -> tuple[str, str]:
        return self._dists.get(plugin_name, ("?", "?"))


def _named(
    kind: str, section: Mapping[str, Any] | Params
) -> tuple[str, Mapping[str, Any] | Params]:
    if isinstance(section, Params):
        return section.name, section
    name = section.get("name") if isinstance(section, Mapping) else None
    if not name:
        raise ConfigError(f"the {KINDS.get(kind, kind)} config has no 'name' to choose a plugin by")
    return str(name), section


def _version(dist: str) -> str:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return "0+unknown"


def _same(plugin: object) -> object:
    return plugin


def _import_file(path: Path) -> ModuleType:
    spec = importlib.util.spec_from_file_location(local_plugins.module_name(path), path)
    if spec is None or spec.loader is None:
        raise PluginError(f"cannot import {path}")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def build_plugin_manager(
    plugin_dir: Path | None = None, extra: tuple[object, ...] = ()
) -> DoughPluginManager:
    """Build a fresh plugin manager with every plugin loaded and checked.

    ``extra`` plugins (objects or modules) are added last, e.g. by tests.
    """
    pm = DoughPluginManager()
    pm.load_builtins()
    pm.load_entry_points()
    folder = plugin_dir or (Path(os.environ[ENV_DIR]) if os.environ.get(ENV_DIR) else None)
    if folder is not None:
        pm.load_folder(folder)
    for i, plugin in enumerate(extra):
        if pm.is_registered(plugin):  # installed, and loaded from its entry point already
            continue
        label = getattr(plugin, "__name__", type(plugin).__name__)
        pm._try_add(functools.partial(_same, plugin), f"extra:{i}:{label}", ("extra", "0"))
    return pm
