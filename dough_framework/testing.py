"""Test helpers for plugin authors: short sim episodes, replays and conformance checks.

Use it as a pytest plugin (``pytest_plugins = ["dough_framework.testing"]`` in a
``conftest.py``) for the fixtures, or call the functions directly::

    def test_my_start_point(dough_episode):
        result = dough_episode(["start_point=my_start", "max_rolls=3"], my_plugin_module)
        assert result.stop_reason == "max rolls"

    def test_my_start_point_conforms(dough_pm):
        check_plugin(dough_pm(my_plugin_module), "start_points", "my_start")

:func:`check_plugin` runs the same checks the built-ins pass (``tests/test_conformance.py``):
a Hydra-friendly params dataclass, a factory that returns its kind's protocol, and for
policies answers of the right type on real observations of the simulated rig, finite,
inside the workspace box, and the same for the same seed.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
import weakref
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, cast

import pytest
from omegaconf import OmegaConf

from dough_framework import hookimpl
from dough_framework.kernel import RunResult, run_episode
from dough_framework.plugin_manager import DoughPluginManager, build_plugin_manager
from dough_framework.registry import KINDS
from dough_framework.types import Observation, Plan, StartChoice, Target

#: Overrides of a quick episode: the small camera, no files written.
QUICK = ["+resolution=qvga", "observers=[]"]
#: The sample observations of each plugin manager (one short run serves every check).
_SAMPLES: weakref.WeakKeyDictionary[DoughPluginManager, list[tuple[Observation, Target]]] = (
    weakref.WeakKeyDictionary()
)


def plugin_manager(*plugins: object) -> DoughPluginManager:
    """A plugin manager with the built-ins, installed plugins and ``plugins`` (modules or
    objects); load warnings become errors, so a broken plugin fails the test."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        pm = build_plugin_manager(extra=plugins)
    mine = [w for w in pm.load_warnings if "extra:" in w]
    if mine:
        raise AssertionError("; ".join(mine))
    return pm


def episode(
    pm: DoughPluginManager, overrides: list[str], output_dir: Path, quick: bool = True
) -> RunResult:
    """One run of the simulated rig with ``overrides`` (Hydra syntax) into ``output_dir``."""
    from dough_framework.app import compose_config

    config = compose_config([*(QUICK if quick else []), *overrides], pm)
    return run_episode(config, output_dir, pm)


class _Observations:
    def __init__(self) -> None:
        self.seen: list[tuple[Observation, Target]] = []

    @hookimpl
    def dough_after_evaluate(self, observation: Observation, metrics: Any, target: Target) -> None:
        self.seen.append((observation, target))


def observations(
    pm: DoughPluginManager, output_dir: Path, rolls: int = 2, overrides: tuple[str, ...] = ()
) -> list[tuple[Observation, Target]]:
    """Real observations of the simulated rig (and the target), one per iteration of a
    short heuristic run: the inputs a policy sees."""
    spy = _Observations()
    pm.register(spy)
    try:
        episode(pm, [f"max_rolls={rolls}", *overrides], output_dir)
    finally:
        pm.unregister(spy)
    return spy.seen


def _finite(values: Any) -> bool:
    return all(math.isfinite(float(v)) for v in values)


def _check_answer(kind: str, answer: Any, who: str) -> None:
    expected: dict[str, tuple[type, ...]] = {
        "start_points": (StartChoice,),
        "end_points": (tuple,),
        "shrink": (Plan,),
        "policies": (Plan,),
    }
    if answer is None:
        return
    if not isinstance(answer, expected[kind]):
        raise AssertionError(f"{who} answered {type(answer).__name__}; expected {expected[kind]}")
    if isinstance(answer, StartChoice):
        assert _finite(answer.point), f"{who}: start point {answer.point} is not finite"
    elif isinstance(answer, Plan):
        stroke = answer.stroke
        assert _finite((*stroke.start, *stroke.end, stroke.yaw)), f"{who}: stroke not finite"
    else:
        xy: tuple[Any, ...] = tuple(cast(tuple[Any, ...], answer))
        assert len(xy) == 2 and _finite(xy), f"{who}: end point {answer} is not an xy"


