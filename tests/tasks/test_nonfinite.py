"""NaN and infinity never count as a result: such a network fails (fitness 0, not solved), is
flagged in ``extras["nonfinite"]``, and the run counts it in ``generations.csv``.

The configurations here are built programmatically, past the bounds that ``load_config``
enforces (tests/config/test_hardening.py), as a library user could.
"""

from __future__ import annotations

import csv
import warnings
from pathlib import Path

import numpy as np
import pytest
from numba import njit

import senmp
from senmp.config import load_config
from senmp.model.genome import FEEDBACK, TAU, X, initial_population
from senmp.run import Run
from senmp.tasks import Evaluation, make_task
from senmp.tasks.double_pole.task import episode_kernels

ROOT = Path(__file__).resolve().parents[2]
THESIS = ROOT / "examples/thesis"


@pytest.fixture(autouse=True)
def _quiet_overflow():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # numpy's overflow notes, on purpose
        yield


def _poisoned(pop: np.ndarray) -> np.ndarray:
    """``pop`` with network 1 given a NaN position, network 2 an infinite time constant and
    network 3 a NaN feedback factor (each on a neuron that has edges)."""
    pop = pop.copy()
    pop[1, 0, X] = np.nan
    pop[2, -1, TAU] = np.inf
    pop[3, -1, FEEDBACK] = np.nan
    return pop


def _assert_failed(ev: Evaluation, bad: np.ndarray) -> None:
    assert np.all(np.isfinite(ev.fitness))
    np.testing.assert_array_equal(ev.extras["nonfinite"], bad)
    assert np.all(ev.fitness[bad] == 0.0) and not ev.solved[bad].any()


def test_sanitised_counts_nonfinite_as_failure():
    ev = Evaluation(fitness=np.array([1.0, np.nan, np.inf, 3.0, 2.0]),
                    solved=np.array([True, True, True, False, True]),
                    extras={"nonfinite": np.array([False, False, False, False, True])})
    out = ev.sanitised()
    np.testing.assert_array_equal(out.fitness, [1.0, 0.0, 0.0, 3.0, 0.0])
    np.testing.assert_array_equal(out.solved, [True, False, False, False, False])
    np.testing.assert_array_equal(out.extras["nonfinite"], [False, True, True, False, True])
    plain = Evaluation(fitness=np.array([np.nan, 1.0]), solved=np.array([True, True]))
    np.testing.assert_array_equal(plain.sanitised().extras["nonfinite"], [True, False])


# -- XOR -------------------------------------------------------------------------------------

def test_xor_nan_weights_fail_instead_of_scoring_like_silence():
    # offsetradius 1e200: the diameter overflows, every weight is NaN; threshold neurons turned
    # NaN potentials into 0 outputs and every network scored 1/(0.5 + ε) = 1.996
    config = load_config(THESIS / "xor.xml").with_senmp(offsetradius=1e200)
    task = make_task(config)
    pop = initial_population(8, task.spec.n, np.random.default_rng(0), offset_radius=1e200)
    ev = task.evaluate(pop)
    _assert_failed(ev, np.ones(8, dtype=bool))
    assert np.all(np.isinf(ev.extras["mse"]))
    assert not task.milestones(ev)["ensemble_mse"] and not task.milestones(ev)["perfect_network"]
    assert not np.isnan(senmp.evaluate(config, pop)).any()


def test_xor_flags_only_the_networks_that_met_nan():
    config = load_config(THESIS / "xor.xml").with_system(enabletau=True, enablefeedback=True)
    task = make_task(config)
    pop = initial_population(6, task.spec.n, np.random.default_rng(1), lambda_=0.3)
    clean = task.evaluate(pop)
    ev = task.evaluate(_poisoned(pop))
    bad = np.array([False, True, True, True, False, False])
    _assert_failed(ev, bad)
    np.testing.assert_array_equal(ev.fitness[~bad], clean.fitness[~bad])
    assert not clean.extras["nonfinite"].any()


# -- double pole ------------------------------------------------------------------------------

def _dpv(**system):
    return load_config(THESIS / "dpv.xml").with_system(time=1000, **system).with_senmp(configs=6)


def test_dpv_nan_physics_is_not_solved():
    # polelength 1e-10: the physics is NaN at once, no failure test was ever true, and every
    # network "balanced" all its steps
    task = make_task(_dpv(polelength=1e-10))
    pop = initial_population(6, task.spec.n, np.random.default_rng(2), lambda_=0.3)
    ev = task.evaluate(pop, task.draw(6, np.random.default_rng(3)))
    _assert_failed(ev, np.ones(6, dtype=bool))
    assert ev.extras["steps"].max() < 1000
    assert task.solution_index(ev) is None
    assert not any(task.milestones(ev).values())


