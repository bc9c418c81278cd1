"""The simulated office world: floor plans, pymunk physics, robot, people, 2-D laser, renderer.

``Floor.load("office")`` reads a bundled floor plan; ``World(floor, config, seed)`` simulates it.
See ``docs/world.md``.
"""

from dmarm_gym.world.floor import Floor, Furniture, PeopleGroup, Region
from dmarm_gym.world.laser import Laser
from dmarm_gym.world.world import LASER_FILTER, StepInfo, World

__all__ = ["Floor", "Furniture", "LASER_FILTER", "Laser", "PeopleGroup", "Region", "StepInfo",
           "World"]
