"""``senmp/Navigation-v0``: one navigation turn as a Gymnasium environment.

The same simulator as the task. Observations are the network's inputs (normalised sonars, then
bumpers, in [0, 1]); an action is the two wheel commands in [−1, 1], fractions of the top wheel
speed (the thesis's two tanh outputs). The reward of a step is the change of eq. 7.1's
``s / (1 + p_c·c)`` — ``s`` the straight-line distance from the episode's start, ``c`` the
contact onsets so far — so an episode's return is the fitness of the turn. An episode is
truncated after ``time`` steps and terminated at the first contact with ``collideanddie``.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from senmp.tasks.navigation.robot import DEFAULT_RAYS, RobotError, RobotSpec
from senmp.tasks.navigation.simulator import Simulator
from senmp.tasks.navigation.turns import turn_fitness
from senmp.tasks.navigation.world import World, load_world

ENV_ID = "senmp/Navigation-v0"


class NavigationEnv(gym.Env):
    """A Nomad Super Scout turn in a world (thesis §7.3); kwargs follow ``<robotserver>``."""

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(self, world: str | World | None = None, time: int = 200, sonarcount: int = 7,
                 bumpers: int = 2, maxspeed: float = 200.0, sonarrange: float = 100.0,
                 closehighmeasurements: bool = False, collideanddie: bool = False,
                 collisionpenalty: float = 0.2, rays: int = DEFAULT_RAYS) -> None:
        if time < 1:
            raise RobotError(f"time must be at least 1 step, not {time}")
        if collisionpenalty < 0:
            raise RobotError(f"collisionpenalty must be >= 0, not {collisionpenalty}")
        self.world = world if isinstance(world, World) else load_world(world)
        self.robot = RobotSpec(sonarcount=sonarcount, bumpers=bumpers, maxspeed=maxspeed,
                               sonarrange=sonarrange, closehighmeasurements=closehighmeasurements,
                               rays=rays)
        self.sim = Simulator(self.world, self.robot)
        self.time = int(time)
        self.collideanddie = bool(collideanddie)
        self.penalty = float(collisionpenalty)
        self.observation_space = spaces.Box(0.0, 1.0, (self.robot.n_inputs,), np.float64)
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self._origin = np.zeros(2)
        self._onsets0 = 0
        self._steps = 0
        self._score = 0.0

    def _info(self) -> dict[str, Any]:
        return {"pose": self.sim.pose.copy(), "onsets": self.sim.onsets - self._onsets0,
                "distance": float(math.hypot(*(self.sim.pose[:2] - self._origin))),
                "fitness": self._score, "touching": self.sim.touching}

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Start at the world's start pose, or ``options={'pose': (x, y, heading)}``."""
        super().reset(seed=seed)
        pose = (options or {}).get("pose")
        self.sim.reset(None if pose is None else tuple(float(p) for p in pose))
        self._origin = self.sim.pose[:2].copy()
        self._onsets0 = self.sim.onsets
        self._steps = 0
        self._score = 0.0
        return self.sim.inputs(), self._info()

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        a = np.clip(np.asarray(action, dtype=np.float64).reshape(2), -1.0, 1.0)
        top = self.robot.max_wheel_speed
        new = self.sim.step(a[0] * top, a[1] * top)
        self._steps += 1
        distance = float(math.hypot(*(self.sim.pose[:2] - self._origin)))
        score = float(turn_fitness(distance, self.sim.onsets - self._onsets0, self.penalty))
        reward, self._score = score - self._score, score
        terminated = self.collideanddie and new > 0
        truncated = not terminated and self._steps >= self.time
        return self.sim.inputs(), reward, terminated, truncated, self._info()


def register_env() -> None:
    """Register ``senmp/Navigation-v0`` once (kwargs: world, time, sonarcount, bumpers, ...)."""
    if ENV_ID not in gym.registry:
        gym.register(id=ENV_ID, entry_point="senmp.tasks.navigation.env:NavigationEnv")
