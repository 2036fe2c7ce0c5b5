"""Plugin loading: hookspec docs, registries, broken and misspelled plugins."""

from __future__ import annotations

import inspect
import textwrap
import warnings
from dataclasses import dataclass
from pathlib import Path

import pytest

from dough_framework import hookimpl, hookspecs
from dough_framework.errors import ConfigError, PluginError
from dough_framework.plugin_manager import DEFAULT_PLUGINS, build_plugin_manager
from dough_framework.registry import Entry, Params, Registry


def test_every_hookspec_is_documented() -> None:
    specs = [
        (name, fn)
        for name, fn in inspect.getmembers(hookspecs, inspect.isfunction)
        if name.startswith("dough_")
    ]
    assert len(specs) >= 15
    for name, fn in specs:
        doc = inspect.getdoc(fn) or ""
        assert len(doc.split()) >= 8, f"hookspec {name} needs a docstring saying when and what"


def test_builtins_load_without_warnings() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        pm = build_plugin_manager()
    assert pm.load_warnings == []
    for module in DEFAULT_PLUGINS:
        assert pm.get_plugin(module) is not None, module
    names = {kind: set(reg.names()) for kind, reg in pm.registries.items()}
    assert {"centroid_2d", "centroid_3d", "highest_point", "dcd"} <= names["start_points"]
    assert {"target", "current"} <= names["end_points"]
    assert {"disabled", "forward", "side"} <= names["shrink"]
    assert {"sim", "replay"} <= names["sensors"]
    assert {"sim", "replay"} <= names["actuators"]


@dataclass
class _P(Params):
    k: int = 3


def _entry(name: str, provider: str = "a") -> Entry:
    return Entry("start_points", name, lambda p, c: p, _P, "", provider, f"dist-{provider}", "1")


def test_registry_rejects_bad_and_duplicate_names() -> None:
    reg = Registry("start_points")
    with pytest.raises(PluginError, match="must match"):
        reg.add(_entry("Bad-Name"))
    reg.add(_entry("good"))
    with pytest.raises(PluginError, match="dist-a.*dist-b"):
        reg.add(_entry("good", provider="b"))


def test_registry_unknown_name_and_param_are_named() -> None:
    reg = Registry("start_points")
    reg.add(_entry("alpha"))
    reg.add(_entry("beta"))
    with pytest.raises(ConfigError, match="available: alpha, beta"):
        reg.get("gamma")
    with pytest.raises(ConfigError, match="no parameter kk"):
        reg.params("alpha", {"kk": 1})
    assert reg.params("alpha", {"k": 5}).k == 5


def _write(folder: Path, name: str, body: str) -> None:
    (folder / f"{name}.py").write_text(textwrap.dedent(body))


def test_local_folder_broken_and_misspelled_plugins_are_reported(tmp_path: Path) -> None:
    _write(tmp_path, "broken", "import no_such_module_anywhere\n")
    _write(
        tmp_path,
        "typo",
        """
        from dough_framework import hookimpl

        @hookimpl
        def dough_after_rol(record, result, ctx):
            pass
        """,
    )
    _write(
        tmp_path,
        "good",
        """
        from dough_framework import hookimpl

        @hookimpl
        def dough_register_end_points(register):
            register("straight_ahead", lambda params, ctx: None)
        """,
    )
    with warnings.catch_warnings(record=True):
        warnings.simplefilter("always")
        pm = build_plugin_manager(plugin_dir=tmp_path)
    text = "\n".join(pm.load_warnings)
    assert "local:broken" in text and "no_such_module_anywhere" in text
    assert "local:typo" in text and "dough_after_rol" in text
    assert "straight_ahead" in pm.registry("end_points").names()
    assert "highest_point" in pm.registry("start_points").names()  # the rest keeps working


def test_duplicate_name_from_a_plugin_is_reported_not_fatal() -> None:
    class Dup:
        @hookimpl
        def dough_register_start_points(self, register):  # type: ignore[no-untyped-def]
            register("highest_point", lambda params, ctx: None)

    with warnings.catch_warnings(record=True):
        warnings.simplefilter("always")
        pm = build_plugin_manager(extra=(Dup(),))
    assert any("registered twice" in w for w in pm.load_warnings)
    entry = pm.registry("start_points").get("highest_point")
    assert entry.provider.endswith("highest_point")
