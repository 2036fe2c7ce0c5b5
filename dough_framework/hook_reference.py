"""The hook reference page (docs/HOOKS.md), generated from ``hookspecs.py``.

``python -m dough_framework.hook_reference > docs/HOOKS.md`` rewrites it; a test checks
that the page in the repository is what this module renders, so it cannot go stale.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable

from dough_framework import hookspecs, protocols


def _hooks() -> list[tuple[str, Callable[..., object]]]:
    """The hookspecs in the order the module defines them."""
    found = [
        (name, fn)
        for name, fn in vars(hookspecs).items()
        if name.startswith("dough_") and inspect.isfunction(fn)
    ]
    return sorted(found, key=lambda item: item[1].__code__.co_firstlineno)


def _kind(fn: Callable[..., object]) -> str:
    opts = getattr(fn, f"{hookspecs.PROJECT}_spec", {}) or {}
    if opts.get("firstresult"):
        return "interception: the first non-None result wins"
    if fn.__name__.startswith("dough_register_"):
        return "registration: once per plugin manager"
    return "broadcast: every implementation is called, results ignored"


def _protocols() -> list[tuple[str, type]]:
    return [
        (name, obj)
        for name, obj in vars(protocols).items()
        if inspect.isclass(obj) and obj.__module__ == protocols.__name__
    ]


def render() -> str:
    """The whole page as Markdown."""
    lines = [
        "# Hook reference",
        "",
        "Generated from `dough_framework/hookspecs.py` and `dough_framework/protocols.py` by",
        "`python -m dough_framework.hook_reference > docs/HOOKS.md`; do not edit by hand.",
        "",
        "## The order of a run",
        "",
        inspect.cleandoc(hookspecs.__doc__ or ""),
        "",
        "## Hooks",
        "",
    ]
    for name, fn in _hooks():
        signature = str(inspect.signature(fn)).replace("'", "")
        lines += [
            f"### `{name}{signature}`",
            "",
            f"*{_kind(fn)}*",
            "",
            inspect.cleandoc(fn.__doc__ or ""),
            "",
        ]
    lines += ["## What factories return (`dough_framework.protocols`)", ""]
    for name, cls in _protocols():
        lines += [f"### `{name}`", "", inspect.cleandoc(cls.__doc__ or ""), ""]
        for member, value in vars(cls).items():
            if inspect.isfunction(value) and not member.startswith("_") or member == "__call__":
                signature = str(inspect.signature(value)).replace("'", "")
                doc = inspect.cleandoc(value.__doc__ or "")
                lines += [f"- `{member}{signature}`" + (f": {doc}" if doc else "")]
        lines.append("")
    return "\n".join(lines).rstrip() + "\n"


if __name__ == "__main__":
    print(render(), end="")
