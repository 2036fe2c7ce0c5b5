"""Sensor ``replay``: the frames of a recording, in order (``sensor=replay
sensor.recording=PATH``). With actuator ``replay`` the run re-plans every recorded
iteration on the recorded clock (see dough_framework/recording/replay_session.py)."""

from __future__ import annotations

from dataclasses import dataclass

from dough_framework import hookimpl
from dough_framework.context import RunContext
from dough_framework.recording.replay_session import REPLAY, ReplaySession, session
from dough_framework.registry import Params, Register
from dough_framework.types import Frame


@dataclass
class ReplaySensorParams(Params):
    """``recording``: path of the recording (.mcap) whose frames are played."""

    name: str = REPLAY
    recording: str = ""


class ReplaySensor:
    """Serves recorded frames (colour, depth, intrinsics, extrinsics, cloud, tactile)."""

    def __init__(self, replay: ReplaySession) -> None:
        self.replay = replay

    def capture(self) -> Frame:
        return self.replay.capture()

    def close(self) -> None:
        """Nothing to release: the recording was read when the run started."""


def make_replay_sensor(params: ReplaySensorParams, ctx: RunContext) -> ReplaySensor:
    """Frames of a recording, in recorded order."""
    return ReplaySensor(session(ctx, params.recording))


@hookimpl
def dough_register_sensors(register: Register) -> None:
    register(REPLAY, make_replay_sensor, config=ReplaySensorParams)
