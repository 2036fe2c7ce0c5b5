"""Actuator ``replay``: the recorded clock and roll results of a recording; every
stroke it is asked to execute is compared with the recorded one (a divergence is
warned about when the run ends)."""

from __future__ import annotations

import warnings
from dataclasses import dataclass

from dough_framework import hookimpl
from dough_framework.context import RunContext
from dough_framework.recording.reader import RecordingWarning
from dough_framework.recording.replay_session import REPLAY, TOLERANCE, ReplaySession, session
from dough_framework.registry import Params, Register
from dough_framework.types import RollResult, Stroke
from dough_framework.validation import bounded


@dataclass
class ReplayActuatorParams(Params):
    """``recording``: the recording (empty: the replay sensor's); ``tolerance``:
    relative and absolute tolerance when comparing strokes."""

    name: str = REPLAY
    recording: str = ""
    tolerance: float = bounded(TOLERANCE, ge=0.0)


class ReplayActuator:
    """Answers with what the recorded actuator did."""

    def __init__(self, replay: ReplaySession) -> None:
        self.replay = replay

    def now(self) -> float:
        return self.replay.now()

    def execute(self, stroke: Stroke) -> RollResult:
        return self.replay.execute(stroke)

    def close(self) -> None:
        found = self.replay.divergences
        if found:
            warnings.warn(
                RecordingWarning(
                    f"{len(found)} stroke fields differ from {self.replay.recording.path}; "
                    f"first: {found[0]}"
                ),
                stacklevel=2,
            )


def make_replay_actuator(params: ReplayActuatorParams, ctx: RunContext) -> ReplayActuator:
    """The recorded clock and roll results; strokes are compared with the recorded ones."""
    path = params.recording or str(ctx.section("sensor").get("recording", ""))
    replay = session(ctx, path)
    replay.tolerance = params.tolerance
    return ReplayActuator(replay)


@hookimpl
def dough_register_actuators(register: Register) -> None:
    register(REPLAY, make_replay_actuator, config=ReplayActuatorParams)
