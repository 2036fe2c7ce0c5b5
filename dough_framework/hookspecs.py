"""Every hook of dough_framework, grouped by the phase of a run in which it is called.

A plugin is any module or object with functions named like these specs and decorated
with ``dough_framework.hookimpl``. Built-in implementations under ``plugins/`` use
exactly these hooks; the kernel has no private path to them.

The kernel, not hook order, owns the order of the loop: capture -> evaluate -> (stop?)
-> plan -> (veto?) -> roll. Observers must not rely on being called before or after
another observer.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import pluggy

if TYPE_CHECKING:
    from dough_framework.context import RunContext
    from dough_framework.registry import Register
    from dough_framework.types import (
        Frame,
        IterationRecord,
        Metrics,
        Observation,
        RollResult,
        Stroke,
        Target,
    )

PROJECT = "dough_framework"
hookspec = pluggy.HookspecMarker(PROJECT)
hookimpl = pluggy.HookimplMarker(PROJECT)


# --------------------------------------------------------------------------------------
# Registration: called once when the plugin manager is built, before Hydra composes.
# Each receives a ``register(name, factory, config=ParamsDataclass, description="")``
# callable; ``factory(params, ctx)`` builds the implementation for one run. Names must
# match ``^[a-z][a-z0-9_]*$`` and be unique within their kind.
# --------------------------------------------------------------------------------------


@hookspec
def dough_register_start_points(register: Register) -> None:
    """Register start-point policies (choose S, optionally the roll direction).

    Called once per plugin manager. The factory returns a callable
    ``(observation, target) -> StartChoice | None``; None means "no start point".
    Implement in any plugin that provides a start-point policy.
    """


@hookspec
def dough_register_end_points(register: Register) -> None:
    """Register end-point policies (choose E for a given S).

    Called once per plugin manager. The factory returns a callable
    ``(observation, target, start) -> tuple[float, float] | None`` giving E's xy in the
    base frame; None means no direction has a gap left (no plan exists).
    """


@hookspec
def dough_register_shrink(register: Register) -> None:
    """Register shrink policies (push dough that lies outside the target back in).

    Called once per plugin manager. The factory returns a callable
    ``(observation, target, press) -> Plan | None``; a Plan replaces this iteration's
    roll, None lets the normal roll happen. ``press`` maps a dough height at S to the
    commanded end-effector z (the configured pin-height law).
    """


@hookspec
def dough_register_sensors(register: Register) -> None:
    """Register sensors (sources of frames: simulated rig, replay, RealSense, ...).

    Called once per plugin manager. The factory returns an object with
    ``capture() -> Frame`` and ``close() -> None``.
    """


@hookspec
def dough_register_actuators(register: Register) -> None:
    """Register actuators (what executes strokes: simulated arm, WidowX, replay).

    Called once per plugin manager. The factory returns an object with
    ``now() -> float`` (seconds on the actuator's clock), ``execute(stroke) ->
    RollResult`` and ``close() -> None``. ``close`` must leave a real arm stopped.
    """


@hookspec
def dough_register_targets(register: Register) -> None:
    """Register target shapes (detected circle, ellipse, mask image, ...).

    Called once per plugin manager. The factory returns a callable
    ``(frame, rig) -> Target``; it raises ``PerceptionError`` when no target is found.
    """


@hookspec
def dough_register_rigs(register: Register) -> None:
    """Register rig calibrations (how pixels and depth map into the base frame).

    Called once per plugin manager. The factory returns a ``Rig`` (see
    ``dough_framework.perception.rig``).
    """


@hookspec
def dough_register_observers(register: Register) -> None:
    """Register observers (recorder, viewer, progress, report) selectable by config.

    Called once per plugin manager. The factory returns an object that implements any
    of the observation hooks below; the kernel registers it with the plugin manager for
    the duration of one run and unregisters it afterwards.
    """


# --------------------------------------------------------------------------------------
# Initialisation
# --------------------------------------------------------------------------------------


@hookspec
def dough_config_paths() -> list[str] | None:
    """Return Hydra config search paths (e.g. ``["pkg://my_plugin.conf"]``) of YAML
    presets a plugin ships (a ``material/`` or ``experiment/`` file, say).

    Called once before Hydra composes; every returned path is appended to
    ``hydra.searchpath``, after the framework's own ``conf/``.
    """


@hookspec(historic=True)
def dough_configure(config: dict[str, Any]) -> None:
    """Receive the resolved run configuration (plain dict) before a run starts.

    Historic: a plugin registered later still receives the last configuration.
    Return value ignored.
    """


@hookspec
def dough_run_start(ctx: RunContext, target: Target) -> None:
    """Called once per run after the sensor, actuator and target are ready, before
    iteration 0 is captured. Return value ignored."""


# --------------------------------------------------------------------------------------
# The loop: observers (broadcast, return values ignored)
# --------------------------------------------------------------------------------------


@hookspec
def dough_after_capture(frame: Frame, ctx: RunContext) -> None:
    """Called after every capture with the raw frame, before perception."""


@hookspec
def dough_after_evaluate(
    observation: Observation, metrics: Metrics, target: Target, ctx: RunContext
) -> None:
    """Called after perception and evaluation of a frame."""


@hookspec
def dough_after_plan(record: IterationRecord, ctx: RunContext) -> None:
    """Called once per iteration with its record (``record.plan`` may be None and
    ``record.stop_reason`` set when this is the last iteration)."""


@hookspec
def dough_after_roll(record: IterationRecord, result: RollResult, ctx: RunContext) -> None:
    """Called after the actuator executed (or refused) the iteration's stroke."""


@hookspec
def dough_run_end(ctx: RunContext, records: list[IterationRecord], stop_reason: str) -> None:
    """Called once when a run ends for any reason, interrupted ones included (then
    ``stop_reason`` is ``"interrupted"``). Observers flush and close files here."""


# --------------------------------------------------------------------------------------
# The loop: interception (first non-None result wins)
# --------------------------------------------------------------------------------------


@hookspec(firstresult=True)
def dough_should_stop(
    record: IterationRecord, observation: Observation | None, ctx: RunContext
) -> str | None:
    """Decide whether the run stops after this iteration's evaluation.

    Called once per iteration before planning. Return a stop reason (short text,
    e.g. ``"fragmented: 3 pieces"``) to stop, or None to let the run go on; never
    False. Stops at the first non-None result.
    """


@hookspec(firstresult=True)
def dough_veto_stroke(stroke: Stroke, ctx: RunContext) -> str | None:
    """Check a stroke before it is sent to the actuator (workspace safety).

    Called for every stroke. Return a reason to refuse it (the run then stops with
    ``vetoed: <reason>`` and the arm never moves), or None to allow it. Stops at the
    first non-None result.
    """
