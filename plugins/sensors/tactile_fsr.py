"""Sensor ``tactile_fsr``: the FSR tactile sensor on an Arduino (firmware/fsr_reader).

Two ways to use it:

- standalone, :class:`FsrReader` (what ``dough tactile`` uses): opens the serial port,
  waits for the board's ``READY`` line (opening the port resets an UNO), then a reader
  thread parses ``F,<seq>,<adc>*XX`` lines into :class:`TactileReading` values with
  force from ``dough_framework.hardware.fsr`` and monotonic timestamps;
- as the run's sensor, ``sensor=tactile_fsr sensor.camera=realsense``: it wraps the
  camera sensor named by ``camera`` (built with ``camera_params``) and writes the latest
  force into each frame's ``tactile_n`` (and ``tactile_saturated``), so recordings keep
  the tactile reading of every capture.

Firmware 1.1.0 ends every line with ``*XX``, the XOR of the payload bytes in two hex
digits (NMEA style); a line whose checksum does not match, or that lacks one after a
checksummed ``READY``, is rejected (``LinkStats.corrupt``). Firmware 1.0.x sent no
checksums: its lines are still read, flagged (``TactileReading.checked`` false), with
one warning per reader.

The port is anything ``serial.serial_for_url`` opens: a device path (``/dev/ttyACM0``),
``socket://host:port`` (a serial-over-TCP server), ``loop://``.
"""

from __future__ import annotations

import collections
import contextlib
import functools
import operator
import re
import threading
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import serial

from dough_framework import hookimpl
from dough_framework.context import RunContext
from dough_framework.errors import ConfigError, HardwareError
from dough_framework.hardware.clock import monotonic_clock
from dough_framework.hardware.fsr import (
    Divider,
    adc_to_voltage,
    reading_newtons,
    voltage_to_resistance,
)
from dough_framework.registry import Params
from dough_framework.types import Frame

BAUDRATE = 115200  # the one rate of firmware/fsr_reader
READY_TAG = b"READY,fsr_reader,"
_READING_RE = re.compile(rb"^F,(\d{1,10}),(\d{1,5})$")
_VERSION_RE = re.compile(rb"^[0-9A-Za-z.+\-]{1,32}$")
_CHECKSUM_RE = re.compile(rb"^(.*)\*([0-9A-F]{2})$", re.DOTALL)
_MAX_LINE = 64  # bytes; longer runs without a newline are garbage


def checksum(payload: bytes) -> int:
    """The firmware's line checksum: the XOR of every payload byte."""
    return functools.reduce(operator.xor, payload, 0)


def split_checksum(line: bytes) -> tuple[bytes, bool | None]:
    """(payload, whether its ``*XX`` checksum matches); None when the line has none."""
    match = _CHECKSUM_RE.match(line)
    if match is None:
        return line, (False if b"*" in line else None)
    payload = match.group(1)
    return payload, checksum(payload) == int(match.group(2), 16)


@dataclass(frozen=True)
class TactileReading:
    """One line of the board, converted: raw count, divider voltage, FSR resistance,
    force (N), the board's sequence number and the host's monotonic stamp (s).

    ``force_n`` is always finite: a saturated count (``saturated``) stores the
    full-scale force, the least force it can mean. ``checked`` says the line carried a
    matching checksum (false only for firmware 1.0.x, which sends none).
    """

    seq: int
    adc: int
    voltage: float
    resistance_ohm: float
    force_n: float
    stamp: float
    saturated: bool
    checked: bool = True


@dataclass
class LinkStats:
    """Counters of the serial link: good readings, garbage or partial lines, lines
    rejected by their checksum (or lacking one from a checksumming firmware), readings
    lost (gaps in the sequence numbers), board resets seen, lines before the first
    ``READY``; the firmware's version and whether it sends checksums."""

    readings: int = 0
    garbage: int = 0
    corrupt: int = 0
    dropped: int = 0
    resets: int = 0
    before_ready: int = 0
    firmware_version: str = ""
    checksummed: bool = False


