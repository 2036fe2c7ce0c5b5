"""Every hook of dough_framework, grouped by the phase of a run in which it is called.

A plugin is any module or object with functions named like these specs and decorated
with ``dough_framework.hookimpl``. Built-in implementations under ``plugins/`` use
exactly these hooks; the kernel has no private path to them.

The kernel, not hook order, owns the order of a run (``tests/test_hook_order.py``
checks it with a spy plugin)::

    dough_configure
    per iteration:
        capture            -> dough_after_capture
        (iteration 0 only: find the target -> dough_run_start)
        perceive, evaluate -> dough_after_evaluate
        stop?              -> time limit, target IoU, max rolls, dough_should_stop
        plan (the policy)  -> dough_after_plan          (only when a plan was made)
        veto?              -> dough_veto_stroke
        roll               -> dough_after_roll          (only when a stroke was sent)
        dough_iteration_end                             (every iteration, complete record)
    dough_run_end                                       (always, also after errors)

Stop checks come before planning, so the last iteration plans nothing. Observers must
not rely on being called before or after another observer.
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
# callable; ``factory(params, ctx)`` builds the implementation for one run, an object
# of the kind's protocol in ``dough_framework.protocols`` (checked when it is built).
# Names must match ``^[a-z][a-z0-9_]*$`` and be unique within their kind.
# --------------------------------------------------------------------------------------


@hookspec
def dough_register_start_points(register: Register) -> None:
    """Register start-point policies (choose S, optionally the roll direction).

    Called once per plugin manager. The factory returns a
    :class:`~dough_framework.protocols.StartPolicy`,
    ``(observation, target) -> StartChoice | None``; None means "no start point".
    The ``heuristic`` policy composes it with an end point and a shrink policy.
    """


@hookspec
def dough_register_end_points(register: Register) -> None:
    """Register end-point policies (choose E for a given S).

    Called once per plugin manager. The factory returns an
    :class:`~dough_framework.protocols.EndPolicy`,
    ``(observation, target, start) -> tuple[float, float] | None`` giving E's xy in the
    base frame; None means no direction has a gap left (no plan exists).
    """


@hookspec
def dough_register_shrink(register: Register) -> None:
    """Register shrink policies (push dough that lies outside the target back in).

    Called once per plugin manager. The factory returns a
    :class:`~dough_framework.protocols.ShrinkPolicy`,
    ``(observation, target, press) -> Plan | None``; a Plan replaces this iteration's
    roll, None lets the normal roll happen. ``press`` maps a dough height at S to the
    commanded end-effector z (the configured pin-height law).
    """


@hookspec
def dough_register_policies(register: Register) -> None:
    """Register whole-plan policies (the Hydra group ``policy``; default ``heuristic``).

    Called once per plugin manager. The factory returns a
    :class:`~dough_framework.protocols.Policy`, whose ``plan(observation, target,
    history)`` is called once per iteration that is not stopped and returns a ``Plan``
    or None (no plan: the run stops). The factory's ``ctx`` has no device channel: a
    policy sees what a real rig gives (observations, records, tactile forces in the
    roll results), never the simulator.
    """


@hookspec
def dough_register_sensors(register: Register) -> None:
    """Register sensors (sources of frames: simulated rig, replay, RealSense, ...).

    Called once per plugin manager. The factory returns a
    :class:`~dough_framework.protocols.Sensor` (``capture() -> Frame``, ``close()``).
    """


@hookspec
def dough_register_actuators(register: Register) -> None:
    """Register actuators (what executes strokes: simulated arm, WidowX, replay).

    Called once per plugin manager. The factory returns an
    :class:`~dough_framework.protocols.Actuator`: ``now() -> float`` (seconds on the
    actuator's clock), ``execute(stroke) -> RollResult`` and ``close()``, which must
    leave a real arm stopped.
    """


@hookspec
def dough_register_targets(register: Register) -> None:
    """Register target shapes (detected circle, ellipse, mask image, ...).

    Called once per plugin manager. The factory returns a
    :class:`~dough_framework.protocols.TargetFinder`, ``(frame, rig) -> Target``; it
    raises ``PerceptionError`` when no target is found.
    """


@hookspec
def dough_register_rigs(register: Register) -> None:
    """Register rig calibrations (how pixels and depth map into the base frame).

    Called once per plugin manager. The factory returns a
    :class:`~dough_framework.protocols.Rig` (implementations in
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


@hookspec
def dough_configure(config: dict[str, Any]) -> None:
    """Receive the resolved run configuration (plain dict) when a run starts, before
    any plugin of the run is built (the run's observers are registered already).

    Called once per run with that run's configuration. Return value ignored.
    """


@hookspec
def dough_run_start(ctx: RunContext, target: Target) -> None:
    """Called once per run, after iteration 0's frame was captured
    (``dough_after_capture``) and the target found in it, before that frame's
    perception. Return value ignored."""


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
    """Called when the policy made a plan (``record.plan`` is set), before the veto
    check and the roll; not called in an iteration that stopped before planning or
    found no plan."""


@hookspec
def dough_after_roll(record: IterationRecord, result: RollResult, ctx: RunContext) -> None:
    """Called after the actuator executed (or refused) the iteration's stroke
    (``record.roll`` is ``result``)."""


@hookspec
def dough_iteration_end(record: IterationRecord, ctx: RunContext) -> None:
    """Called once per iteration, last, with the complete and frozen record: metrics,
    plan, roll result, and on the last iteration the stop reason and any error
    (also when the sensor, perception or actuator failed). Logs and recordings write
    records here."""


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

    Called once per iteration after ``dough_after_evaluate`` and before planning
    (``record`` has the metrics, no plan yet), unless a built-in limit (time, target
    IoU, max rolls) stopped the run first. Return a stop reason (short text,
    e.g. ``"fragmented: 3 pieces"``) to stop, or None to let the run go on; never
    False. Stops at the first non-None result.
    """


@hookspec(firstresult=True)
def dough_veto_stroke(stroke: Stroke, ctx: RunContext) -> str | None:
    """Check a stroke before it is sent to the actuator (workspace safety).

    Called for every planned stroke, after ``dough_after_plan``. Return a reason to
    refuse it (the run then stops with
    ``vetoed: <reason>`` and the arm never moves), or None to allow it. Stops at the
    first non-None result.
    """
