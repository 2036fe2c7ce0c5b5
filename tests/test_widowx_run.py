"""``sensor=sim actuator=widowx``: the kernel loop with the arm behind the bridge (sim
backend on the run's own simulated world), and a bridge lost in the middle of a run."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from widowx_helpers import running_bridge

from dough_framework import hookimpl
from dough_framework.app import compose_config
from dough_framework.errors import HardwareError
from dough_framework.kernel import Kernel
from dough_framework.plugin_manager import build_plugin_manager
from dough_framework.recording.reader import read_recording
from dough_framework.sim.world import shared_world

pytestmark = pytest.mark.slow


def _kernel(tmp_path: Path, overrides: list[str], extra: tuple[object, ...] = ()) -> Kernel:
    pm = build_plugin_manager(extra=extra)
    config = compose_config(
        ["actuator=widowx", "actuator.ready_move_s=0.5", "observers=[recorder]", *overrides], pm
    )
    return Kernel(config, tmp_path, pm)


def test_the_loop_shapes_the_dough_through_the_bridge(tmp_path: Path) -> None:
    kernel = _kernel(tmp_path, ["max_rolls=2"])
    world = shared_world(kernel.ctx)  # the bridge rolls the dough the camera sees
    with running_bridge(world) as bridge:
        kernel.config["actuator"]["port"] = bridge.address[1]
        result = kernel.run()
    assert result.stop_reason == "max rolls"
    records = result.records
    assert len(records) == 3 and bridge.backend.strokes_rolled == 2
    rolls = [r.roll for r in records[:2]]
    assert all(r is not None and r.ok and (r.press_force_n or 0) > 0 for r in rolls)
    # the kernel's clock is the bridge's simulated arm clock
    assert records[2].time_s == pytest.approx(world.now())
    assert records[2].time_s == pytest.approx(sum(r.duration_s for r in rolls if r))
    assert records[0].metrics is not None and records[2].metrics is not None
    assert records[2].metrics.iou != records[0].metrics.iou  # the rolls changed the dough


class _LoseTheBridge:
    """After the first roll, the bridge goes away."""

    def __init__(self) -> None:
        self.bridge: Any = None

    @hookimpl
    def dough_after_roll(self, record: Any, result: Any, ctx: Any) -> None:
        if record.iteration == 0:
            self.bridge.close()


def test_a_bridge_lost_mid_run_keeps_every_completed_iteration(tmp_path: Path) -> None:
    saboteur = _LoseTheBridge()
    kernel = _kernel(tmp_path, ["max_rolls=5"], extra=(saboteur,))
    with running_bridge(shared_world(kernel.ctx)) as bridge:
        saboteur.bridge = bridge
        kernel.config["actuator"]["port"] = bridge.address[1]
        try:
            result = kernel.run()
            stop = result.stop_reason
        except HardwareError as exc:  # the link loss showed on the clock read
            stop = str(exc)
    assert "widowx bridge at 127.0.0.1" in stop
    recording = read_recording(tmp_path / "recording.mcap")
    assert recording.complete
    assert [r.iteration for r in recording.records][:1] == [0]
    assert recording.records[0].roll is not None and recording.records[0].roll.ok
    assert bridge.backend.strokes_rolled == 1


def test_the_lookahead_policy_runs_the_real_rig_code_path(tmp_path: Path) -> None:
    """``policy=lookahead actuator=widowx``: the same policy, plans through the bridge."""
    kernel = _kernel(tmp_path, ["max_rolls=2", "policy=lookahead", "+resolution=qvga"])
    world = shared_world(kernel.ctx)
    with running_bridge(world) as bridge:
        kernel.config["actuator"]["port"] = bridge.address[1]
        result = kernel.run()
    assert result.stop_reason == "max rolls" and bridge.backend.strokes_rolled == 2
    plans = [r.plan for r in result.records if r.plan is not None]
    assert len(plans) == 2 and all(p.predicted_iou is not None for p in plans)
    recording = read_recording(tmp_path / "recording.mcap")
    assert [r.plan.predicted_iou for r in recording.records if r.plan] == [
        p.predicted_iou for p in plans
    ]
