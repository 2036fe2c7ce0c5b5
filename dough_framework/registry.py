"""Name registries, one per kind of plugin (start points, sensors, ...)."""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

from dough_framework.errors import ConfigError, PluginError
from dough_framework.protocols import KIND_PROTOCOLS
from dough_framework.validation import check_params, typed_params

if TYPE_CHECKING:
    from dough_framework.context import RunContext

NAME_RE = re.compile(r"^[a-z][a-z0-9_]*$")

#: Each kind of registry: its hook name suffix and its Hydra config group.
KINDS: dict[str, str] = {
    "start_points": "start_point",
    "end_points": "end_point",
    "shrink": "shrink",
    "policies": "policy",
    "sensors": "sensor",
    "actuators": "actuator",
    "targets": "target",
    "rigs": "rig",
    "observers": "observers",
}


@dataclass
class Params:
    """Base of every plugin's params dataclass; ``name`` selects the plugin. Its numbers
    are checked when built: finite, within their declared bounds (``validation``)."""

    name: str = ""

    def __post_init__(self) -> None:
        check_params(self)


class Register(Protocol):
    """The callable a registration hook receives."""

    def __call__(
        self,
        name: str,
        factory: Callable[[Any, RunContext], Any],
        config: type | None = None,
        description: str = "",
    ) -> None: ...


@dataclass(frozen=True)
class Entry:
    """One registered implementation."""

    kind: str
    name: str
    factory: Callable[[Any, RunContext], Any]
    config: type
    description: str
    provider: str  # plugin (module) that registered it
    distribution: str
    version: str


class Registry:
    """The implementations of one kind, by name."""

    def __init__(self, kind: str) -> None:
        self.kind = kind
        self._entries: dict[str, Entry] = {}

    def add(self, entry: Entry) -> None:
        if not NAME_RE.match(entry.name):
            raise PluginError(
                f"{entry.provider}: {self.kind} name {entry.name!r} must match {NAME_RE.pattern}"
            )
        old = self._entries.get(entry.name)
        if old is not None:
            raise PluginError(
                f"{self.kind} {entry.name!r} is registered twice: by {old.provider} "
                f"({old.distribution}) and by {entry.provider} ({entry.distribution})"
            )
        if not (dataclasses.is_dataclass(entry.config) and isinstance(entry.config, type)):
            raise PluginError(f"{entry.provider}: config of {entry.name!r} must be a dataclass")
        self._entries[entry.name] = entry

    def remove_provider(self, provider: str) -> None:
        """Forget everything ``provider`` registered (used when a plugin fails to load)."""
        self._entries = {n: e for n, e in self._entries.items() if e.provider != provider}

    def names(self) -> list[str]:
        return sorted(self._entries)

    def entries(self) -> list[Entry]:
        return [self._entries[n] for n in self.names()]

    def get(self, name: str) -> Entry:
        try:
            return self._entries[name]
        except KeyError:
            raise ConfigError(
                f"unknown {KINDS.get(self.kind, self.kind)} {name!r}; "
                f"available: {', '.join(self.names()) or '(none)'}"
            ) from None

    def params(self, name: str, values: Mapping[str, Any] | Params | None = None) -> Any:
        """The params dataclass of ``name`` hydrated from ``values`` (plain config data):
        unknown keys refused, types converted and checked as Hydra does, nested params
        built, declared ranges checked, the key named. An instance of the params
        dataclass is taken as it is."""
        entry = self.get(name)
        if isinstance(values, Params):
            if not isinstance(values, entry.config):
                raise ConfigError(
                    f"{name!r} takes {entry.config.__name__}, not {type(values).__name__}"
                )
            return values
        values = dict(values or {})
        values.pop("name", None)
        known = {f.name for f in dataclasses.fields(entry.config)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ConfigError(
                f"{KINDS.get(self.kind, self.kind)} {name!r} has no parameter "
                f"{', '.join(unknown)}; known: {', '.join(sorted(known - {'name'}))}"
            )
        if "name" in known:
            values["name"] = name
        return typed_params(entry.config, values, prefix=f"{KINDS.get(self.kind, self.kind)}.")

    def create(
        self, name: str, ctx: RunContext, values: Mapping[str, Any] | Params | None = None
    ) -> Any:
        """Build the implementation ``name`` for a run with params ``values`` (a mapping
        or the params dataclass itself); refuse what is not of the kind's protocol."""
        entry = self.get(name)
        made = entry.factory(self.params(name, values), ctx)
        check_kind(
            self.kind, made, f"{KINDS.get(self.kind, self.kind)} {name!r} ({entry.provider})"
        )
        return made


def check_kind(kind: str, value: object, who: str) -> None:
    """Raise a PluginError naming ``who`` when ``value`` is not of ``kind``'s protocol."""
    expected = KIND_PROTOCOLS.get(kind)
    if expected is None:
        return
    if isinstance(expected, type):
        ok = isinstance(value, expected)
        wanted = f"a {expected.__name__} (dough_framework.protocols)"
    else:
        ok = expected(value)
        wanted = "a callable"
    if not ok:
        raise PluginError(f"{who}: the factory returned {type(value).__name__}; expected {wanted}")
