"""``senmp/Navigation-v0``: Gymnasium's checker and the return of an episode (eq. 7.1)."""

from __future__ import annotations

import math
import warnings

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


@pytest.mark.parametrize("render_mode", [None, "rgb_array"])
def test_check_env_warns_of_nothing(render_mode):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # bounds, render modes and fps: no warning
        env = gym.make("senmp/Navigation-v0", render_mode=render_mode)
        check_env(env.unwrapped)
    assert env.observation_space.shape == (9,)
    assert env.spec.max_episode_steps == 200
    assert env.metadata["render_fps"] == 10 and "rgb_array" in env.metadata["render_modes"]


def test_rgb_array_draws_the_world_and_the_robot(tmp_path):
    env = NavigationEnv(world=corridor(tmp_path), render_mode="rgb_array")
    env.reset()
    first = env.render()
    assert first.dtype == np.uint8 and first.shape == (round(600 * 2.8 / 12.8), 600, 3)
    walls = np.all(first == (40, 40, 40), axis=2)
    scale = 600 / 12.8  # pixels per metre: 12 m of corridor and 0.4 m margins
    ends = walls[:, int(0.4 * scale)], walls[:, int(12.4 * scale)]
    assert ends[0].sum() > 2 * scale - 5 and ends[1].sum() > 2 * scale - 5  # 2 m end walls
    robot = np.nonzero(np.all(first == (40, 60, 140), axis=2))
    for _ in range(20):
        env.step(np.array([1.0, 1.0]))
    later = np.nonzero(np.all(env.render() == (40, 60, 140), axis=2))
    # 20 steps at 0.508 m/s: 1.016 m to the right
    assert later[1].mean() - robot[1].mean() == pytest.approx(1.016 * scale, abs=2)
    assert NavigationEnv().render() is None
    with pytest.raises(RobotError, match="render_mode"):
        NavigationEnv(render_mode="ascii")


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
