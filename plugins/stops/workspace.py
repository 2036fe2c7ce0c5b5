"""Refuse any stroke that leaves the configured workspace box (checked before motion)."""

from __future__ import annotations

from dough_framework import hookimpl
from dough_framework.config import WorkspaceParams
from dough_framework.context import RunContext
from dough_framework.types import Stroke


def outside_workspace(stroke: Stroke, box: WorkspaceParams) -> str | None:
    """Why ``stroke`` leaves ``box`` (start or end, which axis), or None when inside."""
    for label, (x, y, z) in (("start", stroke.start), ("end", stroke.end)):
        why = box.violation(x, y, z)
        if why is not None:
            return f"{label} {why}"
    return None


@hookimpl(trylast=True)
def dough_veto_stroke(stroke: Stroke, ctx: RunContext) -> str | None:
    """The workspace box of ``workspace`` in the run config."""
    return outside_workspace(stroke, ctx.run.workspace)
