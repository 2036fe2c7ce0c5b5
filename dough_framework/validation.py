"""Declared ranges of numeric parameters, checked when the params are built.

A params dataclass states each range beside its field with :func:`bounded`::

    @dataclass
    class PressParams:
        z_contact: float = 0.06
        gain: float = bounded(0.4, ge=0.0)

        def __post_init__(self) -> None:
            check_params(self)

:func:`check_params` walks a params dataclass (or a composed Hydra config of them, so
the message names the full key, e.g. ``sensor.camera.width``) and raises one
:class:`~dough_framework.errors.ConfigError` for the first value that is wrong: every
float (and every number of a list) must be finite, and within its declared bounds.
Fields without bounds are only checked for finiteness; ``bool`` is not a number here.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import math
import types
import typing
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from omegaconf import DictConfig, ListConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from dough_framework.errors import ConfigError

#: The key of the field metadata that holds a field's :class:`Bounds`.
BOUNDS = "dough_bounds"


@dataclass(frozen=True)
class Bounds:
    """The allowed values of a number (or of every number of a list)."""

    ge: float | None = None
    gt: float | None = None
    le: float | None = None
    lt: float | None = None
    length: int | None = None  # for a list: its required length

    def rule(self, integer: bool = False) -> str:
        """The rule as an error message states it, e.g. ``a finite number in (0, 1]``."""
        low = (
            f"[{self.ge:g}"
            if self.ge is not None
            else f"({self.gt:g}"
            if self.gt is not None
            else None
        )
        high = (
            f"{self.le:g}]"
            if self.le is not None
            else f"{self.lt:g})"
            if self.lt is not None
            else None
        )
        kind = "an integer" if integer else "a finite number"
        if low and high:
            return f"{kind} in {low}, {high}"
        if low:
            return f"{kind} {'>=' if low[0] == '[' else '>'} {low[1:]}"
        if high:
            return f"{kind} {'<=' if high[-1] == ']' else '<'} {high[:-1]}"
        return kind

    def allows(self, value: float) -> bool:
        """Whether the number ``value`` is finite and inside the bounds."""
        return (
            math.isfinite(value)
            and (self.ge is None or value >= self.ge)
            and (self.gt is None or value > self.gt)
            and (self.le is None or value <= self.le)
            and (self.lt is None or value < self.lt)
        )


FINITE = Bounds()


def bounded(
    default: Any = dataclasses.MISSING,
    *,
    factory: Callable[[], Any] | None = None,
    ge: float | None = None,
    gt: float | None = None,
    le: float | None = None,
    lt: float | None = None,
    length: int | None = None,
) -> Any:
    """A dataclass field with a default (or a default ``factory``) and declared bounds."""
    metadata = {BOUNDS: Bounds(ge=ge, gt=gt, le=le, lt=lt, length=length)}
    if factory is not None:
        return dataclasses.field(default_factory=factory, metadata=metadata)
    return dataclasses.field(default=default, metadata=metadata)


def check_params(params: Any, prefix: str = "") -> None:
    """Raise :class:`ConfigError` for the first number of ``params`` (a params dataclass,
    or a composed config whose nodes are typed by them) that is not finite or outside its
    field's bounds; keys are named ``prefix`` + the field path."""
    if isinstance(params, DictConfig):
        kind = OmegaConf.get_type(params)
        items: list[tuple[str, Any]] = [
            (str(k), params[k]) for k in params if not OmegaConf.is_missing(params, k)
        ]
    elif dataclasses.is_dataclass(params) and not isinstance(params, type):
        kind = type(params)
        items = [(f.name, getattr(params, f.name)) for f in dataclasses.fields(params)]
    else:
        return
    fields = (
        {f.name: f for f in dataclasses.fields(kind)}
        if isinstance(kind, type) and dataclasses.is_dataclass(kind)
        else {}
    )
    for name, value in items:
        key = f"{prefix}{name}"
        declared = fields[name].metadata.get(BOUNDS) if name in fields else None
        if isinstance(value, DictConfig) or (
            dataclasses.is_dataclass(value) and not isinstance(value, type)
        ):
            check_params(value, f"{key}.")
        elif not isinstance(value, Mapping):  # a plain dict is checked when it is built
            _check_value(key, value, declared or FINITE)


