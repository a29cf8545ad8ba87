"""The Gymnasium environment ``senmp/DoublePole-v0``."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from senmp.errors import SenmpError
from senmp.tasks.double_pole import ENV_ID, DoublePoleEnv, DoublePoleError, gruau, physics

LINEAR_CONTROLLER = np.array([-0.426, -0.639, -11.458, -2.336, 8.952, 0.492])
"""Push right when this weighted state is positive; found by random search, it balances the
Gruau start for 1,000 steps."""


@pytest.mark.parametrize("markov", [True, False])
@pytest.mark.parametrize("protocol", ["thesis", "gruau"])
@pytest.mark.parametrize("render_mode", [None, "rgb_array"])
def test_check_env_warns_of_nothing(markov, protocol, render_mode):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # finite bounds, render modes and fps: no warning
        env = gym.make(ENV_ID, markov=markov, protocol=protocol, track_limit=1.2,
                       render_mode=render_mode)
        check_env(env.unwrapped)
    assert env.observation_space.shape == ((6,) if markov else (3,))
    assert np.all(np.isfinite(env.observation_space.high))
    assert env.action_space.n == 2
    assert env.spec.max_episode_steps == 100_000
    assert env.metadata["render_fps"] == 50 and "rgb_array" in env.metadata["render_modes"]


def test_every_observation_is_in_the_space_also_the_terminal_one():
    env = DoublePoleEnv()
    for seed, action in ((1, 0), (2, 1)):  # full push one way: the poles fall, the cart runs
        obs, _ = env.reset(seed=seed)
        terminated = False
        while not terminated:
            assert env.observation_space.contains(obs)
            obs, _, terminated, _, info = env.step(action)
        assert env.observation_space.contains(obs)
        assert physics.failed(info["state"], env.track_limit)


def test_rgb_array_draws_the_cart_and_poles():
    env = DoublePoleEnv(render_mode="rgb_array")
    env.reset(options={"state": [-1.5, 0.0, 0.3, 0.0, 0.0, 0.0]})
    left = env.render()
    env.reset(options={"state": [1.5, 0.0, -0.3, 0.0, 0.0, 0.0]})
    right = env.render()
    assert left.shape == (300, 600, 3) and left.dtype == np.uint8
    cart = np.all(left == (40, 60, 140), axis=2)  # the cart's colour
    assert cart.any() and np.nonzero(cart)[1].mean() < 300  # left half of the track
    assert np.nonzero(np.all(right == (40, 60, 140), axis=2))[1].mean() > 300
    pole = np.nonzero(np.all(left == (230, 140, 40), axis=2))
    top, bottom = pole[0].argmin(), pole[0].argmax()
    assert pole[1][top] > pole[1][bottom]  # θ1 > 0 leans the long pole to the right
    assert DoublePoleEnv().render() is None  # no render mode, no frame


def test_unknown_render_mode_is_a_clear_error():
    with pytest.raises(DoublePoleError, match="render_mode"):
        DoublePoleEnv(render_mode="ascii")


def test_reset_seeds_theta1_in_one_degree():
    env = DoublePoleEnv()
    obs1, info1 = env.reset(seed=3)
    obs2, info2 = env.reset(seed=3)
    np.testing.assert_array_equal(obs1, obs2)
    s = info1["state"]
    assert s[2] != 0.0 and abs(s[2]) <= physics.ONE_DEGREE
    np.testing.assert_array_equal(np.delete(s, 2), 0.0)
    assert obs1[2] == pytest.approx(s[2] / 0.52)
    _, info3 = env.reset(seed=4)
    assert info3["state"][2] != s[2]


def test_steps_follow_the_physics_and_count_balanced_steps():
    env = DoublePoleEnv(markov=False)
    obs, info = env.reset(options={"state": [0.0, 0.0, 0.05, 0.0, 0.0, 0.0]})
    ref = info["state"].copy()
    total, t = 0.0, 0
    while True:
        action = t % 2
        obs, reward, terminated, truncated, info = env.step(action)
        physics.act(ref, 10.0 if action == 0 else -10.0)
        np.testing.assert_array_equal(info["state"], ref)
        np.testing.assert_allclose(obs, ref[[0, 2, 4]] / [4.8, 0.52, 0.52])
        total += reward
        t += 1
        if terminated or truncated:
            break
    assert terminated and not truncated and physics.failed(ref, 2.4)
    assert total == info["steps"] == t - 1


def test_truncated_at_max_steps():
    env = DoublePoleEnv(max_steps=5)
    env.reset(seed=0)
    flags = [env.step(i % 2)[2:4] for i in range(5)]
    assert flags[-1] == (False, True) and all(f == (False, False) for f in flags[:-1])
    with pytest.raises(SenmpError):
        env.step(0)


def test_gruau_return_is_damping_fitness():
    env = DoublePoleEnv(protocol="gruau", markov=False)
    _, info = env.reset()
    assert info["state"][2] == 0.07
    ref = info["state"].copy()
    jig, ret, t = [], 0.0, 0
    while True:
        action = 0 if LINEAR_CONTROLLER @ ref > 0 else 1
        _, reward, terminated, truncated, info = env.step(action)
        physics.act(ref, 10.0 if action == 0 else -10.0)
        ret += reward
        t += 1
        if not physics.failed(ref, 2.4):
            jig.append(abs(ref[0]) + abs(ref[1]) + abs(ref[2]) + abs(ref[3]))
        if terminated or truncated:
            break
    balanced = len(jig)
    assert truncated and balanced == 1000
    want = 0.1 * balanced / 1000 + 0.9 * 0.75 / sum(jig[-100:])
    assert ret == pytest.approx(want, rel=1e-12) == info["fitness"]
    assert gruau.damping_fitness(np.array(jig), balanced) == pytest.approx(want, rel=1e-12)


@pytest.mark.parametrize(
    "kwargs", [{"protocol": "neat"}, {"track_limit": 0.0}, {"max_steps": 0}, {"pole_length": -1}]
)
def test_bad_settings_are_clear_errors(kwargs):
    with pytest.raises(SenmpError):
        DoublePoleEnv(**kwargs)


def test_bad_action_and_state():
    env = DoublePoleEnv()
    env.reset(seed=1)
    with pytest.raises(SenmpError, match="action"):
        env.step(2)
    with pytest.raises(SenmpError, match="state"):
        env.reset(options={"state": [0.0, 1.0]})
