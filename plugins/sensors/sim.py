"""Sensor ``sim``: the overhead RGB-D camera of the simulated rig (``sensor=sim``).

It looks at the run's one :class:`~dough_framework.sim.world.SimWorld`, which it shares
with actuator ``sim``; its params are the scene: the plate grid, the moulded dough and
its seeded variations (``sensor.dough.*``), the camera (``sensor.camera.*``).
"""

from __future__ import annotations

from dataclasses import dataclass

from dough_framework import hookimpl
from dough_framework.context import RunContext
from dough_framework.registry import Params, Register
from dough_framework.sim.world import SceneParams, SimWorld, shared_world
from dough_framework.types import Frame


@dataclass
class SimSensorParams(SceneParams, Params):
    """The scene of the simulated rig (see :class:`~dough_framework.sim.world.SceneParams`)."""

    name: str = "sim"


class SimSensor:
    """Renders the simulated plate on every capture."""

    def __init__(self, world: SimWorld) -> None:
        self.world = world

    def capture(self) -> Frame:
        return self.world.capture()

    def close(self) -> None:
        """Nothing to release: the world lives as long as the run."""


def make_sim_sensor(params: SimSensorParams, ctx: RunContext) -> SimSensor:
    """The simulated D435i over the simulated plate."""
    world = shared_world(ctx)
    world.attach_scene(params)  # hydrated by the registry: nested params are dataclasses
    return SimSensor(world)


@hookimpl
def dough_register_sensors(register: Register) -> None:
    register("sim", make_sim_sensor, config=SimSensorParams)
