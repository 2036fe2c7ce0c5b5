"""The tactile experiment: on the simulated rig, through the CLI, and the real-rig path
against the fake FSR board on a pty and the WidowX bridge's simulated arm."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
from dough_framework.plugins.sensors.tactile_fsr import FsrReader
from fake_fsr_board import FakeBoard
from widowx_helpers import running_bridge

from dough_framework.cli import main
from dough_framework.errors import ConfigError
from dough_framework.hardware.clock import monotonic_clock
from dough_framework.hardware.fsr import GRAVITY, Divider
from dough_framework.hardware.tactile import (
    PressMeasurement,
    PressTestParams,
    StiffnessToPress,
    hold_window,
    measure_real,
    measure_sim,
    press_stroke,
    summarise,
)
from dough_framework.plugin_manager import build_plugin_manager
from dough_framework.robot.arm import MotionTiming


def test_simulated_presses_are_reproducible_and_re_moulded() -> None:
    params = PressTestParams(presses=3)
    first = measure_sim("play_doh", params, seed=4)
    again = measure_sim("play_doh", params, seed=4)
    assert [p.force_n for p in first] == [p.force_n for p in again]  # same seed, same moulds
    assert len({round(p.force_n, 9) for p in first}) == 3  # each press a new mould
    for p in first:
        assert p.force_n > 0 and p.deflection_m == 0.005
        assert p.compliance_m_per_n == pytest.approx(p.deflection_m / p.force_n)


def test_a_deeper_press_meets_more_force() -> None:
    shallow = measure_sim("plasticine", PressTestParams(presses=2, depth_m=0.003))
    deep = measure_sim("plasticine", PressTestParams(presses=2, depth_m=0.006))
    assert all(d.force_n > s.force_n for s, d in zip(shallow, deep, strict=True))


def test_summary_and_the_press_gain_mapping() -> None:
    def press(material: str, i: int, force: float) -> PressMeasurement:
        return PressMeasurement(material, i, force, 0.005, 0.005 / force)

    measurements = {
        "play_doh": [press("play_doh", 0, 1.0), press("play_doh", 1, 3.0)],
        "plasticine": [press("plasticine", 0, 4.0), press("plasticine", 1, 4.0)],
    }
    mapping = StiffnessToPress(gain_ref=0.4, exponent=0.5, gain_min=0.2, gain_max=0.8)
    soft, stiff = summarise(measurements, mapping)
    assert soft.force_n == 2.0 and soft.force_std_n == pytest.approx(math.sqrt(2.0))
    assert soft.compliance_m_per_n == pytest.approx((0.005 + 0.005 / 3) / 2)
    assert soft.stiffness_n_per_m == pytest.approx(1 / soft.compliance_m_per_n)
    assert soft.press_gain == pytest.approx(0.4)  # the reference keeps the original gain
    ratio = stiff.stiffness_n_per_m / soft.stiffness_n_per_m
    assert stiff.press_gain == pytest.approx(0.4 * math.sqrt(ratio))
    assert mapping.gain(1e6, 1.0) == 0.8 and mapping.gain(1e-6, 1.0) == 0.2  # clipped
    unmapped = summarise({"plasticine": measurements["plasticine"]}, mapping)
    assert unmapped[0].press_gain is None  # the reference material was not measured


def test_press_geometry_and_hold_window() -> None:
    params = PressTestParams(depth_m=0.004, dough_height_m=0.018, xy=[0.2, -0.01])
    stroke = press_stroke(params)
    assert stroke.start == stroke.end == pytest.approx((0.2, -0.01, 0.06 + 0.018 - 0.004))
    labels = ["approach", "touch", "wait", "roll", "lift", "ready"]
    assert hold_window([0.5, 2.0, 1.5, 0.5, 1.0, 1.0], labels) == (2.5, 4.5)
    with pytest.raises(ConfigError, match="less than the dough"):
        PressTestParams(depth_m=0.02).check()


@pytest.mark.parametrize(
    ("params", "message"),
    [
        ({"presses": 0}, "tactile.presses = 0 is not allowed: it must be an integer >= 1"),
        ({"depth_m": math.nan}, "tactile.depth_m = nan is not allowed"),
        ({"dough_height_m": math.inf}, "tactile.dough_height_m = inf is not allowed"),
        ({"xy": [math.nan, 0.0]}, "tactile.xy[0] = nan is not allowed"),
        ({"xy": [0.2]}, "tactile.xy has 1 values; it needs 2 numbers"),
    ],
)
def test_bad_press_settings_are_one_line_naming_the_value(
    params: dict[str, Any], message: str
) -> None:
    with pytest.raises(ConfigError, match=re.escape(message)):
        PressTestParams(**params).check()


def test_a_gain_range_upside_down_is_refused() -> None:
    with pytest.raises(ConfigError, match="gain_min 0.9 is above gain_max 0.8"):
        StiffnessToPress(gain_min=0.9)
    with pytest.raises(ConfigError, match="tactile.gain_ref = 0.0 is not allowed"):
        StiffnessToPress(gain_ref=0.0)


@pytest.mark.slow
def test_the_command_writes_table_json_and_plots(tmp_path: Path) -> None:
    out = tmp_path / "tactile"
    code = main(["tactile", "--presses", "2", "--materials", "play_doh", "kinetic_sand"]
                + ["--out", str(out)])  # fmt: skip
    assert code == 0
    table = (out / "tactile.md").read_text()
    assert "| play_doh | 2 |" in table and "| kinetic_sand | 2 |" in table
    data = json.loads((out / "tactile.json").read_text())
    assert [m["material"] for m in data["materials"]] == ["play_doh", "kinetic_sand"]
    assert len(data["presses"]) == 4 and data["overrides"]["play_doh"] == "press.gain=0.400"
    for material in ("play_doh", "kinetic_sand"):
        image = cv2.imread(str(out / f"{material}.png"))
        assert image is not None and image.shape[0] > 100 and image.std() > 0


# ------------------------------------------------------------------ the real-rig path
K_DOUGH = 400.0  # N/m: the fake board's dough under the pin
PRESS = PressTestParams(
    presses=3,
    settle_s=0.15,
    tare_s=0.1,
    timing=MotionTiming(
        approach_s=0.3, descend_s=0.3, wait_s=0.4, roll_s=0.1, lift_s=0.2, ready_s=0.3
    ),
)


def _adc_for(force_n: float, divider: Divider) -> int:
    """The count an FSR 402 divider reads at ``force_n`` (the datasheet fit, inverted on
    its high-resistance branch, where these forces lie)."""
    if force_n <= 0:
        return 0
    conductance = force_n / GRAVITY * 1000.0 * 6.42857e-7
    r_fsr = 1.0 / conductance
    return round(divider.r_ref_ohm / (divider.r_ref_ohm + r_fsr) * divider.adc_max)


@pytest.mark.slow
def test_real_path_measures_the_stiffness_under_the_pin(tmp_path: Path) -> None:
    divider = Divider()
    top = PRESS.z_contact + PRESS.dough_height_m  # end-effector z at first contact
    pm = build_plugin_manager()
    ctx = pm.context({}, 0, tmp_path)
    clock = monotonic_clock(ctx)
    prompts: list[tuple[str, int]] = []
    with running_bridge(time_scale=1.0) as bridge:
        arm_model, backend = bridge.backend.arm, bridge.backend

        def fsr_count() -> int:  # the pin presses the dough as the simulated arm moves
            z = float(arm_model.fk(np.array(backend.joints()))[2, 3])
            return _adc_for(K_DOUGH * max(top - z, 0.0), divider)

        board = FakeBoard()
        board.adc_source = fsr_count
        board.streaming = True
        reader = FsrReader(board.path, divider, ready_timeout_s=2.0, clock=clock)
        actuator: Any = None
        try:
            actuator = pm.registry("actuators").create(
                "widowx",
                ctx,
                {"port": bridge.address[1], "ready_move_s": 0.3, "timing": PRESS.timing},
            )
            results = measure_real(
                "play_doh", PRESS, actuator, reader, clock, lambda m, i: prompts.append((m, i))
            )
        finally:
            if actuator is not None:
                actuator.close()
            reader.close()
            board.close()
    assert prompts == [("play_doh", 0), ("play_doh", 1), ("play_doh", 2)]
    expected = K_DOUGH * PRESS.depth_m  # 2 N
    for press in results:
        assert press.force_n == pytest.approx(expected, rel=0.03)
        assert 1 / press.compliance_m_per_n == pytest.approx(K_DOUGH, rel=0.03)
        peak = max(f for _, f in press.trace)
        assert peak == pytest.approx(expected, rel=0.03) and press.trace[0][1] < 0.1
