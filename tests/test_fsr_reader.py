"""The FSR reader against a fake board on a pty pair (the host side is the real code)."""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from dough_framework.plugins.sensors.tactile_fsr import FsrReader
from fake_fsr_board import FakeBoard

from dough_framework.errors import ConfigError, HardwareError
from dough_framework.hardware.fsr import Divider, adc_to_newtons
from dough_framework.plugin_manager import build_plugin_manager

DIVIDER = Divider(r_ref_ohm=3000.0, v_cc=5.0)


@pytest.fixture
def board() -> Iterator[FakeBoard]:
    b = FakeBoard()
    yield b
    b.close()


def open_reader(board: FakeBoard, **kw: float) -> FsrReader:
    return FsrReader(
        board.path,
        DIVIDER,
        ready_timeout_s=kw.get("ready_timeout_s", 2.0),
        stale_s=kw.get("stale_s", 0.5),
    )


def wait_for(pred: object, timeout_s: float = 2.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not pred():  # type: ignore[operator]
        assert time.monotonic() < deadline, "condition not met in time"
        time.sleep(0.005)


def test_the_reset_on_open_and_stale_output_are_handled(board: FakeBoard) -> None:
    board.streaming = True
    reader = open_reader(board)
    try:
        first = reader.wait_newer(-1.0, 2.0)
        assert first.seq == 0  # nothing from before READY leaked through
        assert reader.stats.before_ready == 2  # the old line and the one cut by the reset
        assert reader.stats.firmware_version == "1.0.0"
        wait_for(lambda: reader.stats.readings >= 20)
        latest = reader.latest()
        assert latest.adc == 512
        assert latest.force_n == pytest.approx(adc_to_newtons(512, DIVIDER))
        assert latest.resistance_ohm == pytest.approx(3000.0 * (1023 - 512) / 512)
        assert reader.stats.garbage == 0
        assert reader.stats.dropped == 0
    finally:
        reader.close()


def test_garbage_partial_lines_and_gaps_are_counted(board: FakeBoard) -> None:
    reader = open_reader(board)
    try:
        board.write(b"F,0,100\r\nF,1,101\r\n")
        board.write(b"\x00\xffnoise\r\n")  # line noise
        board.write(b"F,abc,12\r\n")  # not a number
        board.write(b"F,2,4000\r\n")  # beyond the 10-bit ADC
        board.write(b"F,2\r\n")  # partial
        board.write(b"x" * 100)  # a run with no newline at all
        board.write(b"\r\nF,5,103\r\n")  # seq 2..4 lost
        wait_for(lambda: reader.stats.readings >= 3)
        assert [r.seq for r in reader.history()] == [0, 1, 5]
        assert reader.stats.garbage == 5  # noise, abc, 4000, partial, overlong
        assert reader.stats.dropped == 3
        assert reader.latest().adc == 103
    finally:
        reader.close()


def test_a_reset_mid_stream_restarts_the_sequence(board: FakeBoard) -> None:
    board.streaming = True
    reader = open_reader(board)
    try:
        wait_for(lambda: reader.stats.readings >= 30)
        board.reset()
        wait_for(lambda: reader.stats.resets == 1)
        time.sleep(0.02)
        assert reader.stats.resets == 1
        mark = reader.latest().stamp
        after = reader.wait_newer(mark, 2.0)
        assert after.seq < 30  # counting again from 0
        assert reader.stats.dropped == 0
        stamps = [r.stamp for r in reader.collect(0.05)]
        assert stamps == sorted(stamps) and len(stamps) >= 2
    finally:
        reader.close()


def test_unplugging_raises_a_hardware_error(board: FakeBoard) -> None:
    board.streaming = True
    reader = open_reader(board)
    try:
        wait_for(lambda: reader.stats.readings >= 5)
        board.unplug()
        with pytest.raises(HardwareError, match="disconnected"):
            reader.wait_newer(time.monotonic() + 10.0, 2.0)
        with pytest.raises(HardwareError, match=board.path):
            reader.latest()
    finally:
        reader.close()


def test_a_silent_board_goes_stale(board: FakeBoard) -> None:
    reader = open_reader(board, stale_s=0.1)
    try:
        board.write(b"F,0,300\r\n")
        wait_for(lambda: reader.stats.readings == 1)
        time.sleep(0.15)
        with pytest.raises(HardwareError, match="no reading for 0.1 s"):
            reader.latest()
    finally:
        reader.close()


def test_no_ready_line_is_a_clear_error() -> None:
    board = FakeBoard(resets_on_open=False)
    board.streaming = True  # streams readings but never announces itself
    try:
        with pytest.raises(HardwareError, match="no 'READY,fsr_reader") as info:
            open_reader(board, ready_timeout_s=0.3)
        assert "115200" in str(info.value) and "firmware/fsr_reader" in str(info.value)
    finally:
        board.close()


def test_a_board_that_did_not_reset_is_asked_for_its_ready_line() -> None:
    board = FakeBoard(resets_on_open=False, answers_poke=True)
    try:
        reader = open_reader(board, ready_timeout_s=0.6)
        assert board.pokes == 1
        reader.close()
    finally:
        board.close()


def test_a_missing_port_names_the_port_and_the_dialout_group() -> None:
    with pytest.raises(HardwareError, match="/dev/ttyNOPE0.*dialout"):
        FsrReader("/dev/ttyNOPE0", DIVIDER, ready_timeout_s=0.1)


def test_sensor_tactile_fsr_puts_the_force_on_the_camera_frames(
    board: FakeBoard, tmp_path: Path
) -> None:
    pm = build_plugin_manager()
    ctx = pm.context({}, 0, tmp_path)
    board.adc = 700
    board.streaming = True
    sensor = pm.registry("sensors").create(
        "tactile_fsr", ctx, {"port": board.path, "camera": "sim", "ready_timeout_s": 2.0}
    )
    try:
        wait_for(lambda: sensor.reader.stats.readings >= 3)
        frame = sensor.capture()
        assert frame.depth is not None and frame.color.ndim == 3  # the sim camera's frame
        assert frame.tactile_n == pytest.approx(adc_to_newtons(700, DIVIDER))
        board.unplug()
        time.sleep(0.1)
        with pytest.raises(HardwareError, match="disconnected"):
            sensor.capture()
    finally:
        sensor.close()
    with pytest.raises(ConfigError, match="must name a camera"):
        pm.registry("sensors").create("tactile_fsr", ctx, {"camera": "tactile_fsr"})
