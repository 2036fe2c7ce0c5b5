"""The plugin contract: what the kernel guarantees plugins, and what it refuses them."""

from __future__ import annotations

import dataclasses
import gc
import types
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pytest

from dough_framework import hookimpl
from dough_framework.app import compose_config
from dough_framework.context import RunContext
from dough_framework.errors import DoughError, HardwareError, PluginError
from dough_framework.kernel import run_episode
from dough_framework.plugin_manager import DoughPluginManager, build_plugin_manager
from dough_framework.registry import Params
from dough_framework.sim.world import SimWorld
from dough_framework.types import IterationRecord, Observation, Plan, RollResult, Stroke, Target

QUICK = ["observers=[]", "+resolution=qvga"]


def _pm(*extra: object) -> DoughPluginManager:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return build_plugin_manager(extra=extra)


def _config(pm: DoughPluginManager, *overrides: str) -> dict[str, Any]:
    return compose_config([*QUICK, *overrides], pm)


class Ends:
    """Notes every complete record and the run's end."""

    def __init__(self) -> None:
        self.records: list[IterationRecord] = []
        self.ended: list[str] = []
        self.configs: list[int] = []

    @hookimpl
    def dough_configure(self, config: dict[str, Any]) -> None:
        self.configs.append(int(config["seed"]))

    @hookimpl
    def dough_iteration_end(self, record: IterationRecord, ctx: RunContext) -> None:
        self.records.append(record)

    @hookimpl
    def dough_run_end(
        self, ctx: RunContext, records: list[IterationRecord], stop_reason: str
    ) -> None:
        self.ended.append(stop_reason)


# ------------------------------------------------------------------ loading


def test_a_plugin_with_a_misspelled_hook_registers_nothing() -> None:
    bad = types.ModuleType("typo_plugin")
    exec(
        "from dough_framework import hookimpl\n"
        "@hookimpl\n"
        "def dough_register_start_points(register):\n"
        "    register('typo_start', lambda params, ctx: None)\n"
        "@hookimpl\n"
        "def dough_after_rol(record, result, ctx):\n"
        "    pass\n",
        bad.__dict__,
    )
    pm = _pm(bad)
    assert "typo_start" not in pm.registry("start_points").names()
    assert any("dough_after_rol" in w and "typo_plugin" in w for w in pm.load_warnings)
    assert pm.get_plugin("extra:0:typo_plugin") is None


class _WrongType:
    @hookimpl
    def dough_register_sensors(self, register: Any) -> None:
        register("not_a_sensor", lambda params, ctx: (1, 2))


def test_a_factory_that_returns_the_wrong_kind_is_named(tmp_path: Path) -> None:
    pm = _pm(_WrongType())
    ctx = pm.context({}, 0, tmp_path)
    with pytest.raises(PluginError, match=r"sensor 'not_a_sensor'.*tuple.*expected a Sensor"):
        ctx.create("sensors", {"name": "not_a_sensor"})


# ------------------------------------------------------------------ teardown


class _BadCloseSensor:
    """The sim sensor, whose close() raises."""

    @hookimpl
    def dough_register_sensors(self, register: Any) -> None:
        def make(params: Params, ctx: RunContext) -> Any:
            inner = ctx.create("sensors", {"name": "sim"})

            class Sensor:
                def capture(self) -> Any:
                    return inner.capture()

                def close(self) -> None:
                    raise HardwareError("the camera fell off")

            return Sensor()

        register("bad_close", make)


def test_teardown_finishes_when_a_device_close_raises(tmp_path: Path) -> None:
    ends = Ends()
    pm = _pm(ends, _BadCloseSensor())
    config = _config(pm, "max_rolls=1")
    config["sensor"] = {"name": "bad_close"}
    config["observers"] = {"recorder": {"name": "recorder"}}
    with pytest.raises(HardwareError, match="fell off"):
        run_episode(config, tmp_path, pm)
    assert ends.ended == ["max rolls"]
    assert pm.get_plugin("observer:recorder") is None  # unregistered all the same
    from dough_framework.recording.reader import read_recording

    rec = read_recording(tmp_path / "recording.mcap")
    assert rec.complete and len(rec.records) == 2


def test_configure_is_called_once_per_run_with_that_run_only(tmp_path: Path) -> None:
    ends = Ends()
    pm = _pm(ends)
    run_episode(_config(pm, "max_rolls=0", "seed=3"), tmp_path / "a", pm)
    run_episode(_config(pm, "max_rolls=0", "seed=4"), tmp_path / "b", pm)
    assert ends.configs == [3, 4]
    late = Ends()
    pm.register(late)
    assert late.configs == []  # not historic: a late plugin gets no earlier run's config


