"""The kernel loop on the simulated rig: stop conditions, vetoes, interrupts, determinism."""

from __future__ import annotations

import re
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from dough_framework import hookimpl
from dough_framework.app import compose_config
from dough_framework.errors import ConfigError
from dough_framework.kernel import RunResult, run_episode
from dough_framework.plugin_manager import DoughPluginManager, build_plugin_manager
from dough_framework.types import Frame, IterationRecord, Observation, RollResult, Stroke

SMALL = ["observers=[]"]


def _pm(*extra: object) -> DoughPluginManager:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return build_plugin_manager(extra=extra)


def _run(tmp: Path, overrides: list[str], *extra: object) -> RunResult:
    pm = _pm(*extra)
    return run_episode(compose_config([*SMALL, *overrides], pm), tmp, pm)


def _signature(result: RunResult) -> list[tuple[Any, ...]]:
    rows = []
    for r in result.records:
        m = r.metrics
        rows.append(
            (
                r.iteration,
                r.time_s,
                None if m is None else (m.iou, m.iou_px, m.max_height, m.chamfer),
                None if r.plan is None else (r.plan.start, r.plan.end, r.plan.stroke),
                r.stop_reason,
            )
        )
    return rows


def test_short_run_records_every_iteration(tmp_path: Path) -> None:
    result = _run(tmp_path, ["max_rolls=3"])
    assert result.stop_reason == "max rolls"
    assert [r.iteration for r in result.records] == [0, 1, 2, 3]
    times = [r.time_s for r in result.records]
    assert all(b > a for a, b in zip(times, times[1:], strict=False))
    for r in result.records:
        assert r.metrics is not None and 0.0 <= r.metrics.iou <= 1.0
        assert r.metrics.max_height > 0.0
    assert all(r.roll is not None and r.roll.ok for r in result.records[:-1])
    assert result.records[-1].roll is None


def test_time_limit_is_on_the_actuator_clock(tmp_path: Path) -> None:
    result = _run(tmp_path, ["t_max=20"])
    assert result.stop_reason == "time limit"
    assert result.records[-1].time_s >= 20.0 > result.records[-2].time_s
    assert len(result.records) <= 5  # ~6.9 s per roll on the simulated arm


def test_same_seed_same_run_and_other_seed_differs(tmp_path: Path) -> None:
    a = _run(tmp_path / "a", ["max_rolls=2", "seed=7"])
    b = _run(tmp_path / "b", ["max_rolls=2", "seed=7"])
    c = _run(tmp_path / "c", ["max_rolls=2", "seed=8"])
    assert _signature(a) == _signature(b)
    assert _signature(a) != _signature(c)


class _VetoEverything:
    @hookimpl
    def dough_veto_stroke(self, stroke: Stroke, ctx: Any) -> str | None:
        return "test says no"


def test_a_vetoed_stroke_stops_the_run_before_motion(tmp_path: Path) -> None:
    result = _run(tmp_path, ["max_rolls=3"], _VetoEverything())
    assert result.stop_reason == "vetoed: test says no"
    assert len(result.records) == 1 and result.records[0].roll is None


def test_workspace_box_vetoes_strokes_outside_it(tmp_path: Path) -> None:
    result = _run(tmp_path, ["max_rolls=3", "workspace.x_max=0.10"])
    assert result.stop_reason.startswith("vetoed: ")
    assert "outside the workspace" in result.stop_reason


class _StopAfterOne:
    @hookimpl
    def dough_should_stop(
        self, record: IterationRecord, observation: Observation | None, ctx: Any
    ) -> str | None:
        return "enough" if record.iteration >= 1 else None


def test_stop_plugin_ends_the_run(tmp_path: Path) -> None:
    result = _run(tmp_path, ["max_rolls=5"], _StopAfterOne())
    assert result.stop_reason == "enough"
    assert len(result.records) == 2


def _ctrl_c_in_a_callback() -> None:
    """What numba does when Ctrl-C lands while it loads a cached function."""
    try:
        raise KeyboardInterrupt
    except KeyboardInterrupt as exc:
        raise SystemError(
            "<function _numba_unpickle> returned a result with an exception set"
        ) from exc


class _InterruptAfterFirstRoll:
    def __init__(self, interrupt: Callable[[], None]) -> None:
        self.interrupt = interrupt
        self.ended: list[tuple[str, int]] = []

    @hookimpl
    def dough_after_roll(self, record: IterationRecord, result: RollResult, ctx: Any) -> None:
        self.interrupt()

    @hookimpl
    def dough_run_end(self, ctx: Any, records: list[IterationRecord], stop_reason: str) -> None:
        self.ended.append((stop_reason, len(records)))


