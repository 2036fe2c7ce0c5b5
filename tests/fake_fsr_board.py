"""A fake FSR board (firmware/fsr_reader) on the master side of a pty pair."""

from __future__ import annotations

import fcntl
import os
import select
import struct
import termios
import threading
import time
import tty
from collections.abc import Callable


def line(payload: bytes, checksum: bool = True) -> bytes:
    """One line as firmware 1.1.0 sends it (``*XX``: the XOR of the payload bytes),
    or as 1.0.x did (no checksum)."""
    if not checksum:
        return payload + b"\r\n"
    total = 0
    for byte in payload:
        total ^= byte
    return payload + b"*%02X\r\n" % total


class FakeBoard:
    """The board side of a pty pair, run by a daemon thread.

    The master is in packet mode, so the board sees the host open the port (pyserial
    flushes its input then: ``TIOCPKT_FLUSHREAD``), the pty's stand-in for the UNO's
    DTR reset. On open the board sends what a real one may still have buffered (an old
    line and one cut off), pauses like the bootloader, announces READY and streams
    ``F,<seq>,<adc>`` from 0 when ``streaming``. It answers ``?`` with READY when
    ``answers_poke`` (a board that does not reset on open). ``checksum`` false makes it
    firmware 1.0.0 (lines without ``*XX``), else 1.1.0.
    """

    def __init__(
        self, resets_on_open: bool = True, answers_poke: bool = False, checksum: bool = True
    ) -> None:
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        fcntl.ioctl(self.master, termios.TIOCPKT, struct.pack("i", 1))
        self.path = os.ttyname(self.slave)
        self.resets_on_open = resets_on_open
        self.checksum = checksum
        self.ready = line(b"READY,fsr_reader," + (b"1.1.0" if checksum else b"1.0.0"), checksum)
        self.answers_poke = answers_poke
        self.pokes = 0
        self.seq = 0
        self.adc = 512
        self.adc_source: Callable[[], int] | None = None  # overrides adc when set
        self.streaming = False
        self.unplugged = False
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def line(self, payload: bytes) -> bytes:
        """``payload`` as a line of this board's firmware."""
        return line(payload, self.checksum)

    def write(self, data: bytes) -> None:
        with self._lock:
            if not self.unplugged:
                os.write(self.master, data)

    def reset(self) -> None:
        """The bootloader pause, then READY and counting from 0."""
        time.sleep(0.03)
        with self._lock:
            self.seq = 0
            if not self.unplugged:
                os.write(self.master, self.ready)

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                ready = not self.unplugged and select.select([self.master], [], [], 0.002)[0]
                packet = os.read(self.master, 256) if ready else b""
            except OSError:  # unplugged meanwhile: the master was closed under us
                if not self.unplugged:
                    raise
                continue
            if packet:
                if packet[0] & termios.TIOCPKT_FLUSHREAD and self.resets_on_open:
                    self.write(self.line(b"F,901,100") + b"F,902,1")
                    self.reset()
                if packet[0] == 0 and b"?" in packet[1:] and self.answers_poke:
                    self.pokes += 1
                    self.write(self.ready)
            if self.streaming:
                with self._lock:
                    adc = self.adc if self.adc_source is None else self.adc_source()
                    data = self.line(b"F,%d,%d" % (self.seq, adc))
                    self.seq += 1
                self.write(data)
                time.sleep(0.002)

    def unplug(self) -> None:
        with self._lock:
            self.unplugged = True
            os.close(self.master)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        if not self.unplugged:
            os.close(self.master)
        os.close(self.slave)
