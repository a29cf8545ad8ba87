"""The double pole task and its compiled episode kernels against plain Python loops."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from numba import njit

from senmp.config import load_config
from senmp.model import TAU, initial_population, lateral_weights
from senmp.search.senmp import Senmp, evaluation_generator
from senmp.tasks import Evaluation, make_task
from senmp.tasks.double_pole import DoublePoleTask, gruau, physics
from senmp.tasks.double_pole.task import episode_kernels

ROOT = Path(__file__).resolve().parents[2]
DPV = ROOT / "examples/thesis/dpv.xml"
DPNV = ROOT / "examples/thesis/dpnv.xml"

# A linear controller on the scaled DPV inputs, standing in for a network: output 0 is its
# activation, output 1 the negative. It balances 100,000 steps from the usual starts.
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


def reference_episode(step, wf, wr, tau, state, markov, max_steps, track_limit=2.4, out0=0):
    """The protocol written as a plain loop: balanced steps, jiggles, states before each action.

    It steps the network and the physics with the kernels' own compiled functions (``step``,
    ``physics.act``) and does the rest in single IEEE operations in the kernel's order, so its
    states and step counts equal the kernel's bit for bit on any machine.
    """
    v, y = np.zeros(tau.shape[0]), np.zeros(tau.shape[0])
    state = np.array(state, dtype=float)
    states, jiggles = [], []
    idx = [0, 1, 2, 3, 4, 5] if markov else [0, 2, 4]
    for t in range(max_steps):
        inputs = state[idx] / np.array([4.8, 2.0, 0.52, 2.0, 0.52, 2.0])[idx]
        step(wf, wr, tau, v, y, inputs)
        force = 10.0 if y[out0] >= y[out0 + 1] else -10.0
        states.append(np.append(state, force))
        physics.act(state, force)
        if abs(state[0]) > track_limit or abs(state[2]) > 0.628329 or abs(state[4]) > 0.628329:
            return t, np.array(jiggles), np.array(states)
        jiggles.append(abs(state[0]) + abs(state[1]) + abs(state[2]) + abs(state[3]))
    return max_steps, np.array(jiggles), np.array(states)


def run_kernel_episode(step, wf, wr, tau, state, markov, max_steps, n_jig=0, n_rec=0, limit=2.4):
    state = np.array(state, dtype=float)
    jig = np.zeros(n_jig)
    rec = np.full((n_rec, 7), np.nan)
    n = tau.shape[0]
    t = episode_kernels(step).episode(wf, wr, tau, np.zeros(n), np.zeros(n), state, markov,
                                      max_steps, limit, 0.5, 0, 2, 0.0, jig, rec)
    return t, jig, rec


def test_episode_kernel_matches_plain_loop_linear_controller():
    wf, wr, tau = linear_args()
    start = [0.3, -0.2, 0.03, 0.1, 0.0, 0.0]
    t_ref, jig_ref, states_ref = reference_episode(linear_step, wf, wr, tau, start, True, 1500)
    t, jig, rec = run_kernel_episode(linear_step, wf, wr, tau, start, True, 1500, 1500, 1501)
    assert t == t_ref == 1500
    np.testing.assert_array_equal(rec[:1500], states_ref)
    np.testing.assert_array_equal(jig, jig_ref)
    assert np.isnan(rec[1500, 6]) and np.all(np.isfinite(rec[1500, :6]))


def test_episode_counts_balanced_steps_up_to_failure():
    wf, wr, tau = linear_args()
    wf[0] = -wf[0]  # the opposite controller drops the poles
    t_ref, _, states = reference_episode(linear_step, wf, wr, tau, [0, 0, 0.05, 0, 0, 0], True, 500)
    t, _, rec = run_kernel_episode(linear_step, wf, wr, tau, [0, 0, 0.05, 0, 0, 0], True, 500,
                                   n_rec=501)
    assert 0 < t == t_ref < 500
    np.testing.assert_array_equal(rec[: t + 1], states)
    final = rec[t + 1, :6]
    assert physics.failed(final, 2.4) and not physics.failed(rec[t, :6], 2.4)


def test_track_limit_reaches_the_kernel():
    wf, wr, tau = linear_args()
    start = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0]  # the controller drifts back from x = 1 m
    t_wide, _, _ = run_kernel_episode(linear_step, wf, wr, tau, start, True, 2000, limit=2.4)
    t_narrow, _, _ = run_kernel_episode(linear_step, wf, wr, tau, start, True, 2000, limit=1.0)
    t_ref, _, _ = reference_episode(linear_step, wf, wr, tau, start, True, 2000, track_limit=1.0)
    assert t_wide == 2000 and t_narrow == t_ref < 2000


def test_gruau_solution_test_linear_controller():
    wf, wr, tau = linear_args()
    starts = gruau.GENERALISATION_STARTS
    lasted, score = episode_kernels(linear_step).gruau_solution_test(wf, wr, tau, 0.07,
                                                gruau.LONG_TEST_STEPS, starts, True, 2.4, 0.5,
                                                0, 2, 0.0)
    assert lasted == gruau.LONG_TEST_STEPS
    per_start = [run_kernel_episode(linear_step, wf, wr, tau, s, True, 1000)[0] == 1000
                 for s in starts]
    assert score == sum(per_start) and 200 <= score < 625
    for i in range(0, 625, 26):  # every 26th start against the plain loop
        t_ref, _, _ = reference_episode(linear_step, wf, wr, tau, starts[i], True, 1000)
        assert per_start[i] == (t_ref == 1000)


def test_gruau_solution_test_stops_after_failed_long_run():
    wf, wr, tau = linear_args()
    lasted, score = episode_kernels(linear_step).gruau_solution_test(-wf, wr, tau, 0.07,
                                                gruau.LONG_TEST_STEPS,
                                                gruau.GENERALISATION_STARTS, True, 2.4, 0.5, 0,
                                                2, 0.0)
    assert lasted < 100 and score == -1


# --- the task on the thesis files ------------------------------------------------------------


@pytest.fixture(scope="module")
def dpv():
    return load_config(DPV)


@pytest.fixture(scope="module")
def dpv_solution(dpv):
    """A DPV network that balances 100,000 steps, from a short seeded SENMP run."""
    task = make_task(dpv)
    search = Senmp.from_config(dpv, task.spec.n, 3)
    for g in range(1, 200):
        pop = search.ask()
        ev = task.evaluate(pop, task.draw(len(pop), evaluation_generator(3, g)))
        hit = task.solution_index(ev)
        if hit is not None:
            return pop[hit]
        search.tell(ev.fitness)
    raise AssertionError("seed 3 found no DPV solution in 200 generations")


def test_registered_for_the_xml_tag(dpv):
    task = make_task(dpv)
    assert isinstance(task, DoublePoleTask)
    assert task.parallel_safe and task.stop_if_optimal
    assert task.setup.markov and task.setup.time == 100_000 and task.setup.track_limit == 2.4
    assert task.setup.n_out == 2 and task.setup.out0 == task.spec.n - 2


def test_draws_are_thesis_start_angles(dpv):
    task = make_task(dpv)
    a = task.draw(48, np.random.default_rng(7))
    b = task.draw(48, np.random.default_rng(7))
    np.testing.assert_array_equal(a, b)
    assert a.shape == (48,) and np.all(np.abs(a) <= physics.ONE_DEGREE)


@pytest.mark.parametrize("path", [DPV, DPNV])
def test_thesis_fitness_is_balanced_steps_of_plain_loop(path):
    config = load_config(path)
    task = make_task(config)
    rng = np.random.default_rng(11)
    pop = initial_population(12, task.spec.n, rng, lambda_=0.3)
    pop[..., 3] = rng.normal(0.0, 1.0, pop.shape[:2])  # some feedback too
    theta = task.draw(12, rng)
    ev = task.evaluate(pop, theta)
    wf, wr = lateral_weights(task.spec, pop)
    for i in range(12):
        t_ref, _, _ = reference_episode(task.spec.step, wf[i], wr[i], pop[i, :, TAU],
                                        physics.initial_state(theta[i]), task.setup.markov,
                                        100_000, out0=task.setup.out0)
        assert ev.fitness[i] == t_ref == ev.extras["steps"][i]
    assert not ev.solved.any()


def test_solution_balances_100000_steps(dpv, dpv_solution):
    task = make_task(dpv)
    theta = task.draw(4, np.random.default_rng(0))
    ev = task.evaluate(np.repeat(dpv_solution[None], 4, axis=0), theta)
    assert ev.solved.all() and np.all(ev.fitness == 100_000)
    assert task.solution_index(ev) == 0
    assert task.milestones(ev) == {"balanced_1000": True, "solved": True}


def test_trajectory_matches_plain_loop(dpv, dpv_solution):
    task = make_task(dpv)
    traj = task.trajectory(dpv_solution, 500, theta1=0.01)
    assert traj.shape == (501, 7)
    wf, wr = lateral_weights(task.spec, dpv_solution[None])
    _, _, states = reference_episode(task.spec.step, wf[0], wr[0], dpv_solution[:, TAU],
                                     physics.initial_state(0.01), True, 500, out0=17)
    np.testing.assert_array_equal(traj[:500], states)
    assert np.all(np.abs(traj[:, 0]) < 2.4)


def test_gruau_protocol_fitness_and_champion_test(dpv, dpv_solution):
    config = dpv.with_system(protocol="gruau")
    task = make_task(config)
    assert task.draw(5, np.random.default_rng(0)) is None
    rng = np.random.default_rng(2)
    pop = initial_population(6, task.spec.n, rng, lambda_=0.3)
    pop[2] = dpv_solution
    ev = task.evaluate(pop, None)
    again = make_task(config).evaluate(pop, None)
    np.testing.assert_array_equal(ev.fitness, again.fitness)
    wf, wr = lateral_weights(task.spec, pop)
    for i in range(6):
        t, jig, _ = reference_episode(task.spec.step, wf[i], wr[i], pop[i, :, TAU],
                                      physics.initial_state(0.07), True, 1000, out0=17)
        f1 = 0.1 * t / 1000
        want = f1 + 0.9 * 0.75 / jig[t - 100 : t].sum() if t > 100 else f1
        assert ev.fitness[i] == pytest.approx(want, rel=1e-12)
        assert ev.extras["steps"][i] == t
    champ = int(np.argmax(ev.fitness))
    tested = np.flatnonzero(ev.extras["generalisation"] >= 0)
    assert list(np.flatnonzero(ev.extras["long_test_steps"] >= 0)) == [champ]
    assert set(tested) <= {champ}
    assert ev.solved.sum() <= 1 and (not ev.solved.any() or ev.solved[champ])
    lasted, score = episode_kernels(task.spec.step).gruau_solution_test(
        wf[champ], wr[champ], np.ascontiguousarray(pop[champ, :, TAU]), 0.07,
        gruau.LONG_TEST_STEPS, gruau.GENERALISATION_STARTS, True, 2.4, 0.5, 17, 2, 0.0)
    assert ev.extras["long_test_steps"][champ] == lasted
    assert ev.extras["generalisation"][champ] == score
    assert ev.solved[champ] == (score >= 200)


def test_without_reset_networks_inherit_neuron_state(dpv):
    config = load_config(DPNV).with_senmp(resetactionpotential=False)
    task = make_task(config)
    assert not task.parallel_safe
    rng = np.random.default_rng(4)
    pop = initial_population(4, task.spec.n, rng, lambda_=0.3)
    pop[..., 3] = 2.0
    theta = task.draw(4, rng)
    whole = task.evaluate(pop, theta).fitness
    state_after = task.state_dict()
    split = make_task(config)
    parts = [split.evaluate(pop[i : i + 1], theta[i : i + 1]).fitness[0] for i in range(4)]
    np.testing.assert_array_equal(whole, parts)
    np.testing.assert_array_equal(split.state_dict()["output"], state_after["output"])
    resumed = make_task(config)
    resumed.load_state_dict(split.state_dict())
    assert resumed.state_dict()["action_potential"].tolist() == \
        state_after["action_potential"].tolist()
    assert make_task(load_config(DPNV)).state_dict() == {}


def test_gruau_solution_is_the_generation_champion_only(dpv):
    task = make_task(dpv.with_system(protocol="gruau"))
    # chunk champions 1 and 2 were tested; the generation's champion (1) failed its test
    ev = Evaluation(fitness=np.array([0.05, 0.12, 0.11]), solved=np.array([False, False, True]),
                    extras={"steps": np.array([10, 1000, 1000]),
                            "long_test_steps": np.array([-1, *[gruau.LONG_TEST_STEPS] * 2]),
                            "generalisation": np.array([-1, 150, 300])})
    assert task.solution_index(ev) is None
    assert task.milestones(ev) == {"balanced_1000": True, "solved": False}
    assert task.metrics(ev)["champion_generalisation"] == 150
    ev.extras["generalisation"][1] = 200
    assert task.solution_index(ev) == 1


def test_gruau_chunked_evaluation_decides_like_whole(dpv, dpv_solution):
    config = dpv.with_system(protocol="gruau")
    task = make_task(config)
    rng = np.random.default_rng(8)
    pop = initial_population(8, task.spec.n, rng, lambda_=0.3)
    pop[5] = dpv_solution
    pop[6] = dpv_solution + rng.normal(0, 1e-3, dpv_solution.shape)
    whole = task.evaluate(pop, None)
    parts = Evaluation.concat([make_task(config).evaluate(pop[a:b], None)
                               for a, b in ((0, 3), (3, 6), (6, 8))])
    np.testing.assert_array_equal(whole.fitness, parts.fitness)
    assert task.solution_index(whole) == task.solution_index(parts)
    assert task.metrics(whole) == task.metrics(parts)
    assert task.milestones(whole) == task.milestones(parts)
    champ = int(np.argmax(whole.fitness))
    assert parts.extras["generalisation"][champ] == whole.extras["generalisation"][champ] >= 0


def test_start_angles_are_recorded_for_replay(dpv, dpv_solution, tmp_path):
    from senmp.run import Run
    from senmp.run.records import load_run

    run = Run(dpv.with_epochs(2), seed=3, out=tmp_path / "run")
    run.run()
    record = load_run(tmp_path / "run")
    theta = record.log("theta1")
    steps = record.log("steps")
    assert theta.shape == (2, 48) and np.all(np.abs(theta) <= physics.ONE_DEGREE)
    np.testing.assert_array_equal(steps, record.fitness)
    task = make_task(dpv)
    g, i = 1, int(np.argmax(record.fitness[1]))
    genome = np.asarray(record.ensembles[g])[i]
    replay = task.trajectory(genome, 100_000, theta1=float(theta[g, i]))
    assert len(replay) - 1 == steps[g, i]
