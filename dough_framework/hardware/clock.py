"""The clock of a run on real hardware: monotonic seconds since its first device opened.

Real sensors and the real arm stamp their data on one clock so frames, tactile readings
and strokes line up; it is the monotonic clock (never the wall clock), with its origin
shared through the run's context.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from dough_framework.context import RunContext

_ORIGIN_KEY = "hardware_clock_origin"


def monotonic_clock(ctx: RunContext) -> Callable[[], float]:
    """Seconds since the first call of this function in the run (``time.monotonic``)."""
    origin = ctx.devices.shared(_ORIGIN_KEY, float, time.monotonic)
    return lambda: time.monotonic() - origin
