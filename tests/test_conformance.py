"""Every built-in plugin passes the conformance checks plugin authors run on theirs
(``dough_framework.testing.check_plugin``)."""

from __future__ import annotations

from pathlib import Path

import pytest

from dough_framework.plugin_manager import DoughPluginManager
from dough_framework.testing import check_plugin, plugin_manager

PM: DoughPluginManager = plugin_manager()
BUILTIN = [
    (kind, entry.name)
    for kind in PM.registries
    for entry in PM.registry(kind).entries()
    if entry.distribution == "dough-framework"
]


@pytest.mark.parametrize(("kind", "name"), BUILTIN, ids=[f"{k}:{n}" for k, n in BUILTIN])
def test_builtin_plugin_conforms(kind: str, name: str, tmp_path: Path) -> None:
    check_plugin(PM, kind, name, workdir=tmp_path)


def test_a_policy_that_answers_the_wrong_type_fails_the_check(tmp_path: Path) -> None:
    from dough_framework import hookimpl

    class Bad:
        @hookimpl
        def dough_register_start_points(self, register):  # type: ignore[no-untyped-def]
            register("bad_start", lambda params, ctx: lambda obs, target: (0.1, 0.0, 0.01))

    with pytest.raises(AssertionError, match="bad_start.*tuple"):
        check_plugin(plugin_manager(Bad()), "start_points", "bad_start", workdir=tmp_path)
