"""``senmp/Navigation-v0``: one navigation turn as a Gymnasium environment.

The same simulator as the task. Observations are the network's inputs (normalised sonars, then
bumpers, in [0, 1]); an action is the two wheel commands in [−1, 1], fractions of the top wheel
speed (the thesis's two tanh outputs). The reward of a step is the change of eq. 7.1's
``s / (1 + p_c·c)`` — ``s`` the straight-line distance from the episode's start, ``c`` the
contact onsets so far — so an episode's return is the fitness of the turn. An episode is
truncated after ``time`` steps and terminated at the first contact with ``collideanddie``
(registered with ``max_episode_steps=200``, the default ``time``: give both to change it).
``render_mode='rgb_array'`` draws the world's walls, its goal and the robot with its sonar
readings; ``'human'`` shows that frame in a matplotlib window.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from senmp.tasks import raster
from senmp.tasks.envs import NAVIGATION as ENV_ID
from senmp.tasks.envs import register_envs
from senmp.tasks.navigation.robot import (
    CONTROL_PERIOD,
    DEFAULT_RAYS,
    RADIUS,
    RobotError,
    RobotSpec,
    sonar_angles,
)
from senmp.tasks.navigation.simulator import Simulator
from senmp.tasks.navigation.turns import turn_fitness
from senmp.tasks.navigation.world import World, load_world

FRAME_WIDTH = 600  # pixels; the height follows the world's aspect


class NavigationEnv(raster.Rendered, gym.Env):
    """A Nomad Super Scout turn in a world (thesis §7.3); kwargs follow ``<robotserver>``."""

    env_id = ENV_ID
    metadata: dict[str, Any] = {"render_modes": raster.render_modes(),
                                "render_fps": round(1 / CONTROL_PERIOD)}

    def __init__(self, world: str | World | None = None, time: int = 200, sonarcount: int = 7,
                 bumpers: int = 2, maxspeed: float = 200.0, sonarrange: float = 100.0,
                 closehighmeasurements: bool = False, collideanddie: bool = False,
                 collisionpenalty: float = 0.2, rays: int = DEFAULT_RAYS,
                 render_mode: str | None = None) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise RobotError(f"render_mode {render_mode!r} is unknown (use one of "
                             f"{self.metadata['render_modes']} or None)")
        self.render_mode = render_mode
        self._window: dict[str, object] = {}
        self._background: np.ndarray | None = None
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
        x, y, heading = (float(p) for p in pose) if pose is not None else (0.0, 0.0, 0.0)
        self.sim.reset(None if pose is None else (x, y, heading))
        self._origin = self.sim.pose[:2].copy()
        self._onsets0 = self.sim.onsets
        self._steps = 0
        self._score = 0.0
        if self.render_mode == "human":
            self.render()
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
        if self.render_mode == "human":
            self.render()
        return self.sim.inputs(), reward, terminated, truncated, self._info()


    def _pixels(self) -> tuple[float, float, float, int, int]:
        """World-to-pixel mapping: x0, y1 (the top left corner), pixels per metre, size."""
        x0, y0, x1, y1 = self.world.bounds
        margin = 2 * RADIUS
        x0, y0, x1, y1 = x0 - margin, y0 - margin, x1 + margin, y1 + margin
        scale = FRAME_WIDTH / (x1 - x0)
        height = int(min(max(round((y1 - y0) * scale), 60), 2 * FRAME_WIDTH))
        return x0, y1, scale, FRAME_WIDTH, height

    def _frame(self) -> np.ndarray:
        left, top, scale, width, height = self._pixels()

        def px(x: float, y: float) -> tuple[float, float]:
            return (x - left) * scale, (top - y) * scale

        if self._background is None:
            canvas = raster.Canvas(width, height)
            if self.world.goal is not None:
                gx0, gy0, gx1, gy1 = self.world.goal
                canvas.rect(*px(gx0, gy0), *px(gx1, gy1), (200, 235, 200))
            for x0, y0, x1, y1 in self.world.segments:
                canvas.line(*px(x0, y0), *px(x1, y1), 2, (40, 40, 40))
            self._background = canvas.image
        canvas = raster.Canvas(width, height)
        canvas.image[:] = self._background
        x, y, heading = (float(v) for v in self.sim.pose)
        for angle, distance in zip(sonar_angles(self.robot.sonarcount), self.sim.distances,
                                   strict=True):
            a = heading + float(angle)
            reach = RADIUS + float(distance)
            canvas.line(*px(x + RADIUS * math.cos(a), y + RADIUS * math.sin(a)),
                        *px(x + reach * math.cos(a), y + reach * math.sin(a)), 1, (120, 160, 230))
        color = (200, 50, 50) if self.sim.touching else (40, 60, 140)
        canvas.disc(*px(x, y), max(RADIUS * scale, 4.0), color)
        canvas.line(*px(x, y), *px(x + RADIUS * math.cos(heading), y + RADIUS * math.sin(heading)),
                    2, (255, 255, 255))
        return canvas.image


def register_env() -> None:
    """Register ``senmp/Navigation-v0`` (and the other senmp environments) once."""
    register_envs()
