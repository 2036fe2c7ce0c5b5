"""A start, end or shrink policy that returns the wrong type is named, with the type
expected, in one PluginError (exit 2 from ``dough run``), not a traceback deep inside
the planner."""

from __future__ import annotations

import re
import types
import warnings
from pathlib import Path
from typing import Any

import pytest

from dough_framework import cli, hookimpl
from dough_framework.app import compose_config
from dough_framework.errors import PluginError
from dough_framework.kernel import run_episode
from dough_framework.plugin_manager import DoughPluginManager, build_plugin_manager
from dough_framework.registry import Params, Register
from dough_framework.types import Observation, StartChoice, Target

SMALL = ["observers=[]", "+resolution=qvga", "max_rolls=1"]


def _start(obs: Observation, target: Target) -> Any:
    return (0.17, 0.0, 0.01)  # the point alone, not a StartChoice


def _end(obs: Observation, target: Target, start: StartChoice) -> Any:
    return "north"


def _shrink(obs: Observation, target: Target, z_for: Any) -> Any:
    return {"kind": "shrink_side"}


def _module() -> types.ModuleType:
    """A third-party plugin whose policies return the wrong types."""
    module = types.ModuleType("misbehaving_plugin")

    def register(kind: str, name: str, policy: Any) -> Any:
        @hookimpl
        def hook(register: Register) -> None:
            register(name, lambda params, ctx: policy, config=Params)

        hook.__name__ = f"dough_register_{kind}"
        return hook

    module.dough_register_start_points = register("start_points", "tuple_start", _start)  # type: ignore[attr-defined]
    module.dough_register_end_points = register("end_points", "word_end", _end)  # type: ignore[attr-defined]
    module.dough_register_shrink = register("shrink", "dict_shrink", _shrink)  # type: ignore[attr-defined]
    return module


@pytest.fixture(scope="module")
def pm() -> DoughPluginManager:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return build_plugin_manager(extra=(_module(),))


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (["start_point=tuple_start"], "start_point 'tuple_start' returned tuple"),
        (["end_point=word_end"], "end_point 'word_end' returned str 'north'; expected (x, y)"),
        (["shrink=dict_shrink"], "shrink 'dict_shrink' returned dict"),
    ],
)
def test_a_policy_returning_the_wrong_type_is_named(
    overrides: list[str], message: str, pm: DoughPluginManager, tmp_path: Path
) -> None:
    config = compose_config([*SMALL, *overrides], pm)
    with pytest.raises(PluginError, match=re.escape(message)) as err:
        run_episode(config, tmp_path, pm)
    expected = {
        "start_point": "expected StartChoice or None",
        "end_point": "two finite numbers (m), or None",
        "shrink": "expected Plan or None",
    }
    assert expected[overrides[0].split("=")[0]] in str(err.value)
    assert "\n" not in str(err.value)


def test_the_builtin_policies_pass_the_checks(pm: DoughPluginManager, tmp_path: Path) -> None:
    result = run_episode(compose_config(SMALL, pm), tmp_path, pm)
    assert result.stop_reason == "max rolls" and result.records[0].plan is not None


PLUGIN_FILE = """
from dough_framework import cli, hookimpl
from dough_framework.registry import Params


def start(obs, target):
    return (0.17, 0.0, 0.01)


@hookimpl
def dough_register_start_points(register):
    register("tuple_start", lambda params, ctx: start, config=Params)
"""


def test_dough_run_names_the_plugin_in_one_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = tmp_path / "plugins"
    folder.mkdir()
    (folder / "tuple_start.py").write_text(PLUGIN_FILE)
    monkeypatch.setenv("DOUGH_PLUGIN_DIR", str(folder))
    argv = ["run", *SMALL, "start_point=tuple_start", f"hydra.run.dir={tmp_path / 'run'}"]
    with pytest.raises(SystemExit) as done:
        cli.main(argv)
    err = [line for line in capsys.readouterr().err.splitlines() if "warning:" not in line]
    assert done.value.code == 2
    assert len(err) == 1 and "start_point 'tuple_start' returned tuple" in err[0], err
