"""The literature protocol (NEAT's pole2 code path): continuous force, start, damping fitness,
solution tests and counting, against plain loops and hand-made trajectories."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from numba import njit

from senmp.config import load_config
from senmp.errors import ConfigError
from senmp.model import TAU, initial_population, lateral_weights
from senmp.tasks import Evaluation, make_task
from senmp.tasks.double_pole import gruau, physics
from senmp.tasks.double_pole.task import episode_kernels, pass_mark

ROOT = Path(__file__).resolve().parents[2]
LIT_DPV = ROOT / "examples/benchmark/literature-dpv.xml"
LIT_DPNV = ROOT / "examples/benchmark/literature-dpnv.xml"
FLOOR = 10.0 / 256.0
# A linear controller on the scaled DPV inputs (as in test_double_pole_task): output 0 is its
# activation, output 1 the negative.
LINEAR = np.array([-0.426, -0.639, -11.458, -2.336, 8.952, 0.492]) * physics.INPUT_SCALE


@njit
def linear_step(wf, wr, tau, v, y, inputs):
    a = 0.0
    for i in range(inputs.shape[0]):
        a += wf[0, i] * inputs[i]
    y[0] = a
    y[1] = -a


def linear_args():
    wf = np.zeros((2, 6))
    wf[0] = LINEAR
    return wf, np.zeros((2, 2)), np.zeros(2)


def test_continuous_force_law():
    f = physics.continuous_force
    assert f(0.3, 0.0) == pytest.approx(3.0, rel=1e-15)
    assert f(-0.3, 0.0) == pytest.approx(-3.0, rel=1e-15)
    assert f(1.7, 0.0) == 10.0 and f(-5.0, 0.0) == -10.0
    assert f(0.001, FLOOR) == FLOOR and f(-0.001, FLOOR) == -FLOOR and f(0.0, FLOOR) == FLOOR
    assert f(0.5, FLOOR) == 5.0
    assert math.isnan(f(math.nan, 0.0)) and math.isnan(f(math.inf, FLOOR))


def plain_episode(wf, wr, tau, state, markov, max_steps, min_force=0.0, force_gain=1.0):
    """A continuous-force episode as a plain loop: steps balanced and the jiggle after each
    balanced step; the force is force_gain·5·(y0 − y1) N (tanh outputs), clipped to ±10 N,
    with a floor."""
    v, y = np.zeros(tau.shape[0]), np.zeros(tau.shape[0])
    state = np.array(state, dtype=float)
    idx = [0, 1, 2, 3, 4, 5] if markov else [0, 2, 4]
    jiggles = []
    for t in range(max_steps):
        inputs = state[idx] / physics.INPUT_SCALE[idx]
        linear_step(wf, wr, tau, v, y, inputs)
        force = min(10.0, max(-10.0, force_gain * 5.0 * (y[0] - y[1])))
        if abs(force) < min_force:
            force = min_force if force >= 0 else -min_force
        physics.act(state, force)
        if abs(state[0]) > 2.4 or abs(state[2]) > 0.628329 or abs(state[4]) > 0.628329:
            return t, jiggles
        jiggles.append(abs(state[0]) + abs(state[1]) + abs(state[2]) + abs(state[3]))
    return max_steps, jiggles


def kernel_steps(wf, wr, tau, state, markov, max_steps, min_force=0.0, n_jig=0,
                 force_gain=1.0):
    jig = np.zeros(n_jig)
    n = tau.shape[0]
    t = episode_kernels(linear_step).episode(wf, wr, tau, np.zeros(n), np.zeros(n),
                        np.array(state, dtype=float), markov, max_steps, 2.4, 0.5, 0, 2, 0.0,
                        jig, np.empty((0, 7)), True, min_force, force_gain)
    return t, jig


@pytest.mark.parametrize("gain,min_force", [(0.05, 0.0), (0.5, 0.0), (0.5, FLOOR), (2.0, 0.0)])
def test_continuous_episode_matches_plain_loop(gain, min_force):
    wf, wr, tau = linear_args()
    wf = wf * gain  # small gains keep the force unsaturated, large ones saturate it
    start = [0.0, 0.0, 0.07, 0.0, 0.0, 0.0]
    t_ref, jig_ref = plain_episode(wf, wr, tau, start, True, 1000, min_force)
    t, jig = kernel_steps(wf, wr, tau, start, True, 1000, min_force, n_jig=1000)
    assert t == t_ref
    np.testing.assert_allclose(jig[:t], jig_ref, rtol=1e-12, atol=0)


@pytest.mark.parametrize("force_gain", [0.5, 3.0, 40.0])
def test_force_gain_episode_matches_plain_loop(force_gain):
    """``forcegain``: F = 10 N · clip(gain · (y0 − y1)/2, ±1); 40 makes it nearly bang-bang."""
    wf, wr, tau = linear_args()
    wf = wf * 0.05  # unsaturated at gain 1: the gain alone decides how often the force clips
    start = [0.0, 0.0, 0.07, 0.0, 0.0, 0.0]
    t_ref, jig_ref = plain_episode(wf, wr, tau, start, True, 1000, force_gain=force_gain)
    t, jig = kernel_steps(wf, wr, tau, start, True, 1000, n_jig=1000, force_gain=force_gain)
    assert t == t_ref
    np.testing.assert_allclose(jig[:t], jig_ref, rtol=1e-12, atol=0)


def test_force_gain_reaches_the_trajectory():
    config = load_config(LIT_DPV).with_system(forcegain=1.0)
    pop = initial_population(1, make_task(config).spec.n, np.random.default_rng(4), lambda_=0.3)
    one = make_task(config).trajectory(pop[0], 40)
    three = make_task(config.with_system(forcegain=3.0)).trajectory(pop[0], 40)
    # the first action comes from the same outputs: three times the force, or the clip
    assert three[0, 6] == pytest.approx(max(-10.0, min(10.0, 3.0 * one[0, 6])), rel=1e-12)
    assert make_task(config.with_system(forcegain=3.0)).setup.force_gain == 3.0


def test_force_gain_refused_with_the_bang_bang_force(tmp_path):
    text = LIT_DPV.read_text().replace("force='continuous'", "force='bangbang'")
    assert "forcegain='4'" in text
    path = tmp_path / "x.xml"
    path.write_text(text)
    with pytest.raises(ConfigError, match="forcegain"):
        load_config(path)


def test_damping_fitness_of_a_continuous_network_equals_plain_computation():
    config = load_config(LIT_DPNV)
    task = make_task(config)
    rng = np.random.default_rng(11)
    pop = initial_population(6, task.spec.n, rng, lambda_=0.3)
    ev = task.evaluate(pop, task.draw(6, rng))
    wf, wr = lateral_weights(task.spec, pop)
    for i in range(6):
        tau = np.ascontiguousarray(pop[i, :, TAU])
        v, y = np.zeros(task.spec.n), np.zeros(task.spec.n)
        state = physics.initial_state(0.07)
        jiggles, t = [], 0
        inputs = np.empty(3)
        while t < 1000:
            inputs[:] = state[[0, 2, 4]] / physics.INPUT_SCALE[[0, 2, 4]]
            task.spec.step(wf[i], wr[i], tau, v, y, inputs)
            gain = task.setup.force_gain  # the file's forcegain
            physics.act(state, min(10.0, max(-10.0, gain * 5.0 * (y[-2] - y[-1]))))
            if abs(state[0]) > 2.4 or abs(state[2]) > 0.628329 or abs(state[4]) > 0.628329:
                break
            jiggles.append(abs(state[0]) + abs(state[1]) + abs(state[2]) + abs(state[3]))
            t += 1
        want = 0.1 * t / 1000 + (0.9 * 0.75 / sum(jiggles[t - 100:t]) if t > 100 else 0.0)
        assert ev.extras["steps"][i] == t
        assert ev.fitness[i] == pytest.approx(want, rel=1e-12)


def test_literature_dpv_scores_steps_from_the_fixed_start_and_counts_the_first_solver():
    config = load_config(LIT_DPV).with_system(time=3000)
    task = make_task(config)
    assert task.draw(4, np.random.default_rng(0)) is None
    wf, wr, tau = linear_args()
    t_lin, _ = plain_episode(wf * 0.5, wr, tau, [0, 0, 0.07, 0, 0, 0], True, 3000)
    steps = np.array([10, 3000, 2999, 3000])
    ev = Evaluation(fitness=steps.astype(float), solved=steps >= 3000, extras={"steps": steps})
    assert task.solution_index(ev) == 1  # the run costs (g − 1)·N + 1 + 1 evaluations
    assert t_lin == 3000  # the hand-made controller balances under the continuous force
    rng = np.random.default_rng(3)
    pop = initial_population(5, task.spec.n, rng, lambda_=0.3)
    ev = task.evaluate(pop, None)
    np.testing.assert_array_equal(ev.extras["theta1"], np.full(5, 0.07))
    np.testing.assert_array_equal(ev.fitness, ev.extras["steps"].astype(float))
    assert "generalisation" not in ev.extras


def test_generalisation_count_on_hand_made_starts():
    wf, wr, tau = linear_args()
    wf = wf * 0.5
    starts = gruau.GENERALISATION_STARTS[::25]  # 25 of the 625, the extremes of x included
    test = episode_kernels(linear_step).gruau_solution_test
    lasted, score = test(wf, wr, tau, 0.07, 5000, starts, True, 2.4, 0.5, 0, 2, 0.0, True, 0.0)
    assert lasted == 5000
    want = sum(plain_episode(wf, wr, tau, s, True, 1000)[0] == 1000 for s in starts)
    assert score == want and 0 < want < len(starts)
    empty = np.zeros((0, 6))
    assert test(wf, wr, tau, 0.07, 5000, empty, True, 2.4, 0.5, 0, 2, 0.0, True, 0.0) == (5000, 0)
    assert test(-wf, wr, tau, 0.07, 5000, empty, True, 2.4, 0.5, 0, 2, 0.0, True, 0.0)[1] == -1


def test_the_625_starts():
    s = gruau.GENERALISATION_STARTS
    assert s.shape == (625, 6) and len({tuple(r) for r in s}) == 625
    assert s[0, :4] == pytest.approx([0.05 * 4.32 - 2.16, 0.05 * 2.70 - 1.35,
                                      0.05 * 0.12566304 - 0.06283152,
                                      0.05 * 0.30019504 - 0.15009752])
    assert s[1, 3] > s[0, 3] and s[1, :3].tolist() == s[0, :3].tolist()  # θ̇1 innermost
    assert np.all(s[:, 4:] == 0) and np.abs(s[:, 2]).max() < 0.0629


def test_long_only_solution_test_and_pass_marks():
    long_only = make_task(load_config(LIT_DPNV).with_system(solutiontest="long", time=2000))
    full = make_task(load_config(LIT_DPNV))
    assert pass_mark(long_only.setup) == 0 and pass_mark(full.setup) == 200
    size = 4
    ev = Evaluation(fitness=np.array([0.1, 0.3, 0.2, 0.0]), solved=np.zeros(size, bool),
                    extras={"steps": np.zeros(size, np.int64),
                            "generalisation": np.array([-1, 0, -1, -1]),
                            "long_test_steps": np.array([-1, 2000, -1, -1])})
    assert long_only.solution_index(ev) == 1  # the champion lasted the long run
    assert full.solution_index(ev) is None  # 0 of the 625 starts


def test_start_angle_and_force_floor_reach_the_kernels():
    config = load_config(LIT_DPNV).with_system(starttheta1=0.0174532, minforce=FLOOR)
    task = make_task(config)
    assert task.setup.start_theta1 == 0.0174532 and task.setup.min_force == FLOOR
    assert task.setup.continuous and task.setup.damping
    pop = initial_population(1, task.spec.n, np.random.default_rng(2), lambda_=0.3)
    traj = task.trajectory(pop[0], 50)
    assert traj[0, 2] == 0.0174532
    forces = traj[:-1, 6]
    assert np.all(np.abs(forces) >= FLOOR) and np.all(np.abs(forces) <= 10.0)


def test_thesis_files_keep_the_bang_bang_force():
    task = make_task(load_config(ROOT / "examples/thesis/dpv.xml"))
    assert not task.setup.continuous and task.setup.min_force == 0.0
    pop = initial_population(1, task.spec.n, np.random.default_rng(2), lambda_=0.3)
    assert set(np.abs(task.trajectory(pop[0], 30)[:-1, 6])) == {10.0}


@pytest.mark.parametrize("attr", ["starttheta1='0.01'", "solutiontest='long'", "minforce='0.1'"])
def test_protocol_attributes_refused_under_the_thesis_protocol(tmp_path, attr):
    text = (ROOT / "examples/thesis/dpnv.xml").read_text().replace(
        "stopifoptimal='true'", f"stopifoptimal='true' {attr}")
    path = tmp_path / "x.xml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=attr.split("=")[0]):
        load_config(path)


THESIS_HASHES = {
    ("dpv.xml", "thesis"): "3fbb0a1c85b56232bbfd511bb50b943a257c55d6483cf342f77f555ae66561c1",
    ("dpnv.xml", "gruau"): "50e8664363e0f5c26707a64d87c4d8f69c742fcdbc05cb3c53c280431f241d58",
}
"""``final_population_sha256`` of 6 generations, seed 3, one process, recorded before the
literature protocol and the selection attributes existed: their defaults must leave the thesis's
runs (and the Gruau preset's) bit for bit as they were."""


@pytest.mark.parametrize("name,protocol", list(THESIS_HASHES))
def test_thesis_runs_unchanged_by_the_new_attributes(name, protocol):
    from senmp.run import Run

    config = load_config(ROOT / "examples/thesis" / name).with_epochs(6)
    config = config.with_system(protocol=protocol)
    summary = Run(config, seed=3, workers=1).run()
    assert summary["final_population_sha256"] == THESIS_HASHES[(name, protocol)]
