"""The order of hook calls in a run is the one hookspecs.py documents (a spy plugin)."""

from __future__ import annotations

import re
import warnings
from pathlib import Path
from typing import Any

from dough_framework import hookimpl, hookspecs
from dough_framework.app import compose_config
from dough_framework.kernel import run_episode
from dough_framework.plugin_manager import build_plugin_manager

#: The run's hooks in the order the module docstring of hookspecs.py lists them.
OBSERVED = [
    "dough_configure",
    "dough_after_capture",
    "dough_run_start",
    "dough_after_evaluate",
    "dough_should_stop",
    "dough_after_plan",
    "dough_veto_stroke",
    "dough_after_roll",
    "dough_iteration_end",
    "dough_run_end",
]


class Spy:
    """Implements every loop hook and notes each call with its iteration."""

    def __init__(self) -> None:
        self.calls: list[str] = []

    def _note(self, name: str) -> None:
        self.calls.append(name)

    @hookimpl
    def dough_configure(self, config: dict[str, Any]) -> None:
        self._note("dough_configure")

    @hookimpl
    def dough_run_start(self, ctx: Any, target: Any) -> None:
        self._note("dough_run_start")

    @hookimpl
    def dough_after_capture(self, frame: Any, ctx: Any) -> None:
        self._note("dough_after_capture")

    @hookimpl
    def dough_after_evaluate(self, observation: Any, metrics: Any, target: Any, ctx: Any) -> None:
        self._note("dough_after_evaluate")

    @hookimpl(tryfirst=True)
    def dough_should_stop(self, record: Any, observation: Any, ctx: Any) -> None:
        assert record.plan is None  # stop checks come before planning
        self._note("dough_should_stop")

    @hookimpl
    def dough_after_plan(self, record: Any, ctx: Any) -> None:
        assert record.plan is not None and record.roll is None
        self._note("dough_after_plan")

    @hookimpl(tryfirst=True)
    def dough_veto_stroke(self, stroke: Any, ctx: Any) -> None:
        self._note("dough_veto_stroke")

    @hookimpl
    def dough_after_roll(self, record: Any, result: Any, ctx: Any) -> None:
        assert record.roll is result
        self._note("dough_after_roll")

    @hookimpl
    def dough_iteration_end(self, record: Any, ctx: Any) -> None:
        self._note("dough_iteration_end")

    @hookimpl
    def dough_run_end(self, ctx: Any, records: Any, stop_reason: str) -> None:
        self._note("dough_run_end")


def test_a_run_calls_the_hooks_in_the_documented_order(tmp_path: Path) -> None:
    spy = Spy()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        pm = build_plugin_manager(extra=(spy,))
    config = compose_config(["observers=[]", "max_rolls=2", "+resolution=qvga"], pm)
    result = run_episode(config, tmp_path, pm)
    assert result.stop_reason == "max rolls"
    once = ("dough_configure", "dough_run_start", "dough_run_end")
    rolling = [h for h in OBSERVED if h not in once]  # an iteration that rolls
    first = ["dough_after_capture", "dough_run_start", *rolling[1:]]
    last = ["dough_after_capture", "dough_after_evaluate", "dough_iteration_end"]
    assert spy.calls == ["dough_configure", *first, *rolling, *last, "dough_run_end"]


def test_the_documented_order_names_every_loop_hook() -> None:
    doc = hookspecs.__doc__ or ""
    named = [h for h in re.findall(r"dough_\w+", doc) if callable(getattr(hookspecs, h, None))]
    assert sorted(set(named)) == sorted(OBSERVED)
    for hook in OBSERVED:
        assert hasattr(hookspecs, hook), hook
    assert [h for h in named if h in OBSERVED] == [h for h in OBSERVED if h in named], (
        "the module docstring lists the hooks out of order"
    )


def test_the_hook_reference_page_is_current() -> None:
    from dough_framework.hook_reference import render

    page = Path(__file__).resolve().parents[1] / "docs" / "HOOKS.md"
    assert page.read_text() == render(), (
        "docs/HOOKS.md is stale: python -m dough_framework.hook_reference > docs/HOOKS.md"
    )