def check_plugin(
    pm: DoughPluginManager,
    kind: str,
    name: str,
    values: dict[str, Any] | None = None,
    workdir: Path | None = None,
) -> None:
    """Raise AssertionError when plugin ``name`` of ``kind`` breaks the contract.

    Every kind: a params dataclass whose first field is ``name`` and that Hydra can
    store; a factory that returns the kind's
    protocol. Policies (start points, end points, shrink, whole-plan policies):
    answers of the right type on real observations, finite, strokes inside the
    workspace box, and the same answers from two instances built with the same seed.
    """
    entry = pm.registry(kind).get(name)
    fields = dataclasses.fields(entry.config)
    assert fields and fields[0].name == "name", f"{name}: the params' first field must be name"
    OmegaConf.structured(entry.config(name=name))  # raises when Hydra cannot store it
    if kind not in ("start_points", "end_points", "shrink", "policies"):
        return
    if workdir is None:
        raise ValueError("check_plugin needs a workdir for the sample run of a policy")
    section = {**(values or {}), "name": name}
    if pm not in _SAMPLES:
        _SAMPLES[pm] = observations(pm, workdir / "samples")
    samples = _SAMPLES[pm]
    assert samples, "the sample run produced no observation"
    from dough_framework.app import compose_config

    config = {**compose_config(QUICK, pm), KINDS[kind]: section}
    answers = []
    for seed in (0, 0):
        ctx = pm.context(config, seed, workdir).without_devices()
        made = ctx.create(kind, section)
        one = []
        for obs, target in samples:
            answer = _call(kind, made, obs, target, ctx)
            _check_answer(kind, answer, f"{KINDS[kind]} {name!r}")
            if isinstance(answer, Plan):
                for label, (x, y, z) in (
                    ("start", answer.stroke.start),
                    ("end", answer.stroke.end),
                ):
                    why = ctx.run.workspace.violation(x, y, z)
                    assert why is None, f"{name}: stroke {label} {why}"
            one.append(answer)
        answers.append(one)
    assert answers[0] == answers[1], f"{name}: the same seed gave different answers"


def _call(kind: str, made: Any, obs: Observation, target: Target, ctx: Any) -> Any:
    if kind == "start_points":
        return made(obs, target)
    if kind == "end_points":
        x, y, z = (float(v) for v in obs.cloud[:, :3].mean(axis=0))
        start = StartChoice(point=(x, y, z))
        return made(obs, target, start)
    if kind == "shrink":
        return made(obs, target, ctx.run.press.z_for)
    return made.plan(obs, target, ())


# ------------------------------------------------------------------ pytest fixtures


@pytest.fixture
def dough_pm() -> Callable[..., DoughPluginManager]:
    """``dough_pm(*plugins)``: a plugin manager with ``plugins`` added (see
    :func:`plugin_manager`)."""
    return plugin_manager


@pytest.fixture
def dough_episode(tmp_path: Path) -> Callable[..., RunResult]:
    """``dough_episode(overrides, *plugins)``: a quick simulated run with ``plugins``."""
    count = iter(range(1_000_000))

    def run(overrides: list[str], *plugins: object) -> RunResult:
        return episode(plugin_manager(*plugins), overrides, tmp_path / f"run{next(count)}")

    return run


@pytest.fixture
def dough_replay(tmp_path: Path) -> Iterator[Callable[..., Any]]:
    """``dough_replay(recording, *plugins)``: re-plan a recording with ``plugins`` loaded
    and return the report (``report.divergences`` empty when nothing changed)."""
    from dough_framework.workflows.replay import check_replay

    def replay(recording: Path, *plugins: object) -> Any:
        return check_replay(Path(recording), plugin_manager(*plugins))

    yield replay
