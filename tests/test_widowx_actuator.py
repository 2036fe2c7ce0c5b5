"""``actuator=widowx`` end to end over loopback: the client plugin against the bridge
with the simulated backend (in a thread, or a subprocess that gets killed)."""

from __future__ import annotations

import os
import select
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from widowx_helpers import ROLL, running_bridge

from dough_framework.errors import ConfigError, HardwareError
from dough_framework.plugin_manager import build_plugin_manager
from dough_framework.types import Stroke

ROOT = Path(__file__).resolve().parents[1]
TOKEN = "0123456789abcdef0123456789abcdef"


@pytest.fixture(scope="module")
def pm() -> Any:
    return build_plugin_manager()


def make(pm: Any, tmp_path: Path, **values: Any) -> Any:
    ctx = pm.context({}, 0, tmp_path)
    return pm.registry("actuators").create("widowx", ctx, values)


def test_no_bridge_is_one_clear_line(pm: Any, tmp_path: Path) -> None:
    with running_bridge() as bridge:
        port = bridge.address[1]
    with pytest.raises(HardwareError) as info:  # the port is closed again now
        make(pm, tmp_path, port=port, connect_timeout_s=1.0)
    message = str(info.value)
    assert f"127.0.0.1:{port}" in message and "start the bridge" in message
    assert "\n" not in message


def test_a_stroke_end_to_end(pm: Any, tmp_path: Path) -> None:
    with running_bridge() as bridge:
        arm = make(pm, tmp_path, port=bridge.address[1])
        try:
            assert arm.now() == 0.0  # the simulated clock of the bridge
            assert bridge.backend.commands > 0  # moved to the ready pose first
            result = arm.execute(ROLL)
            assert result.ok and result.press_force_n == pytest.approx(4.2)
            assert result.duration_s == pytest.approx(6.93)
            assert arm.now() == pytest.approx(6.93)
            (rolled,) = bridge.backend.world.strokes
            assert rolled.start == pytest.approx(ROLL.start) and rolled.end == ROLL.end
        finally:
            arm.close()
        time.sleep(0.05)
        assert bridge.backend.holds >= 1  # close stopped the arm


def test_dry_run_never_moves(pm: Any, tmp_path: Path) -> None:
    with running_bridge() as bridge:
        arm = make(pm, tmp_path, port=bridge.address[1], dry_run=True)
        try:
            result = arm.execute(ROLL)
            assert result.ok and "dry run" in result.reason
        finally:
            arm.close()
        assert bridge.backend.commands == 0 and not bridge.backend.world.strokes


def test_raise_z_lifts_every_stroke(pm: Any, tmp_path: Path) -> None:
    with running_bridge() as bridge:
        arm = make(pm, tmp_path, port=bridge.address[1], raise_z=0.05)
        try:
            arm.execute(ROLL)
        finally:
            arm.close()
        (rolled,) = bridge.backend.world.strokes
        assert rolled.start[2] == pytest.approx(ROLL.start[2] + 0.05)
        assert rolled.end[2] == pytest.approx(ROLL.end[2] + 0.05)


def test_the_workspace_box_is_checked_before_sending(pm: Any, tmp_path: Path) -> None:
    outside = Stroke(kind="roll", start=(0.17, 0.0, 0.055), end=(0.17, 0.2, 0.055), yaw=1.5708)
    with running_bridge() as bridge:
        arm = make(pm, tmp_path, port=bridge.address[1])
        commands = bridge.backend.commands
        try:
            with pytest.raises(HardwareError, match="outside the workspace box.*did not move"):
                arm.execute(outside)
        finally:
            arm.close()
        assert bridge.backend.commands == commands


