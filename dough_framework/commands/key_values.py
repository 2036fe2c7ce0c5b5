"""``KEY=VALUE`` options whose values are YAML scalars (a number, true / false, null, a
short list), as ``dough perceive -p`` and ``dough calibrate --set`` take them."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import yaml

from dough_framework.errors import ConfigError


def key_values(items: Sequence[str], option: str) -> dict[str, Any]:
    """``items`` (each ``KEY=VALUE``) as keys and parsed values; ``option`` names the
    flag in the errors."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, text = (part.strip() for part in item.partition("="))
        if not sep or not key:
            raise ConfigError(f"{option} {item!r} must be KEY=VALUE")
        try:
            out[key] = yaml.safe_load(text)
        except yaml.YAMLError:
            raise ConfigError(
                f"{option} {key}: {text!r} is not a value (a number, true/false, null, [a, b])"
            ) from None
    return out