@pytest.mark.parametrize("protocol", ["thesis", "gruau"])
def test_dpv_nan_genomes_fail_alone(protocol):
    task = make_task(_dpv(protocol=protocol))
    pop = initial_population(6, task.spec.n, np.random.default_rng(4), lambda_=0.3)
    draws = task.draw(6, np.random.default_rng(5))
    clean = task.evaluate(pop, draws)
    ev = task.evaluate(_poisoned(pop), draws)
    bad = np.array([False, True, True, True, False, False])
    _assert_failed(ev, bad)
    np.testing.assert_array_equal(ev.fitness[~bad], clean.fitness[~bad])
    if protocol == "gruau":
        assert not ev.extras["nonfinite"][int(np.argmax(ev.fitness))]


def test_dpv_gruau_nan_physics_has_no_champion_solution():
    task = make_task(_dpv(protocol="gruau", polelength=1e-10))
    pop = initial_population(4, task.spec.n, np.random.default_rng(6), lambda_=0.3)
    ev = task.evaluate(pop, None)
    _assert_failed(ev, np.ones(4, dtype=bool))
    assert task.solution_index(ev) is None and (ev.extras["generalisation"] == -1).all()


@njit
def _infinite_outputs(wf, wr, tau, v, y, inputs):
    y[0] = np.inf
    y[1] = -np.inf


def test_infinite_outputs_end_the_episode():
    # a comparison of the outputs gave +10 N and the cart balanced on: the force is NaN now
    steps, nonfinite = episode_kernels(_infinite_outputs).thesis_population(
        np.zeros((2, 2, 2)), np.zeros((2, 2, 2)), np.zeros((2, 2)),
        np.zeros(2), True, 1000, 2.4, 0.5, 0, 2, 0.0, True, np.zeros(2), np.zeros(2))
    assert steps.tolist() == [0, 0] and nonfinite.all()


def test_nonreset_neurons_do_not_inherit_nan():
    config = load_config(THESIS / "dpnv.xml").with_system(time=200).with_senmp(
        configs=4, resetactionpotential=False)
    task = make_task(config)
    pop = initial_population(4, task.spec.n, np.random.default_rng(7), lambda_=0.3)
    pop[0, -1, TAU] = np.nan
    ev = task.evaluate(pop, task.draw(4, np.random.default_rng(8)))
    np.testing.assert_array_equal(ev.extras["nonfinite"], [True, False, False, False])
    assert np.isfinite(task._v).all() and np.isfinite(task._y).all()


# -- navigation ---------------------------------------------------------------------------------

def test_navigation_nan_network_fails_and_the_robot_stays_finite():
    config = load_config(THESIS / "navigation.xml").with_system(time=30).with_senmp(configs=4)
    task = make_task(config)
    pop = initial_population(4, task.spec.n, np.random.default_rng(9), lambda_=0.05)
    pop[1, -1, X] = np.nan  # an output neuron: its weights, then its output, are NaN
    pop[2, 0, TAU] = np.inf  # a sensory neuron: its potential is infinite, outputs stay finite
    ev = task.evaluate(pop)
    _assert_failed(ev, np.array([False, True, True, False]))
    assert ev.extras["steps"][1] == 0 and ev.extras["distance"][1] == 0.0  # never moved on NaN
    assert np.isfinite(task.robot.pose).all()
    assert np.isfinite(task.v).all() and np.isfinite(task.y).all()
    assert not np.isnan(senmp.evaluate(config, pop)).any()


def test_navigation_nan_weights_fail():
    config = load_config(THESIS / "navigation.xml").with_system(time=10).with_senmp(configs=3)
    task = make_task(config)
    pop = initial_population(3, task.spec.n, np.random.default_rng(10), lambda_=0.05)
    pop[0, ::2, X], pop[0, 1::2, X] = 1e200, -1e200  # the diameter overflows: NaN weights
    ev = task.evaluate(pop)
    _assert_failed(ev, np.array([True, False, False]))


# -- the run ---------------------------------------------------------------------------------------

def _rows(path: Path) -> list[dict[str, str]]:
    with open(path / "generations.csv", newline="") as fh:
        return list(csv.DictReader(fh))


def test_run_counts_nonfinite_networks_and_never_solves_on_them(tmp_path):
    config = load_config(THESIS / "dpv.xml").with_system(polelength=1e-10, time=1000)
    summary = Run(config.with_senmp(configs=4), seed=1, out=tmp_path / "nan").run(2)
    assert not summary["solved"] and summary["best_fitness"] == 0.0
    assert summary["milestones"] == {"balanced_1000": None, "solved": None}
    rows = _rows(tmp_path / "nan")
    assert [r["nonfinite"] for r in rows] == ["4", "4"]
    assert all(float(r["best_fitness"]) == 0.0 for r in rows)


def test_generations_csv_always_has_the_nonfinite_column(tmp_path):
    config = load_config(THESIS / "xor.xml")
    Run(config, seed=2, out=tmp_path / "xor").run(2)
    assert [r["nonfinite"] for r in _rows(tmp_path / "xor")] == ["0", "0"]