class FsrReader:
    """The FSR board on a serial port, read by a daemon thread.

    Raises :class:`HardwareError` when the port cannot be opened, no ``READY`` line comes
    within ``ready_timeout_s`` (after half of it the reader asks with ``?``), the board
    is unplugged, or no reading arrived for ``stale_s``.
    """

    def __init__(
        self,
        port: str,
        divider: Divider,
        *,
        baudrate: int = BAUDRATE,
        ready_timeout_s: float = 5.0,
        stale_s: float = 1.0,
        history: int = 4096,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.port = port
        self.divider = divider
        self.stale_s = stale_s
        self.stats = LinkStats()
        self._clock = clock
        self._readings: collections.deque[TactileReading] = collections.deque(maxlen=history)
        self._cond = threading.Condition()
        self._ready = threading.Event()
        self._stop = threading.Event()
        self._error: str | None = None
        self._last_seq: int | None = None
        try:
            self._serial = serial.serial_for_url(port, baudrate=baudrate, timeout=0.05)
        except (serial.SerialException, OSError, ValueError) as exc:
            raise HardwareError(
                f"FSR board: cannot open serial port {port!r} ({exc}); plug in the Arduino, "
                "check the port (ls /dev/ttyACM* /dev/ttyUSB*) and that you are in the "
                "'dialout' group (docs/HARDWARE.md)"
            ) from None
        self._poke_at = self._clock() + ready_timeout_s / 2.0
        self._thread = threading.Thread(target=self._run, name=f"fsr:{port}", daemon=True)
        self._thread.start()
        if not self._ready.wait(ready_timeout_s):
            error = self._error
            self.close()
            raise HardwareError(
                error
                or f"FSR board on {port}: no 'READY,fsr_reader,...' line within "
                f"{ready_timeout_s:g} s; flash firmware/fsr_reader/fsr_reader.ino and check "
                f"the baud rate ({baudrate})"
            )
        if not self.stats.checksummed:
            warnings.warn(
                f"FSR board on {port}: firmware {self.stats.firmware_version} sends no "
                "checksums, so a corrupted line cannot be told from a reading (its readings "
                "are flagged checked=False); flash firmware/fsr_reader/fsr_reader.ino",
                stacklevel=2,
            )

    # ------------------------------------------------------------ reader thread
    def _run(self) -> None:
        buffer = b""
        overlong = False
        poke_at: float | None = self._poke_at
        while not self._stop.is_set():
            try:
                if poke_at is not None and not self._ready.is_set() and self._clock() >= poke_at:
                    self._serial.write(b"?")
                    poke_at = None
                chunk = self._serial.read(max(1, self._serial.in_waiting))
            except (serial.SerialException, OSError, TypeError, AttributeError) as exc:
                if not self._stop.is_set():
                    self._fail(f"FSR board on {self.port} disconnected ({exc}); plug it back in")
                return
            if not chunk:
                continue
            lines = (buffer + chunk).split(b"\n")
            buffer = lines.pop()
            if overlong:  # drop the rest of an overlong line up to its newline
                if not lines:
                    buffer = b""
                    continue
                lines.pop(0)
                overlong = False
            for line in lines:
                self._handle_line(line.rstrip(b"\r"))
            if len(buffer) > _MAX_LINE:
                self._count_bad()
                buffer = b""
                overlong = True

    def _fail(self, message: str) -> None:
        with self._cond:
            self._error = message
            self._cond.notify_all()

    def _handle_line(self, line: bytes) -> None:
        if len(line) > _MAX_LINE:  # however it arrived, an overlong line is garbage
            self._count_bad()
            return
        at = line.find(READY_TAG)
        if at >= 0:
            if at > 0:  # a line cut off by the reset
                self._count_bad()
            self._handle_ready(line[at:])
            return
        if not self._ready.is_set():
            self.stats.before_ready += 1
            return
        payload, good = split_checksum(line)
        if good is False or (good is None and self.stats.checksummed):
            self.stats.corrupt += 1
            return
        match = _READING_RE.match(payload)
        if match is None:
            self.stats.garbage += 1
            return
        seq, adc = int(match.group(1)), int(match.group(2))
        if adc > self.divider.adc_max:
            self.stats.garbage += 1
            return
        if self._last_seq is not None:
            if seq > self._last_seq:
                self.stats.dropped += seq - self._last_seq - 1
            else:  # counting restarted without a READY line: a reset we did not see
                self.stats.resets += 1
        self._last_seq = seq
        reading = self._convert(seq, adc, self._clock(), checked=bool(good))
        with self._cond:
            self._readings.append(reading)
            self.stats.readings += 1
            self._cond.notify_all()

    def _count_bad(self) -> None:
        if self._ready.is_set():
            self.stats.garbage += 1
        else:
            self.stats.before_ready += 1

    def _handle_ready(self, line: bytes) -> None:
        """A ``READY,fsr_reader,<version>[*XX]`` line: its checksum, if any, decides
        whether the firmware's readings must carry one."""
        payload, good = split_checksum(line)
        version = payload[len(READY_TAG) :]
        if good is False or _VERSION_RE.match(version) is None:
            if good is False and self._ready.is_set():
                self.stats.corrupt += 1
            else:
                self._count_bad()
            return
        if self._ready.is_set():
            self.stats.resets += 1
        self.stats.firmware_version = version.decode("ascii")
        self.stats.checksummed = bool(good)
        self._last_seq = None
        self._ready.set()

    def _convert(self, seq: int, adc: int, stamp: float, checked: bool) -> TactileReading:
        voltage = adc_to_voltage(adc, self.divider)
        force, saturated = reading_newtons(adc, self.divider)
        return TactileReading(
            seq=seq,
            adc=adc,
            voltage=voltage,
            resistance_ohm=voltage_to_resistance(voltage, self.divider),
            force_n=force,
            stamp=stamp,
            saturated=saturated,
            checked=checked,
        )

    # ------------------------------------------------------------ public API
    def _check(self) -> None:
        if self._error is not None:
            raise HardwareError(self._error)

    def history(self) -> list[TactileReading]:
        """The readings kept so far (the newest ``history`` of them), oldest first."""
        with self._cond:
            self._check()
            return list(self._readings)

    def latest(self) -> TactileReading:
        """The newest reading; raises when the link failed or the newest is stale."""
        with self._cond:
            self._check()
            newest = self._readings[-1] if self._readings else None
        if newest is None or self._clock() - newest.stamp > self.stale_s:
            raise HardwareError(
                f"FSR board on {self.port}: no reading for {self.stale_s:g} s; check the "
                "cable and that firmware/fsr_reader is running"
            )
        return newest

    def wait_newer(self, stamp: float, timeout_s: float) -> TactileReading:
        """The first reading stamped after ``stamp``, waiting at most ``timeout_s``."""
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while True:
                self._check()
                if self._readings and self._readings[-1].stamp > stamp:
                    return next(r for r in self._readings if r.stamp > stamp)
                left = deadline - time.monotonic()
                if left <= 0:
                    raise HardwareError(
                        f"FSR board on {self.port}: no reading within {timeout_s:g} s"
                    )
                self._cond.wait(left)

    def collect(self, duration_s: float) -> list[TactileReading]:
        """Every reading of the next ``duration_s`` seconds (raises when there is none)."""
        start = self._clock()
        end = start + duration_s
        with self._cond:
            while (left := end - self._clock()) > 0:
                self._check()
                self._cond.wait(left)
            self._check()
            window = [r for r in self._readings if start < r.stamp <= end]
        if not window:
            raise HardwareError(
                f"FSR board on {self.port}: no reading within {duration_s:g} s; check the "
                "cable and that firmware/fsr_reader is running"
            )
        return window

    def close(self) -> None:
        """Stop the reader thread and close the port."""
        self._stop.set()
        self._thread.join(timeout=2.0)
        with contextlib.suppress(serial.SerialException, OSError):
            self._serial.close()


class TactileCamera:
    """A camera sensor whose frames also carry the latest FSR force (``tactile_n``, and
    ``tactile_saturated`` when it is the full-scale lower bound)."""

    def __init__(self, camera: Any, reader: FsrReader) -> None:
        self.camera = camera
        self.reader = reader

    def capture(self) -> Frame:
        frame: Frame = self.camera.capture()
        reading = self.reader.latest()
        frame.tactile_n = reading.force_n
        frame.tactile_saturated = reading.saturated
        return frame

    def close(self) -> None:
        try:
            self.camera.close()
        finally:
            self.reader.close()


@dataclass
class TactileFsrParams(Params):
    """The FSR board's port and divider, and the camera whose frames carry its force."""

    name: str = "tactile_fsr"
    port: str = "/dev/ttyACM0"
    r_ref_ohm: float = 3000.0
    v_cc: float = 5.0
    adc_max: int = 1023
    ready_timeout_s: float = 5.0
    stale_s: float = 1.0
    camera: str = "realsense"
    camera_params: dict[str, Any] = field(default_factory=dict)

    def divider(self) -> Divider:
        return Divider(r_ref_ohm=self.r_ref_ohm, v_cc=self.v_cc, adc_max=self.adc_max)


def open_reader(params: TactileFsrParams, clock: Callable[[], float]) -> FsrReader:
    """An :class:`FsrReader` for ``params`` (validated)."""
    if params.r_ref_ohm <= 0 or params.v_cc <= 0 or params.adc_max <= 0:
        raise ConfigError("tactile_fsr: r_ref_ohm, v_cc and adc_max must be positive")
    return FsrReader(
        params.port,
        params.divider(),
        ready_timeout_s=params.ready_timeout_s,
        stale_s=params.stale_s,
        clock=clock,
    )


def make_tactile_fsr(params: TactileFsrParams, ctx: RunContext) -> TactileCamera:
    """The camera ``params.camera`` with the FSR force in every frame."""
    if params.camera == params.name:
        raise ConfigError("tactile_fsr: sensor.camera must name a camera sensor, e.g. realsense")
    camera = ctx.create("sensors", {**params.camera_params, "name": params.camera})
    try:
        reader = open_reader(params, monotonic_clock(ctx))
    except BaseException:
        camera.close()
        raise
    return TactileCamera(camera, reader)


@hookimpl
def dough_register_sensors(register: Any) -> None:
    register(
        "tactile_fsr",
        make_tactile_fsr,
        config=TactileFsrParams,
        description="FSR tactile sensor (Arduino, firmware/fsr_reader) on a camera's frames",
    )
