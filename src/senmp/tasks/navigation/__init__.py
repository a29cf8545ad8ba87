"""Robot navigation (SPEC §6.3, thesis §7.3): a simulated Nomad Super Scout in office worlds.

The simulator (:class:`Simulator`) is compiled with Numba; worlds come from small text files or
ROS ``map_server`` maps (:func:`load_world`).
"""

from senmp.tasks.navigation.robot import RobotError, RobotSpec
from senmp.tasks.navigation.rosmap import MapError
from senmp.tasks.navigation.simulator import Simulator
from senmp.tasks.navigation.world import (
    DEFAULT_WORLD,
    World,
    WorldError,
    load_world,
    shipped_worlds,
)

__all__ = [
    "DEFAULT_WORLD", "MapError", "RobotError", "RobotSpec", "Simulator", "World", "WorldError",
    "load_world", "shipped_worlds",
]
