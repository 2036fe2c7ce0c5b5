"""The FSR reader against a fake board on a pty pair (the host side is the real code)."""

from __future__ import annotations

import dataclasses
import json
import math
import shutil
import subprocess
import time
import warnings
from collections.abc import Iterator
from pathlib import Path

import pytest
from dough_framework.plugins.sensors.tactile_fsr import FsrReader, TactileCamera, split_checksum
from fake_fsr_board import FakeBoard, line

from dough_framework.context import RunContext
from dough_framework.errors import ConfigError, HardwareError
from dough_framework.hardware.fsr import Divider, adc_to_newtons, full_scale_newtons
from dough_framework.plugin_manager import DoughPluginManager, build_plugin_manager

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
        # The old line and the one cut by the reset, and any line the streaming board sent
        # after pyserial's flush on open but before it saw the flush (a race under load).
        assert reader.stats.before_ready >= 2
        assert reader.stats.firmware_version == "1.1.0" and reader.stats.checksummed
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
        board.write(board.line(b"F,0,100") + board.line(b"F,1,101"))
        board.write(b"\x00\xffnoise\r\n")  # line noise: no checksum
        board.write(board.line(b"F,abc,12"))  # a good checksum, not a number
        board.write(board.line(b"F,2,4000"))  # beyond the 10-bit ADC
        board.write(b"F,2\r\n")  # partial: no checksum
        board.write(b"x" * 100)  # a run with no newline at all
        board.write(b"\r\n" + board.line(b"F,5,103"))  # seq 2..4 lost
        wait_for(lambda: reader.stats.readings >= 3)
        assert [r.seq for r in reader.history()] == [0, 1, 5]
        assert reader.stats.garbage == 3  # abc, 4000, overlong
        assert reader.stats.corrupt == 2  # noise, partial
        assert reader.stats.dropped == 3
        assert reader.latest().adc == 103 and reader.latest().checked
    finally:
        reader.close()


def test_a_corrupted_line_is_rejected_by_its_checksum(board: FakeBoard) -> None:
    reader = open_reader(board)
    try:
        assert reader.stats.checksummed and reader.stats.firmware_version == "1.1.0"
        good = board.line(b"F,1,512")
        board.write(board.line(b"F,0,500"))
        board.write(good.replace(b"512", b"712"))  # one flipped bit in a digit
        board.write(good.replace(b"F,1,512", b"F,1,51"))  # a digit lost
        board.write(b"F,1,512*ZZ\r\n")  # the checksum itself garbled
        board.write(b"F,1,512\r\n")  # no checksum from a checksumming board
        board.write(board.line(b"F,2,520"))
        wait_for(lambda: reader.stats.readings >= 2)
        assert [(r.seq, r.adc) for r in reader.history()] == [(0, 500), (2, 520)]
        assert reader.stats.corrupt == 4 and reader.stats.garbage == 0
        assert all(r.checked for r in reader.history())
    finally:
        reader.close()


def test_old_firmware_without_checksums_is_read_flagged_with_one_warning() -> None:
    board = FakeBoard(checksum=False)
    board.streaming = True
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            reader = open_reader(board)
            try:
                wait_for(lambda: reader.stats.readings >= 20)
                latest = reader.latest()
                assert latest.adc == 512 and not latest.checked
                assert not reader.stats.checksummed and reader.stats.firmware_version == "1.0.0"
                assert reader.stats.corrupt == 0 and reader.stats.garbage == 0
                board.write(line(b"F,99999,100"))  # a checksummed line is still checked
                wait_for(lambda: any(r.seq == 99999 for r in reader.history()))
                assert next(r for r in reader.history() if r.seq == 99999).checked
            finally:
                reader.close()
        fsr_warnings = [w for w in caught if "sends no checksums" in str(w.message)]
        assert len(fsr_warnings) == 1 and board.path in str(fsr_warnings[0].message)
    finally:
        board.close()


def test_a_saturated_reading_is_finite_flagged_and_valid_json(board: FakeBoard) -> None:
    board.adc = 1023
    board.streaming = True
    reader = open_reader(board)
    try:
        wait_for(lambda: reader.stats.readings >= 3)
        latest = reader.latest()
        assert latest.saturated and latest.force_n == full_scale_newtons(DIVIDER)
        assert math.isfinite(latest.force_n) and latest.resistance_ohm == 0.0
        assert "Infinity" not in json.dumps(dataclasses.asdict(latest), allow_nan=False)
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
        board.write(board.line(b"F,0,300"))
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