# ------------------------------------------------------------------ records


class _FailingArm:
    @hookimpl
    def dough_register_actuators(self, register: Any) -> None:
        def make(params: Params, ctx: RunContext) -> Any:
            class Arm:
                def now(self) -> float:
                    return 0.0

                def execute(self, stroke: Stroke) -> RollResult:
                    raise HardwareError("servo overload")

                def close(self) -> None:
                    pass

            return Arm()

        register("failing", make)


def test_an_actuator_failure_reaches_the_records_hook(tmp_path: Path) -> None:
    ends = Ends()
    pm = _pm(ends, _FailingArm())
    config = _config(pm, "max_rolls=3")
    config["actuator"] = {"name": "failing"}
    result = run_episode(config, tmp_path, pm)
    assert result.stop_reason == "actuator failed: servo overload"
    assert ends.records == result.records
    last = ends.records[-1]
    assert last.stop_reason == result.stop_reason and last.error == "servo overload"
    assert last.plan is not None and last.roll is None


def test_records_are_frozen_and_complete(tmp_path: Path) -> None:
    ends = Ends()
    pm = _pm(ends)
    result = run_episode(_config(pm, "max_rolls=2"), tmp_path, pm)
    assert [r.iteration for r in ends.records] == [0, 1, 2]
    for r in ends.records[:-1]:
        assert r.metrics is not None and r.plan is not None and r.roll is not None and r.roll.ok
    assert ends.records[-1].plan is None and ends.records[-1].stop_reason == "max rolls"
    with pytest.raises(dataclasses.FrozenInstanceError):
        result.records[0].stop_reason = "changed"  # type: ignore[misc]


# ------------------------------------------------------------------ policies


class _Probe:
    """A policy that tries to reach the simulator through everything it was given."""

    seen: list[object] = []

    def __init__(self, ctx: RunContext) -> None:
        self.ctx = ctx
        self.history_lengths: list[int] = []

    def plan(
        self, observation: Observation, target: Target, history: Sequence[IterationRecord]
    ) -> Plan | None:
        self.history_lengths.append(len(history))
        _Probe.seen.append(self)
        return None


class _ProbePlugin:
    @hookimpl
    def dough_register_policies(self, register: Any) -> None:
        register("probe", lambda params, ctx: _Probe(ctx))


def _reachable(root: object, depth: int = 6) -> list[object]:
    """Objects reachable from ``root`` through attributes, closures and containers
    (modules and classes are not followed: they hold no run's objects)."""
    seen: dict[int, object] = {}
    frontier = [root]
    for _ in range(depth):
        nxt: list[object] = []
        for obj in frontier:
            if id(obj) in seen or isinstance(obj, types.ModuleType | type):
                continue
            seen[id(obj)] = obj
            nxt.extend(gc.get_referents(obj))
        frontier = nxt
    return list(seen.values())


def test_a_policy_cannot_reach_the_simulated_world(tmp_path: Path) -> None:
    pm = _pm(_ProbePlugin())
    result = run_episode(_config(pm, "policy=probe"), tmp_path, pm)
    assert result.stop_reason.startswith("no plan")
    probe = _Probe.seen[-1]
    assert isinstance(probe, _Probe) and probe.history_lengths == [0]
    with pytest.raises(PluginError, match="no device channel"):
        probe.ctx.devices  # noqa: B018
    with pytest.raises(DoughError):
        probe.ctx.create("sensors", {"name": "sim"})
    assert not any(isinstance(o, SimWorld) for o in _reachable(probe.ctx))


def test_the_heuristic_policy_is_the_default_and_gives_the_same_run(tmp_path: Path) -> None:
    pm = _pm()
    a = run_episode(_config(pm, "max_rolls=2"), tmp_path / "a", pm)
    b = run_episode(_config(pm, "max_rolls=2", "policy=heuristic"), tmp_path / "b", pm)
    assert [r.plan for r in a.records] == [r.plan for r in b.records]
    assert a.records[0].plan is not None


def test_the_example_packages_policy_runs_and_turns(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    src = Path(__file__).resolve().parents[1] / "examples" / "dough-example-plugin" / "src"
    monkeypatch.syspath_prepend(str(src))
    import dough_example_plugin

    pm = _pm(dough_example_plugin)
    assert "turning" in pm.registry("policies").names()
    result = run_episode(_config(pm, "policy=turning", "max_rolls=3"), tmp_path, pm)
    strokes = [r.plan.stroke for r in result.records if r.plan is not None]
    assert len(strokes) == 3 and result.stop_reason == "max rolls"
    yaws = [s.yaw for s in strokes]
    assert len(set(yaws)) == 3  # a new direction after every roll