def _check_value(key: str, value: Any, bounds: Bounds) -> None:
    if isinstance(value, (list, tuple, ListConfig)):
        if bounds.length is not None and len(value) != bounds.length:
            raise ConfigError(
                f"{key} has {len(value)} values; it needs {bounds.length} numbers "
                f"(e.g. {key}=[...])"
            )
        for i, item in enumerate(value):
            _check_value(f"{key}[{i}]", item, bounds)
        return
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return
    if not bounds.allows(value):
        raise ConfigError(
            f"{key} = {value!r} is not allowed: it must be {bounds.rule(isinstance(value, int))}"
        )


def typed_params(schema: type, values: Mapping[str, Any], prefix: str = "") -> Any:
    """``values`` (plain data, e.g. parsed from the command line) as the params
    dataclass ``schema``: types converted and checked as Hydra does, unknown keys
    refused, numbers checked; one :class:`ConfigError` naming ``prefix`` + the key.

    Values that already have their fields' types (what Hydra composed against the same
    schemas) are built directly, ~100x faster; anything else, and every error, takes
    OmegaConf's path, which converts and names the key."""
    direct = _direct(schema, values)
    if direct is not None:
        return direct
    return OmegaConf.to_object(typed_node(OmegaConf.structured(schema), values, prefix))


@functools.cache
def _hints(schema: type) -> dict[str, Any]:
    return typing.get_type_hints(schema)


def _matches(hint: Any, value: Any) -> bool:
    """Whether ``value`` already has the type ``hint`` (no conversion needed)."""
    if hint is Any:
        return True
    if hint is float:
        return isinstance(value, float)
    if hint in (int, str, bool):
        return type(value) is hint
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (types.UnionType, typing.Union):
        return any(_matches(a, value) for a in args)
    if hint is type(None):
        return value is None
    if origin is list:
        return isinstance(value, list) and all(_matches(args[0], v) for v in value)
    if origin is dict:
        return isinstance(value, dict) and all(
            _matches(args[0], k) and _matches(args[1], v) for k, v in value.items()
        )
    return False


def _direct(schema: type, values: Mapping[str, Any]) -> Any:
    """``schema(**values)`` with nested params built the same way, or None when a value
    is not already of its field's type (or the params refuse it)."""
    hints = _hints(schema)
    known = {f.name for f in dataclasses.fields(schema)}
    kwargs: dict[str, Any] = {}
    for key, value in values.items():
        if key not in known:
            return None
        hint = hints[key]
        if isinstance(hint, type) and dataclasses.is_dataclass(hint) and isinstance(value, Mapping):
            value = _direct(hint, value)
            if value is None:
                return None
        elif not _matches(hint, value):
            return None
        kwargs[key] = copy.deepcopy(value) if isinstance(value, list | dict) else value
    try:
        return schema(**kwargs)
    except ConfigError:  # the slow path names the full key
        return None


def typed_node(schema: DictConfig, values: Mapping[str, Any], prefix: str = "") -> DictConfig:
    """``values`` merged into the structured config ``schema`` and checked (types,
    unknown keys, declared ranges); one :class:`ConfigError` naming the key otherwise."""
    try:
        node = OmegaConf.merge(schema, dict(values))
    except OmegaConfBaseException as exc:
        key = getattr(exc, "full_key", None)
        what = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        label = f"{prefix}{key}" if key else prefix.rstrip(". ")
        raise ConfigError(f"{label}: {what}" if label else what) from None
    assert isinstance(node, DictConfig)
    check_params(node, prefix)
    return node
