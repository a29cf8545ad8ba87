"""The cart-pole physics against a plain reference written from the equations of thesis §7.2."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from senmp.tasks.double_pole import gruau, physics

# --- a plain reference, transcribed from thesis §7.2 -----------------------------------------

G, M_CART, MUP = -9.8, 1.0, 0.000002
POLES = ((0.1, 0.5), (0.01, 0.05))  # (mass, half-length)


def ref_derivative(s, force, poles=POLES):
    x, xd, t1, t1d, t2, t2d = s
    fi = mi = 0.0
    for (m, half), th, thd in zip(poles, (t1, t2), (t1d, t2d), strict=True):
        ml = half * m
        fi += ml * thd**2 * math.sin(th) + 0.75 * m * math.cos(th) * (
            MUP * thd / ml + G * math.sin(th)
        )
        mi += m * (1 - 0.75 * math.cos(th) ** 2)
    xdd = (force + fi) / (mi + M_CART)
    acc = [
        -0.75 * (xdd * math.cos(th) + G * math.sin(th) + MUP * thd / (half * m)) / half
        for (m, half), th, thd in zip(poles, (t1, t2), (t1d, t2d), strict=True)
    ]
    return [xd, xdd, t1d, acc[0], t2d, acc[1]]


def ref_rk4(s, force, h, poles=POLES):
    def add(a, b, c):
        return [ai + c * bi for ai, bi in zip(a, b, strict=True)]

    k1 = ref_derivative(s, force, poles)
    k2 = ref_derivative(add(s, k1, h / 2), force, poles)
    k3 = ref_derivative(add(s, k2, h / 2), force, poles)
    k4 = ref_derivative(add(s, k3, h), force, poles)
    return [
        si + h / 6 * (a + 2 * b + 2 * c + d)
        for si, a, b, c, d in zip(s, k1, k2, k3, k4, strict=True)
    ]


STATES = [
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [0.0, 0.0, 0.0174532, 0.0, 0.0, 0.0],
    [0.3, -0.7, 0.2, 1.1, -0.15, -2.0],
    [-2.1, 1.3, -0.6, -0.4, 0.5, 3.0],
    [1.0, 0.0, 0.628, 2.5, -0.628, -4.0],
]


@pytest.mark.parametrize("state", STATES)
@pytest.mark.parametrize("force", [10.0, -10.0, 0.0])
def test_derivative_matches_reference(state, force):
    got = physics.derivative(np.array(state), force)
    np.testing.assert_allclose(got, ref_derivative(state, force), rtol=1e-13, atol=1e-15)


def test_derivative_at_rest_hand_derived():
    # θ = 0: fi = 0, mi_k = m_k/4, so ẍ = F / (1 + 0.025 + 0.0025); θ̈_k = −0.75 ẍ / L_k
    d = physics.derivative(np.zeros(6), 10.0)
    xdd = 10.0 / 1.0275
    np.testing.assert_allclose(d, [0.0, xdd, 0.0, -1.5 * xdd, 0.0, -15.0 * xdd], rtol=1e-14)


def test_upright_poles_fall_away_from_the_push():
    # pushing the cart right tips the poles left; gravity alone tips a leaning pole further
    d = physics.derivative(np.zeros(6), 10.0)
    assert d[1] > 0 and d[3] < 0 and d[5] < 0
    d = physics.derivative(physics.initial_state(0.1), 0.0)
    assert d[3] > 0


@pytest.mark.parametrize("state", STATES)
@pytest.mark.parametrize("force", [10.0, -10.0])
def test_rk4_step_matches_reference(state, force):
    s = np.array(state)
    physics.rk4_step(s, force, 0.01, 0.5)
    np.testing.assert_allclose(s, ref_rk4(state, force, 0.01), rtol=1e-12, atol=1e-14)


def test_action_is_two_rk4_steps_of_ten_ms():
    state = STATES[2]
    want = ref_rk4(ref_rk4(state, -10.0, 0.01), -10.0, 0.01)
    s = np.array(state)
    physics.act(s, -10.0)
    np.testing.assert_allclose(s, want, rtol=1e-12, atol=1e-14)
    assert physics.SUBSTEPS * physics.RK4_STEP == pytest.approx(0.02)


def test_pole_length_parameter_sets_pole_one_half_length():
    state = STATES[3]
    poles = ((0.1, 0.25), (0.01, 0.05))
    got = physics.derivative(np.array(state), 10.0, 0.25)
    np.testing.assert_allclose(got, ref_derivative(state, 10.0, poles), rtol=1e-13)


def test_trajectory_stays_with_reference_over_many_steps():
    s = np.array(STATES[1])
    ref = list(STATES[1])
    rng = np.random.default_rng(5)
    for f in rng.choice([-10.0, 10.0], 200):
        physics.act(s, f)
        ref = ref_rk4(ref_rk4(ref, f, 0.01), f, 0.01)
    np.testing.assert_allclose(s, ref, rtol=1e-9, atol=1e-11)


def test_constant_push_is_not_balanced_long():
    s = physics.initial_state(0.0)
    steps = 0
    while not physics.failed(s, 2.4) and steps < 10_000:
        physics.act(s, 10.0)
        steps += 1
    assert 0 < steps < 200


# --- failure boundaries, scaling and the force ----------------------------------------------


@pytest.mark.parametrize("limit", [2.4, 1.2])
def test_track_boundary(limit):
    s = np.zeros(6)
    for sign in (1.0, -1.0):
        s[0] = sign * limit
        assert not physics.failed(s, limit)
        s[0] = sign * np.nextafter(limit, 10.0)
        assert physics.failed(s, limit)


@pytest.mark.parametrize("index", [physics.THETA1, physics.THETA2])
def test_pole_boundary_is_36_degrees(index):
    s = np.zeros(6)
    assert physics.FAILURE_ANGLE == pytest.approx(math.radians(36), abs=2e-5)
    for sign in (1.0, -1.0):
        s[index] = sign * 0.628329
        assert not physics.failed(s, 2.4)
        s[index] = sign * np.nextafter(0.628329, 1.0)
        assert physics.failed(s, 2.4)


def test_velocities_never_fail():
    s = np.array([0.0, 50.0, 0.0, -50.0, 0.0, 99.0])
    assert not physics.failed(s, 2.4)


def test_scaled_inputs():
    s = np.array([2.4, -1.0, 0.26, 3.0, -0.52, 0.5])
    out = np.empty(6)
    physics.scaled_inputs(s, True, out)
    np.testing.assert_allclose(out, [0.5, -0.5, 0.5, 1.5, -1.0, 0.25], rtol=1e-15)
    out = np.empty(3)
    physics.scaled_inputs(s, False, out)
    np.testing.assert_allclose(out, [0.5, 0.5, -1.0], rtol=1e-15)


def test_bang_bang_follows_more_active_output():
    assert physics.bang_bang(0.3, -0.2) == 10.0
    assert physics.bang_bang(-0.9, -0.1) == -10.0
    assert physics.bang_bang(0.4, 0.4) == 10.0  # ties go to output 0, like argmax


def test_theta1_draws_within_one_degree():
    th = physics.draw_theta1(10_000, np.random.default_rng(1))
    assert th.min() >= -0.0174532 and th.max() <= 0.0174532
    assert th.min() < -0.017 and th.max() > 0.017
    assert abs(th.mean()) < 5e-4


# --- the Gruau protocol ---------------------------------------------------------------------


def test_625_generalisation_starts_as_listed():
    starts = gruau.generalisation_starts()
    assert starts.shape == (625, 6)
    levels = [0.05, 0.25, 0.5, 0.75, 0.95]
    want = [
        [v * 4.32 - 2.16, w * 2.70 - 1.35, a * 0.12566304 - 0.06283152,
         b * 0.30019504 - 0.15009752, 0.0, 0.0]
        for v, w, a, b in itertools.product(levels, repeat=4)
    ]
    np.testing.assert_array_equal(starts, np.array(want))
    # hand-checked corners and centre
    np.testing.assert_allclose(starts[0], [-1.944, -1.215, -0.056548368, -0.135087768, 0, 0])
    np.testing.assert_allclose(starts[312], [0.0, 0.0, 0.0, 0.0, 0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(starts[-1], [1.944, 1.215, 0.056548368, 0.135087768, 0, 0])
    assert len({tuple(r) for r in starts}) == 625
    assert np.all(np.abs(starts[:, 0]) < 2.4) and np.all(np.abs(starts[:, 2]) < 0.0629)


def test_damping_fitness_hand_made_trajectory():
    # 150 balanced steps; the state after step i is (0.01 i, 0.1, -0.02, 0.3, *, *)
    states = np.zeros((150, 6))
    i = np.arange(1, 151)
    states[:, 0] = 0.01 * i
    states[:, 1] = 0.1
    states[:, 2] = -0.02
    states[:, 3] = 0.3
    states[:, 4] = 5.0  # the short pole does not enter the oscillation term
    jig = np.array([gruau.jiggle(s) for s in states])
    np.testing.assert_allclose(jig, 0.01 * i + 0.42)
    # last 100 steps are 51..150: Σ 0.01 i = 0.01 (51+150)·100/2 = 100.5; + 100·0.42 = 142.5
    want = 0.1 * 150 / 1000 + 0.9 * 0.75 / 142.5
    assert gruau.damping_fitness(jig, 150) == pytest.approx(want, rel=1e-12)
    # values after the last balanced step are ignored
    padded = np.concatenate([jig, np.full(50, 1e6)])
    assert gruau.damping_fitness(padded, 150) == pytest.approx(want, rel=1e-12)


def test_damping_fitness_short_episode_is_time_only():
    jig = np.ones(1000)
    assert gruau.damping_fitness(jig, 100) == pytest.approx(0.01)
    assert gruau.damping_fitness(jig, 0) == 0.0
    assert gruau.damping_fitness(jig, 101) == pytest.approx(0.0101 + 0.9 * 0.75 / 100)
