"""The kernel: capture -> evaluate -> (stop?) -> plan -> (veto?) -> roll, until a stop.

The kernel owns the order of the loop (documented in ``hookspecs.py``), the clock (it
only reads ``actuator.now()``) and the seed. Everything else is a plugin chosen by name
in the run configuration: sensor, actuator, rig, target finder, policy, observers.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dough_framework.context import RunContext
from dough_framework.errors import DoughError, PerceptionError
from dough_framework.perception.pipeline import Perception
from dough_framework.plugin_manager import DoughPluginManager, build_plugin_manager
from dough_framework.protocols import Actuator, Policy, Rig, Sensor, TargetFinder
from dough_framework.types import IterationRecord, Target

#: The policy of a configuration that names none (recordings made before policies).
DEFAULT_POLICY = "heuristic"


@dataclass
class RunResult:
    """What a finished (or interrupted) run produced."""

    records: list[IterationRecord]
    stop_reason: str
    target: Target | None
    output_dir: Path


@dataclass
class _Devices:
    sensor: Sensor
    actuator: Actuator
    rig: Rig
    find_target: TargetFinder
    perception: Perception
    policy: Policy


class Kernel:
    """One run of the loop over the plugins selected by ``config``."""

    def __init__(
        self, config: Mapping[str, Any], output_dir: Path, pm: DoughPluginManager | None = None
    ) -> None:
        self.config = dict(config)
        self.pm = pm or build_plugin_manager()
        output_dir.mkdir(parents=True, exist_ok=True)
        self.ctx: RunContext = self.pm.context(
            self.config, int(self.config.get("seed", 0)), output_dir
        )
        #: What hooks, observers and policies get: the run without the device channel.
        self.plugin_ctx = self.ctx.without_devices()
        self.records: list[IterationRecord] = []
        self.target: Target | None = None
        self.stop_reason = "error"
        self._current: IterationRecord | None = None  # the iteration under way

    # ------------------------------------------------------------------ set-up
    def _section(self, key: str, default: str | None = None) -> dict[str, Any]:
        section = dict(self.config.get(key) or {})
        if default is not None:
            section.setdefault("name", default)
        if not section.get("name"):
            raise DoughError(f"config section {key!r} has no 'name'; choose a {key} plugin")
        return section

    def _register_observers(self, stack: ExitStack) -> None:
        for name, params in dict(self.config.get("observers") or {}).items():
            try:
                observer = self.pm.registry("observers").create(name, self.plugin_ctx, params)
            except BaseException:
                self._end()  # the observers made so far end the run (the recorder its file)
                raise
            plugin = self.pm.register(observer, name=f"observer:{name}")
            stack.callback(self._unregister, plugin)

    def _unregister(self, name: str | None) -> None:
        plugin = None if name is None else self.pm.get_plugin(name)
        if plugin is not None:
            self.pm.unregister(plugin)

    def _build(self, stack: ExitStack) -> _Devices:
        ctx = self.ctx
        sensor = self.pm.create("sensors", self._section("sensor"), ctx)
        stack.callback(sensor.close)
        actuator = self.pm.create("actuators", self._section("actuator"), ctx)
        stack.callback(actuator.close)  # closed before the sensor: the arm stops first
        rig = self.pm.create("rigs", self._section("rig"), ctx)
        perception = Perception(rig, ctx.run.perception)
        return _Devices(
            sensor=sensor,
            actuator=actuator,
            rig=rig,
            find_target=self.pm.create("targets", self._section("target"), ctx),
            perception=perception,
            policy=self.pm.create(
                "policies", self._section("policy", DEFAULT_POLICY), self.plugin_ctx
            ),
        )

    # ------------------------------------------------------------------ the loop
    def run(self) -> RunResult:
        """Run until a stop condition. Teardown always finishes: devices close, then
        observers see ``dough_run_end`` and are unregistered, even when a step raises."""
        hook = self.pm.hook
        with ExitStack() as stack:
            self._register_observers(stack)
            stack.callback(self._end)
            hook.dough_configure(config=self.config)
            try:
                devices = self._build(stack)
                self.stop_reason = self._loop(devices)
            except KeyboardInterrupt:
                self._interrupted()
                raise
            except Exception as exc:
                if not _caused_by_interrupt(exc):
                    raise
                self._interrupted()  # Ctrl-C landed inside a library's callback
                raise KeyboardInterrupt from exc
        return RunResult(self.records, self.stop_reason, self.target, self.ctx.output_dir)

    def _interrupted(self) -> None:
        self.stop_reason = "interrupted"
        current = self._current
        if current is not None and current.plan is not None:  # a stroke may be out
            self._finish(_replace(current, stop_reason="interrupted"))

    def _end(self) -> None:
        self.pm.hook.dough_run_end(
            ctx=self.plugin_ctx, records=self.records, stop_reason=self.stop_reason
        )

    def _finish(self, record: IterationRecord) -> str | None:
        """Keep the complete record, tell observers; its stop reason, if any."""
        self._current = None
        self.records.append(record)
        self.pm.hook.dough_iteration_end(record=record, ctx=self.plugin_ctx)
        return record.stop_reason

    def _limit(self, record: IterationRecord) -> str | None:
        run = self.ctx.run
        assert record.metrics is not None
        if record.time_s >= run.t_max:
            return "time limit"
        if record.metrics.iou >= run.iou_min:
            return "target IoU reached"
        if run.max_rolls is not None and record.iteration >= run.max_rolls:
            return "max rolls"
        return None

    def _loop(self, dev: _Devices) -> str:
        hook = self.pm.hook
        ctx = self.plugin_ctx
        iteration = 0
        while True:
            try:
                t = float(dev.actuator.now())
            except DoughError as exc:  # e.g. the link to a real arm dropped between rolls
                return f"actuator failed: {exc}"
            record = IterationRecord(iteration, t, None, None, None)
            self._current = record
            try:
                frame = dev.sensor.capture()
                hook.dough_after_capture(frame=frame, ctx=ctx)
                if self.target is None:
                    self.target = dev.find_target(frame, dev.rig)
                    hook.dough_run_start(ctx=ctx, target=self.target)
                obs = dev.perception.observe(frame)
                metrics = dev.perception.evaluate(obs, self.target)
            except PerceptionError as exc:
                failed = f"perception failed: {exc}"
                return str(self._finish(_replace(record, error=str(exc), stop_reason=failed)))
            except DoughError as exc:
                failed = f"sensor failed: {exc}"
                return str(self._finish(_replace(record, error=str(exc), stop_reason=failed)))
            record = _replace(record, metrics=metrics)
            self._current = record
            hook.dough_after_evaluate(observation=obs, metrics=metrics, target=self.target, ctx=ctx)

            stop = self._limit(record)
            if stop is None:
                stop = hook.dough_should_stop(record=record, observation=obs, ctx=ctx)
            if stop is not None:
                return str(self._finish(_replace(record, stop_reason=stop)))

            plan = dev.policy.plan(obs, self.target, tuple(self.records))
            if plan is None:
                no_plan = "no plan: the dough covers the target"
                return str(self._finish(_replace(record, stop_reason=no_plan)))
            record = _replace(record, plan=plan, height_at_s=plan.start[2])
            self._current = record
            hook.dough_after_plan(record=record, ctx=ctx)
            veto = hook.dough_veto_stroke(stroke=plan.stroke, ctx=ctx)
            if veto is not None:
                return str(self._finish(_replace(record, stop_reason=f"vetoed: {veto}")))

            try:
                result = dev.actuator.execute(plan.stroke)
            except DoughError as exc:
                failed = f"actuator failed: {exc}"
                return str(self._finish(_replace(record, error=str(exc), stop_reason=failed)))
            record = _replace(record, roll=result)
            self._current = record
            hook.dough_after_roll(record=record, result=result, ctx=ctx)
            if not result.ok:
                failed = f"roll failed: {result.reason}"
                return str(self._finish(_replace(record, stop_reason=failed)))
            self._finish(record)
            iteration += 1


def _caused_by_interrupt(exc: BaseException) -> bool:
    """Whether ``exc`` was raised because of a KeyboardInterrupt: a library that calls
    back into Python (numba loading a cached function, for one) wraps the interrupt in
    its own error, e.g. SystemError."""
    seen: set[int] = set()
    cause: BaseException | None = exc
    while cause is not None and id(cause) not in seen:
        if isinstance(cause, KeyboardInterrupt):
            return True
        seen.add(id(cause))
        cause = cause.__cause__ or cause.__context__
    return False


def _replace(record: IterationRecord, **changes: Any) -> IterationRecord:
    return dataclasses.replace(record, **changes)


def run_episode(
    config: Mapping[str, Any], output_dir: Path, pm: DoughPluginManager | None = None
) -> RunResult:
    """Run one episode of ``config`` (a resolved run configuration) into ``output_dir``."""
    return Kernel(config, output_dir, pm).run()
