"""Actuator ``sim``: the simulated WidowX-250s rolling the simulated dough
(``actuator=sim``).

It acts on the run's one :class:`~dough_framework.sim.world.SimWorld`, shared with
sensor ``sim``; its params are the arm's vertical compliance (the press is
force-limited, see :mod:`dough_framework.sim.press`), the pin and the motion timing.
"""

from __future__ import annotations

from dataclasses import dataclass

from dough_framework import hookimpl
from dough_framework.context import RunContext
from dough_framework.registry import Params, Register
from dough_framework.sim.world import ArmParams, SimWorld, shared_world
from dough_framework.types import FloatArray, RollResult, Stroke


@dataclass
class SimActuatorParams(ArmParams, Params):
    """The simulated arm (see :class:`~dough_framework.sim.world.ArmParams`)."""

    name: str = "sim"


class SimActuator:
    """Plans each stroke on the arm model and rolls the simulated dough."""

    def __init__(self, world: SimWorld) -> None:
        self.world = world

    def now(self) -> float:
        return self.world.now()

    def execute(self, stroke: Stroke) -> RollResult:
        return self.world.execute(stroke)

    def move_to(self, pose: FloatArray, duration_s: float) -> None:
        """Move the end effector to ``pose`` (4x4); raises Unreachable when it cannot."""
        self.world.move_to(pose, duration_s)

    def close(self) -> None:
        """Nothing to stop: a simulated arm never moves on its own."""


def make_sim_actuator(params: SimActuatorParams, ctx: RunContext) -> SimActuator:
    """The simulated arm on the simulated plate."""
    world = shared_world(ctx)
    world.attach_arm(params)  # hydrated by the registry: nested params are dataclasses
    return SimActuator(world)


@hookimpl
def dough_register_actuators(register: Register) -> None:
    register("sim", make_sim_actuator, config=SimActuatorParams)
