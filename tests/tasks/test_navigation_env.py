"""``senmp/Navigation-v0``: Gymnasium's checker and the return of an episode (eq. 7.1)."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import senmp.tasks.navigation  # noqa: F401 - registers the environment
from senmp.tasks.navigation import NavigationEnv, RobotError


def corridor(tmp_path):
    path = tmp_path / "c.world"
    path.write_text("start 1.5 1 0\npolygon 0 0 12 0 12 2 0 2\n")
    return str(path)


def test_check_env():
    env = gym.make("senmp/Navigation-v0")
    check_env(env.unwrapped)
    assert env.observation_space.shape == (9,)


def test_spaces_follow_the_robot():
    env = NavigationEnv(sonarcount=9, bumpers=4)
    obs, info = env.reset()
    assert obs.shape == (13,) and env.observation_space.contains(obs)
    assert info["pose"] == pytest.approx([1.5, 1.0, 0.0])


def test_return_is_the_turn_fitness(tmp_path):
    """Full speed ahead for 250 steps: the wall at x = 11.8 stops the robot once."""
    env = NavigationEnv(world=corridor(tmp_path), time=250, collisionpenalty=0.2)
    env.reset()
    total, steps, truncated, info = 0.0, 0, False, {}
    while not truncated:
        _, reward, terminated, truncated, info = env.step(np.array([1.0, 1.0]))
        assert not terminated
        total += reward
        steps += 1
    assert steps == 250 and info["onsets"] == 1
    assert total == pytest.approx((11.8 - 1.5) / 1.2, abs=1e-9)
    assert info["fitness"] == pytest.approx(total, abs=1e-12)


def test_collide_and_die_terminates(tmp_path):
    env = NavigationEnv(world=corridor(tmp_path), time=500, collideanddie=True)
    env.reset(options={"pose": (10.0, 1.0, 0.0)})
    steps, terminated, truncated = 0, False, False
    while not (terminated or truncated):
        _, _, terminated, truncated, _ = env.step(np.array([0.5, 0.5]))
        steps += 1
    assert terminated and not truncated
    assert steps == math.ceil(1.8 / (0.5 * 0.0508))


def test_bad_settings_and_poses(tmp_path):
    with pytest.raises(RobotError):
        NavigationEnv(time=0)
    env = NavigationEnv(world=corridor(tmp_path))
    with pytest.raises(RobotError, match="inside a wall"):
        env.reset(options={"pose": (0.1, 1.0, 0.0)})
