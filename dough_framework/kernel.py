"""The kernel: capture -> evaluate -> plan -> roll, until a stop condition.

The kernel owns the order of the loop, the clock (it only reads ``actuator.now()``)
and the seed. Everything else is a plugin chosen by name in the run configuration.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dough_framework.context import RunContext
from dough_framework.errors import DoughError, PerceptionError
from dough_framework.perception.params import PerceptionParams
from dough_framework.perception.pipeline import Perception
from dough_framework.planning import Planner, PressParams
from dough_framework.plugin_manager import DoughPluginManager, build_plugin_manager
from dough_framework.types import Frame, IterationRecord, Target


@dataclass
class RunResult:
    """What a finished (or interrupted) run produced."""

    records: list[IterationRecord]
    stop_reason: str
    target: Target | None
    output_dir: Path


def _create(pm: DoughPluginManager, kind: str, ctx: RunContext, section: Any) -> Any:
    values = dict(section or {})
    name = values.get("name")
    if not name:
        raise DoughError(f"config section for {kind} has no 'name'")
    return pm.registry(kind).create(str(name), ctx, values)


class Kernel:
    """One run of the loop over the plugins selected by ``config``."""

    def __init__(
        self, config: Mapping[str, Any], output_dir: Path, pm: DoughPluginManager | None = None
    ) -> None:
        self.config = dict(config)
        self.pm = pm or build_plugin_manager()
        output_dir.mkdir(parents=True, exist_ok=True)
        self.ctx = RunContext(
            config=self.config,
            seed=int(self.config.get("seed", 0)),
            output_dir=output_dir,
            plugins=self.pm,
        )
        self.records: list[IterationRecord] = []
        self.target: Target | None = None

    # ------------------------------------------------------------------ helpers
    def _observers(self) -> list[str]:
        names = []
        for name, params in dict(self.config.get("observers") or {}).items():
            observer = self.pm.registry("observers").create(name, self.ctx, params)
            plugin_name = f"observer:{name}"
            self.pm.register(observer, name=plugin_name)
            names.append(plugin_name)
        return names

    def _emit(self, record: IterationRecord) -> None:
        self.records.append(record)
        self.pm.hook.dough_after_plan(record=record, ctx=self.ctx)

    def _capture(self, sensor: Any) -> Frame:
        frame: Frame = sensor.capture()
        self.pm.hook.dough_after_capture(frame=frame, ctx=self.ctx)
        return frame

    # ------------------------------------------------------------------ the loop
    def run(self) -> RunResult:
        """Run until a stop condition; observers always see ``dough_run_end``."""
        cfg = self.config
        hook = self.pm.hook
        hook.dough_configure.call_historic(kwargs={"config": cfg})
        observer_names: list[str] = []
        sensor = actuator = None
        stop_reason = "error"
        try:
            observer_names = self._observers()
            sensor = _create(self.pm, "sensors", self.ctx, cfg.get("sensor"))
            actuator = _create(self.pm, "actuators", self.ctx, cfg.get("actuator"))
            rig = _create(self.pm, "rigs", self.ctx, cfg.get("rig"))
            find_target = _create(self.pm, "targets", self.ctx, cfg.get("target"))
            perception = Perception(rig, PerceptionParams(**dict(cfg.get("perception") or {})))
            planner = Planner(
                start=_create(self.pm, "start_points", self.ctx, cfg.get("start_point")),
                end=_create(self.pm, "end_points", self.ctx, cfg.get("end_point")),
                shrink=_create(self.pm, "shrink", self.ctx, cfg.get("shrink")),
                press=PressParams(**dict(cfg.get("press") or {})),
            )
            stop_reason = self._loop(sensor, actuator, perception, planner, find_target, rig)
        except KeyboardInterrupt:
            stop_reason = "interrupted"
            raise
        finally:
            for device in (actuator, sensor):
                if device is not None:
                    device.close()
            hook.dough_run_end(ctx=self.ctx, records=self.records, stop_reason=stop_reason)
            for name in observer_names:
                plugin = self.pm.get_plugin(name)
                if plugin is not None:
                    self.pm.unregister(plugin)
        return RunResult(self.records, stop_reason, self.target, self.ctx.output_dir)

    def _loop(
        self,
        sensor: Any,
        actuator: Any,
        perception: Perception,
        planner: Planner,
        find_target: Any,
        rig: Any,
    ) -> str:
        cfg = self.config
        hook = self.pm.hook
        t_max = float(cfg.get("t_max", 300.0))
        iou_min = float(cfg.get("iou_min", 1.0))
        max_rolls = cfg.get("max_rolls")
        iteration = 0
        while True:
            try:
                t = float(actuator.now())
            except DoughError as exc:  # e.g. the link to a real arm dropped between rolls
                return f"actuator failed: {exc}"
            record = IterationRecord(iteration, t, None, None, None)
            try:
                frame = self._capture(sensor)
                if self.target is None:
                    self.target = find_target(frame, rig)
                    hook.dough_run_start(ctx=self.ctx, target=self.target)
                obs = perception.observe(frame)
                metrics = perception.evaluate(obs, self.target)
            except PerceptionError as exc:
                record.error = str(exc)
                record.stop_reason = f"perception failed: {exc}"
                self._emit(record)
                return record.stop_reason
            except DoughError as exc:
                record.error = str(exc)
                record.stop_reason = f"sensor failed: {exc}"
                self._emit(record)
                return record.stop_reason
            record.metrics = metrics
            hook.dough_after_evaluate(
                observation=obs, metrics=metrics, target=self.target, ctx=self.ctx
            )
            plan = planner.plan(obs, self.target)
            record.plan = plan
            record.height_at_s = None if plan is None else plan.start[2]

            stop = None
            if t >= t_max:
                stop = "time limit"
            elif metrics.iou >= iou_min:
                stop = "target IoU reached"
            elif max_rolls is not None and iteration >= int(max_rolls):
                stop = "max rolls"
            else:
                stop = hook.dough_should_stop(record=record, observation=obs, ctx=self.ctx)
            if stop is None and plan is None:
                stop = "no plan: the dough covers the target"
            if stop is None and plan is not None:
                veto = hook.dough_veto_stroke(stroke=plan.stroke, ctx=self.ctx)
                if veto is not None:
                    stop = f"vetoed: {veto}"
            if stop is not None:
                record.stop_reason = stop
                self._emit(record)
                return stop
            assert plan is not None
            self._emit(record)
            try:
                result = actuator.execute(plan.stroke)
            except DoughError as exc:
                record.error = str(exc)
                record.stop_reason = f"actuator failed: {exc}"
                return record.stop_reason
            record.roll = result
            hook.dough_after_roll(record=record, result=result, ctx=self.ctx)
            if not result.ok:
                record.stop_reason = f"roll failed: {result.reason}"
                return record.stop_reason
            iteration += 1


def run_episode(
    config: Mapping[str, Any], output_dir: Path, pm: DoughPluginManager | None = None
) -> RunResult:
    """Run one episode of ``config`` (a resolved run configuration) into ``output_dir``."""
    return Kernel(config, output_dir, pm).run()
