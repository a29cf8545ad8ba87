"""``senmp/DoublePole-v0``: the double pole cart as a Gymnasium environment.

The environment steps the same compiled physics as the task's episode kernels
(:mod:`senmp.tasks.double_pole.physics`). Observations are the network's scaled inputs
(6 with velocities, 3 without); action 0 pushes the cart with +10 N, action 1 with −10 N
(the thesis's "more active output" read as an index).

``protocol='thesis'``: θ1 ~ U[−1°, 1°] at reset, reward 1 per balanced step, terminated when
the cart leaves the track or a pole falls, truncated after ``max_steps`` (100,000).
``protocol='gruau'``: θ1 = 0.07 rad, 1,000 steps, reward 0 per step and the damping fitness
of the episode on its last step, so the return is the damping fitness.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from senmp.errors import SenmpError
from senmp.tasks.double_pole import gruau, physics

PROTOCOLS = ("thesis", "gruau")


class DoublePoleError(SenmpError, ValueError):
    """Impossible settings of the double pole environment or task."""


class DoublePoleEnv(gym.Env):
    """Double pole balancing (thesis §7.2) with the thesis or the Gruau protocol."""

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(
        self,
        markov: bool = True,
        track_limit: float = physics.TRACK_LIMIT,
        protocol: str = "thesis",
        max_steps: int | None = None,
        pole_length: float = 1.0,
    ) -> None:
        if protocol not in PROTOCOLS:
            raise DoublePoleError(f"protocol {protocol!r} is unknown (use one of {PROTOCOLS})")
        if not track_limit > 0:
            raise DoublePoleError(f"track_limit must be positive, not {track_limit!r}")
        if not pole_length > 0:
            raise DoublePoleError(f"pole_length must be positive, not {pole_length!r}")
        default_steps = 100_000 if protocol == "thesis" else gruau.EPISODE_STEPS
        self.max_steps = default_steps if max_steps is None else int(max_steps)
        if self.max_steps < 1:
            raise DoublePoleError(f"max_steps must be at least 1, not {max_steps!r}")
        self.markov = bool(markov)
        self.track_limit = float(track_limit)
        self.protocol = protocol
        self.half_length_1 = 0.5 * float(pole_length)
        n_obs = 6 if self.markov else 3
        self.observation_space = spaces.Box(-np.inf, np.inf, (n_obs,), np.float64)
        self.action_space = spaces.Discrete(2)
        self.state = np.zeros(6)
        self._obs = np.zeros(n_obs)
        self._steps = 0
        self._jiggles = np.zeros(self.max_steps if protocol == "gruau" else 0)
        self._done = True

    def _observe(self) -> np.ndarray:
        physics.scaled_inputs(self.state, self.markov, self._obs)
        return self._obs.copy()

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode; ``options={'state': s}`` starts from the given 6-vector instead."""
        super().reset(seed=seed)
        options = options or {}
        if "state" in options:
            start = np.asarray(options["state"], dtype=np.float64)
            if start.shape != (6,) or not np.all(np.isfinite(start)):
                raise DoublePoleError("options['state'] must be 6 finite numbers")
            self.state = start.copy()
        elif self.protocol == "gruau":
            self.state = physics.initial_state(gruau.START_THETA1)
        else:
            self.state = physics.initial_state(float(physics.draw_theta1(1, self.np_random)[0]))
        self._steps = 0
        self._done = False
        return self._observe(), {"state": self.state.copy()}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._done:
            raise DoublePoleError("step() after the episode ended; call reset() first")
        if not self.action_space.contains(action):
            raise DoublePoleError(f"action must be 0 (+10 N) or 1 (-10 N), not {action!r}")
        force = physics.FORCE_MAG if int(action) == 0 else -physics.FORCE_MAG
        physics.act(self.state, force, self.half_length_1)
        terminated = bool(physics.failed(self.state, self.track_limit))
        if not terminated:
            self._steps += 1
            if self.protocol == "gruau":
                self._jiggles[self._steps - 1] = gruau.jiggle(self.state)
        truncated = not terminated and self._steps >= self.max_steps
        self._done = terminated or truncated
        info: dict[str, Any] = {"steps": self._steps, "state": self.state.copy()}
        if self.protocol == "thesis":
            reward = 0.0 if terminated else 1.0
        else:
            reward = 0.0
            if self._done:
                reward = float(gruau.damping_fitness(self._jiggles, self._steps))
                info["fitness"] = reward
        return self._observe(), reward, terminated, truncated, info


ENV_ID = "senmp/DoublePole-v0"


def register_env() -> None:
    """Register ``senmp/DoublePole-v0`` once (kwargs: markov, track_limit, protocol, ...)."""
    if ENV_ID not in gym.registry:
        gym.register(id=ENV_ID, entry_point="senmp.tasks.double_pole.env:DoublePoleEnv")
