"""Stop when the dough has separated into pieces (as the real kinetic-sand runs did)."""

from __future__ import annotations

from dough_framework import hookimpl
from dough_framework.context import RunContext
from dough_framework.types import IterationRecord, Observation


@hookimpl
def dough_should_stop(
    record: IterationRecord, observation: Observation | None, ctx: RunContext
) -> str | None:
    """Stop when more than ``stop.max_fragments`` pieces of at least
    ``stop.min_fragment_area_m2`` are seen."""
    params = ctx.run.stop
    if observation is None or not params.enabled:
        return None
    min_area = params.min_fragment_area_m2
    pieces = sum(1 for area in observation.fragment_areas_m2 if area >= min_area)
    if pieces > params.max_fragments:
        return f"fragmented: {pieces} pieces"
    return None
