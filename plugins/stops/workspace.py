"""Refuse any stroke that leaves the configured workspace box (checked before motion)."""

from __future__ import annotations

import math

from dough_framework import hookimpl
from dough_framework.config import WorkspaceParams
from dough_framework.context import RunContext
from dough_framework.types import Stroke


def outside_workspace(stroke: Stroke, box: WorkspaceParams) -> str | None:
    """Why ``stroke`` leaves ``box`` (start or end, which axis), or None when inside."""
    for label, (x, y, z) in (("start", stroke.start), ("end", stroke.end)):
        if not all(math.isfinite(v) for v in (x, y, z)):
            return f"{label} point ({x}, {y}, {z}) is not finite"
        for axis, value, lo, hi in (
            ("x", x, box.x_min, box.x_max),
            ("y", y, box.y_min, box.y_max),
            ("z", z, box.z_min, box.z_max),
        ):
            if not lo <= value <= hi:
                return (
                    f"{label} {axis} = {value:.4f} m is outside the workspace "
                    f"[{lo:.3f}, {hi:.3f}] m"
                )
    return None


@hookimpl(trylast=True)
def dough_veto_stroke(stroke: Stroke, ctx: RunContext) -> str | None:
    """The workspace box of ``workspace`` in the run config."""
    return outside_workspace(stroke, WorkspaceParams(**ctx.section("workspace")))