def streaming_sensor(
    board: FakeBoard, tmp_path: Path, adc: int
) -> tuple[DoughPluginManager, RunContext, TactileCamera]:
    """A plugin manager, its run context and a ``tactile_fsr`` sensor (on the sim camera)
    reading ``board`` while it streams ``adc``."""
    pm = build_plugin_manager()
    ctx = pm.context({}, 0, tmp_path)
    board.adc = adc
    board.streaming = True
    sensor = pm.registry("sensors").create(
        "tactile_fsr", ctx, {"port": board.path, "camera": "sim", "ready_timeout_s": 2.0}
    )
    return pm, ctx, sensor


def test_sensor_tactile_fsr_puts_the_force_on_the_camera_frames(
    board: FakeBoard, tmp_path: Path
) -> None:
    pm, ctx, sensor = streaming_sensor(board, tmp_path, adc=700)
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


def test_a_saturated_reading_reaches_the_recording_flagged(
    board: FakeBoard, tmp_path: Path
) -> None:
    from mcap.reader import make_reader

    from dough_framework.recording.reader import read_recording
    from dough_framework.recording.writer import RecordingWriter

    _, _, sensor = streaming_sensor(board, tmp_path, adc=1023)
    try:
        wait_for(lambda: sensor.reader.stats.readings >= 3)
        frame = sensor.capture()
    finally:
        sensor.close()
    assert frame.tactile_saturated and frame.tactile_n == full_scale_newtons(DIVIDER)
    path = tmp_path / "saturated.mcap"
    writer = RecordingWriter(path)
    writer.write_run(0, {}, [])
    writer.write_frame(frame)
    writer.end_chunk()
    writer.close("max rolls", 0)
    with open(path, "rb") as f:
        metas = [
            json.loads(m.data, parse_constant=lambda name: pytest.fail(f"{name} in the file"))
            for _, channel, m in make_reader(f).iter_messages()
            if channel.topic == "/dough/frame"
        ]
    assert metas[0]["tactile_saturated"] is True and math.isfinite(metas[0]["tactile_n"])
    back = read_recording(path).frames[0]
    assert back.tactile_saturated and back.tactile_n == frame.tactile_n


ARDUINO_STUB = """
#include <stdint.h>
#include <stdio.h>
#include <string>
#define A0 14
struct SerialPort {
  std::string out;
  void begin(unsigned long) {}
  int available() { return 0; }
  int read() { return -1; }
  void print(const char *s) { out += s; }
  void print(char c) { out += c; }
  void println(const char *s) { out += s; out += "\\r\\n"; }
  void println(char c) { out += c; out += "\\r\\n"; }
};
static SerialPort Serial;
static unsigned long now_ms = 0;
unsigned long millis() { return now_ms += 20; }
static int counts[] = {0, 512, 1023, 77};
static int conversions = -1;  // setup() discards the first conversion
int analogRead(uint8_t) {
  int k = conversions++;
  return k < 0 ? 0 : counts[(k / 4) % 4];
}
"""


@pytest.mark.skipif(shutil.which("g++") is None, reason="needs g++ to build the sketch")
def test_the_firmware_lines_pass_the_reader_checksum(tmp_path: Path) -> None:
    """The sketch itself, built for the host against a stand-in of the Arduino API: its
    READY and reading lines carry checksums the reader accepts."""
    sketch = Path(__file__).resolve().parents[1] / "firmware" / "fsr_reader" / "fsr_reader.ino"
    (tmp_path / "main.cpp").write_text(
        ARDUINO_STUB
        + f'#include "{sketch}"\n'
        + "int main() { setup(); for (int i = 0; i < 5; i++) loop();"
        + " fputs(Serial.out.c_str(), stdout); }\n"
    )
    subprocess.run(
        ["g++", "-Wall", "-Werror", "-o", str(tmp_path / "sketch"), str(tmp_path / "main.cpp")],
        check=True,
        timeout=120,
    )
    out = subprocess.run(
        [str(tmp_path / "sketch")], check=True, capture_output=True, timeout=10
    ).stdout
    lines = out.split(b"\r\n")
    assert lines[-1] == b"" and len(lines) == 7
    checked = [split_checksum(line) for line in lines[:-1]]
    assert all(good for _, good in checked)
    assert [payload for payload, _ in checked] == [
        b"READY,fsr_reader,1.1.0",
        b"F,0,0",
        b"F,1,512",
        b"F,2,1023",
        b"F,3,77",
        b"F,4,0",
    ]