def test_an_unreachable_stroke_is_refused_before_moving(pm: Any, tmp_path: Path) -> None:
    far = Stroke(kind="roll", start=(0.17, 0.0, 0.055), end=(0.62, 0.0, 0.055), yaw=0.0)
    with running_bridge() as bridge:
        ctx = pm.context({"workspace": {"x_max": 1.0}}, 0, tmp_path)
        arm = pm.registry("actuators").create("widowx", ctx, {"port": bridge.address[1]})
        commands = bridge.backend.commands
        try:
            with pytest.raises(HardwareError, match="out of reach.*did not move"):
                arm.execute(far)
        finally:
            arm.close()
        assert bridge.backend.commands == commands


def test_token_off_loopback_and_a_wrong_token(
    pm: Any, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    with pytest.raises(ConfigError, match="not on loopback"):
        make(pm, tmp_path, host="192.0.2.1")  # refused before any connection is tried
    with running_bridge(host="127.0.0.2", token=TOKEN) as bridge:
        monkeypatch.setenv("WIDOWX_BRIDGE_TOKEN", "f" * 32)
        with pytest.raises(HardwareError, match="token differs"):
            make(pm, tmp_path, host="127.0.0.2", port=bridge.address[1])
        token_file = tmp_path / "token"
        token_file.write_text(TOKEN + "\n")
        arm = make(
            pm, tmp_path, host="127.0.0.2", port=bridge.address[1], token_file=str(token_file)
        )
        try:
            assert arm.execute(ROLL).ok
        finally:
            arm.close()


def test_a_stopped_bridge_mid_stroke_is_a_hardware_error(pm: Any, tmp_path: Path) -> None:
    with running_bridge(time_scale=1.0) as bridge:
        arm = make(pm, tmp_path, port=bridge.address[1], ready_move_s=0.1)
        threading.Timer(1.0, bridge.close).start()
        started = time.monotonic()
        with pytest.raises(HardwareError, match="closed the connection|link lost"):
            arm.execute(ROLL)
        assert time.monotonic() - started < 5.5  # well before the 6.5 s stroke would end
        deadline = time.monotonic() + 3.0  # the bridge logs its stop from its own thread
        while not any("mid-stroke" in e for e in bridge.stops) and time.monotonic() < deadline:
            time.sleep(0.02)
        assert any("mid-stroke" in entry for entry in bridge.stops)
        with pytest.raises(HardwareError):
            arm.now()
        arm.close()


@pytest.fixture
def bridge_process() -> Iterator[tuple[subprocess.Popen[str], int]]:
    """The bridge as its own process (``python -m widowx_bridge --backend sim``)."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "widowx_bridge", "--backend", "sim", "--port", "0"]
        + ["--time-scale", "1.0", "--link-timeout-s", "2.0"],
        cwd=ROOT / "servers",
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    try:
        assert proc.stdout is not None
        ready = select.select([proc.stdout], [], [], 60.0)[0]
        assert ready, "the bridge did not start"
        line = proc.stdout.readline()
        assert "listening on 127.0.0.1:" in line, line
        yield proc, int(line.split(":")[2].split()[0])
    finally:
        proc.kill()
        proc.wait(timeout=10)


def test_killing_the_bridge_process_mid_stroke(
    pm: Any, tmp_path: Path, bridge_process: tuple[subprocess.Popen[str], int]
) -> None:
    proc, port = bridge_process
    arm = make(pm, tmp_path, port=port, ready_move_s=0.1)
    killer = threading.Timer(1.0, os.kill, args=(proc.pid, signal.SIGKILL))
    killer.start()
    started = time.monotonic()
    try:
        with pytest.raises(HardwareError, match=f"127.0.0.1:{port}") as info:
            arm.execute(ROLL)
        assert time.monotonic() - started < 5.5  # well before the 6.5 s stroke would end
        assert "stops the arm" in str(info.value)
    finally:
        killer.cancel()
        arm.close()


def test_a_new_run_can_connect_right_after_the_last_one_closed(pm: Any, tmp_path: Path) -> None:
    with running_bridge() as bridge:
        for _ in range(3):
            arm = make(pm, tmp_path, port=bridge.address[1], ready_move_s=0.1)
            assert arm.execute(ROLL).ok
            arm.close()
        assert len(bridge.backend.world.strokes) == 3
