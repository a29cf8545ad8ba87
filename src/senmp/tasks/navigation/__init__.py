"""Robot navigation (thesis §7.3): a simulated Nomad Super Scout in office worlds.

The system ``<robotserver>`` is :data:`.spec.SYSTEM`, named by ``senmp.tasks.SYSTEMS``;
importing this package registers the Gymnasium environment ``senmp/Navigation-v0``. The
simulator (:class:`Simulator`) is compiled with Numba; worlds come from small text files or
ROS ``map_server`` maps (:func:`load_world`); the robot server and its client (:mod:`.server`,
:mod:`.client`) put the simulator, or a real robot, behind a TCP protocol; :func:`drive_world`
drives an evolved controller through a world without evolution (§7.3.3).
"""

from senmp.tasks.navigation.env import ENV_ID, NavigationEnv, register_env
from senmp.tasks.navigation.realworld import DriveResult, drive_world
from senmp.tasks.navigation.robot import RobotError, RobotSpec
from senmp.tasks.navigation.rosmap import MapError
from senmp.tasks.navigation.simulator import Simulator
from senmp.tasks.navigation.task import NavigationTask, Turns
from senmp.tasks.navigation.turns import turn_fitness
from senmp.tasks.navigation.world import (
    DEFAULT_WORLD,
    World,
    WorldError,
    load_world,
    shipped_worlds,
)

register_env()

__all__ = [
    "DEFAULT_WORLD", "DriveResult", "ENV_ID", "MapError", "NavigationEnv", "NavigationTask",
    "RobotError", "RobotSpec", "Simulator", "Turns", "World", "WorldError", "drive_world",
    "load_world", "register_env", "shipped_worlds", "turn_fitness",
]