def _ctrl_c() -> None:
    raise KeyboardInterrupt


@pytest.mark.parametrize("interrupt", [_ctrl_c, _ctrl_c_in_a_callback], ids=["bare", "wrapped"])
def test_interrupt_keeps_records_and_tells_observers(
    tmp_path: Path, interrupt: Callable[[], None]
) -> None:
    spy = _InterruptAfterFirstRoll(interrupt)
    with pytest.raises(KeyboardInterrupt):
        _run(tmp_path, ["max_rolls=5"], spy)
    assert spy.ended == [("interrupted", 1)]


class _BlankSensorPlugin:
    """A sensor that sees only the white sheet: perception must fail cleanly."""

    class Sensor:
        def capture(self) -> Frame:
            color = np.full((240, 320, 3), 235, np.uint8)
            return Frame(index=0, stamp=0.0, color=color)

        def close(self) -> None:
            pass

    @hookimpl
    def dough_register_sensors(self, register: Any) -> None:
        register("blank", lambda params, ctx: self.Sensor())


def test_perception_failure_ends_with_a_stop_reason(tmp_path: Path) -> None:
    pm = _pm(_BlankSensorPlugin())
    config = compose_config(["observers=[]", "max_rolls=2"], pm)
    config["sensor"] = {"name": "blank"}
    config["target"] = {**config["target"], "detect": False}
    result = run_episode(config, tmp_path, pm)
    assert result.stop_reason.startswith("perception failed")
    assert result.records[0].error


def test_unknown_plugin_in_a_config_names_the_choices(tmp_path: Path) -> None:
    pm = _pm()
    config = compose_config(["observers=[]"], pm)
    config["start_point"] = {"name": "nowhere"}
    with pytest.raises(ConfigError, match="available: .*highest_point"):
        run_episode(config, tmp_path, pm)


@pytest.mark.parametrize("shrink", ["disabled", "forward", "side"])
@pytest.mark.parametrize("end_point", ["target", "current"])
@pytest.mark.parametrize("start_point", ["centroid_2d", "centroid_3d", "highest_point", "dcd"])
def test_every_policy_combination_runs(
    tmp_path: Path, start_point: str, end_point: str, shrink: str
) -> None:
    result = _run(
        tmp_path,
        [
            "max_rolls=2",
            "target=t3_5",
            f"start_point={start_point}",
            f"end_point={end_point}",
            f"shrink={shrink}",
        ],
    )
    assert result.stop_reason in {"max rolls", "no plan: the dough covers the target"}
    for record in result.records:
        assert record.metrics is not None and 0.0 <= record.metrics.iou <= 1.0
        if record.plan is not None:
            assert record.plan.stroke.kind in {"roll", "shrink_forward", "shrink_side"}


def test_an_observer_that_cannot_be_built_ends_the_run_for_those_built_before(
    tmp_path: Path,
) -> None:
    """The recorder has opened its file when the report refuses its params: it still
    sees the run end, so the recording is closed (complete, stop reason "error")."""
    from dough_framework.recording.reader import read_recording

    pm = _pm()
    config = compose_config(["observers=[recorder,report]", "max_rolls=1"], pm)
    config["observers"]["report"]["plot"] = "sub/report.png"
    with pytest.raises(ConfigError, match="must be a plain name in the run folder"):
        run_episode(config, tmp_path, pm)
    recording = read_recording(tmp_path / "recording.mcap")
    assert recording.complete and recording.stop_reason == "error"
    assert pm.get_plugin("observer:recorder") is None  # nothing stays registered


@pytest.mark.parametrize(
    ("observer", "key", "value", "message"),
    [
        ("progress", "stream", "weird", "progress stream 'weird' unknown; use stdout or stderr"),
        ("recorder", "csv", "/tmp/log.csv", "recorder csv '/tmp/log.csv' must be a plain file"),
    ],
)
def test_observer_params_that_name_no_stream_or_file_are_refused(
    tmp_path: Path, observer: str, key: str, value: str, message: str
) -> None:
    pm = _pm()
    config = compose_config([f"observers=[{observer}]", "max_rolls=0"], pm)
    config["observers"][observer][key] = value
    with pytest.raises(ConfigError, match=re.escape(message)):
        run_episode(config, tmp_path, pm)
