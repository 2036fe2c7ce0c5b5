"""Progress of a long command (calibration, sweeps, tactile, reports over many runs).

On a terminal, one bar that redraws itself in place (count, rate, elapsed time, time
left); otherwise (a pipe, a log file, CI) plain lines: the first step, every step with
a note, then at most one every ``PLAIN_EVERY_S`` seconds, and the last, so logs stay
readable. Wall-clock time is read here only, never inside the loop.
"""

from __future__ import annotations

import shutil
import sys
import time
from collections.abc import Callable
from types import TracebackType
from typing import TextIO

BAR_WIDTH = 20
#: Plain mode: the least time between two lines of steps without a note.
PLAIN_EVERY_S = 5.0


def duration(seconds: float) -> str:
    """``seconds`` as ``7 s``, ``1 min 05 s`` or ``2 h 03 min``."""
    seconds = max(int(round(seconds)), 0)
    minutes, secs = divmod(seconds, 60)
    hours, minutes = divmod(minutes, 60)
    if hours:
        return f"{hours} h {minutes:02d} min"
    return f"{minutes} min {secs:02d} s" if minutes else f"{secs} s"


def rate_text(done: int, elapsed_s: float, unit: str) -> str | None:
    """The rate so far (``2.1 runs/s`` or ``14.2 s/run``); None before the first step."""
    if done <= 0 or elapsed_s <= 0:
        return None
    per_s = done / elapsed_s
    single = unit.removesuffix("s") or "step"
    return f"{per_s:.2g} {unit}/s" if per_s >= 1 else f"{1 / per_s:.3g} s/{single}"


def time_left_s(done: int, total: int | None, elapsed_s: float) -> float | None:
    """Time left at the average rate so far (None: unknown total or nothing done)."""
    if total is None or done <= 0:
        return None
    return max(elapsed_s, 0.0) / done * max(total - done, 0)


def timing(done: int, total: int | None, elapsed_s: float, unit: str) -> list[str]:
    """The rate, elapsed and time-left parts of a progress line."""
    parts = [rate] if (rate := rate_text(done, elapsed_s, unit)) else []
    parts.append(f"{duration(elapsed_s)} elapsed")
    left = time_left_s(done, total, elapsed_s)
    parts.append("time left unknown" if left is None else f"about {duration(left)} left")
    return parts


def bar(fraction: float | None, width: int = BAR_WIDTH) -> str:
    """``[#######-------]`` for a fraction in [0, 1] (unknown: all dashes)."""
    filled = 0 if fraction is None else round(min(max(fraction, 0.0), 1.0) * width)
    return "[" + "#" * filled + "-" * (width - filled) + "]"


def is_terminal(stream: TextIO) -> bool:
    isatty = getattr(stream, "isatty", None)
    return bool(isatty and isatty())


def draw(stream: TextIO, line: str, fraction: float | None) -> None:
    """Redraw the bar line in place (a terminal only), cut to the terminal's width."""
    columns = shutil.get_terminal_size((100, 20)).columns
    text = f"{bar(fraction)} {line}"[: max(columns - 1, 10)]
    stream.write(f"\r\x1b[K{text}")
    stream.flush()


def clear(stream: TextIO) -> None:
    """Erase a drawn bar line (a terminal only)."""
    stream.write("\r\x1b[K")
    stream.flush()


class Progress:
    """Counts the steps of a long command: ``update()`` after each one, ``note(text)``
    for a line that stays; a context manager that ends the bar line."""

    def __init__(
        self,
        total: int | None,
        label: str,
        unit: str = "steps",
        stream: TextIO | None = None,
        tty: bool | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.total = total
        self.label = label
        self.unit = unit
        self.stream = sys.stderr if stream is None else stream
        self.tty = is_terminal(self.stream) if tty is None else tty
        self.clock = clock
        self.started = clock()
        self.done = 0
        self._drawn = False
        self._plain_at: float | None = None

    def line(self) -> str:
        """``label: 3/30 evaluations, 14.2 s/evaluation, 42 s elapsed, about 6 min left``."""
        total = "?" if self.total is None else str(self.total)
        elapsed = self.clock() - self.started
        parts = timing(self.done, self.total, elapsed, self.unit)
        return f"{self.label}: {self.done}/{total} {self.unit}, " + ", ".join(parts)

    def update(self, steps: int = 1, note: str = "") -> None:
        """Count ``steps`` more; ``note`` (one line) goes above the bar, or after the
        plain line."""
        self.done += steps
        if not self.tty:
            now = self.clock()
            due = self._plain_at is None or now - self._plain_at >= PLAIN_EVERY_S
            if note or due or self.done == self.total:
                self._plain_at = now
                print(self.line() + (f": {note}" if note else ""), file=self.stream, flush=True)
            return
        if note:
            self.note(note)
        self._draw()

    def note(self, text: str) -> None:
        """A line that stays (printed above the bar)."""
        if self.tty and self._drawn:
            clear(self.stream)
        print(text, file=self.stream, flush=True)
        if self.tty and self._drawn:
            self._draw()

    def _draw(self) -> None:
        fraction = None if not self.total else self.done / self.total
        draw(self.stream, self.line(), fraction)
        self._drawn = True

    def close(self) -> None:
        """End the bar line (a terminal keeps the last state)."""
        if self.tty and self._drawn:
            self.stream.write("\n")
            self.stream.flush()
        self._drawn = False

    def __enter__(self) -> Progress:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
