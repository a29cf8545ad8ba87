"""Selection shaping of factored sampling (rank, Boltzmann, elite) on hand-made fitness vectors;
the thesis's fitness-proportional step unchanged."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from senmp.config import load_config
from senmp.errors import ConfigError
from senmp.model import initial_population
from senmp.search.operators import (
    MutationParams,
    elite_indices,
    factored_sampling,
    mutate,
    next_generation,
    selection_probabilities,
)
from senmp.search.senmp import Senmp, mutation_params

ROOT = Path(__file__).resolve().parents[2]


def test_proportional_is_unchanged():
    np.testing.assert_array_equal(selection_probabilities(np.array([1.0, 3.0, 0.0])),
                                  [0.25, 0.75, 0.0])
    np.testing.assert_array_equal(selection_probabilities(np.zeros(4)), np.full(4, 0.25))


def test_rank_on_hand_made_vectors():
    np.testing.assert_allclose(selection_probabilities(np.array([0.3, 0.1, 0.2]), "rank"),
                               np.array([3.0, 1.0, 2.0]) / 6.0, rtol=1e-15)
    # ties share the mean of their ranks: 1.5, 1.5, 3
    np.testing.assert_allclose(selection_probabilities(np.array([0.1, 0.1, 0.2]), "rank"),
                               np.array([1.5, 1.5, 3.0]) / 6.0, rtol=1e-15)
    np.testing.assert_allclose(selection_probabilities(np.zeros(3), "rank"), np.full(3, 1 / 3))


def test_boltzmann_on_hand_made_vectors():
    f = np.array([0.0, 1.0, 2.0])
    sd = np.sqrt(2.0 / 3.0)  # the population's sd
    w = np.exp(2.0 * (f - 2.0) / sd)
    np.testing.assert_allclose(selection_probabilities(f, "boltzmann", 2.0), w / w.sum(),
                               rtol=1e-14)
    # independent of the fitness's scale and offset (the damping fitness's few percent)
    np.testing.assert_allclose(selection_probabilities(0.1 + 0.002 * f, "boltzmann", 2.0),
                               w / w.sum(), rtol=1e-9)
    np.testing.assert_array_equal(selection_probabilities(np.full(5, 0.11), "boltzmann", 3.0),
                                  np.full(5, 0.2))
    p = selection_probabilities(np.array([0.1, 0.1001, 0.1002, 0.1003]), "boltzmann", 4.0)
    assert p[3] / p[0] > 100  # strong pressure where f/Σf would be nearly uniform


def test_exprank_on_hand_made_vectors():
    # ranks from the top 2, 3, 1: weights e^{-b}, e^{-2b}, 1
    b = 0.5
    w = np.array([np.exp(-b), np.exp(-2 * b), 1.0])
    np.testing.assert_allclose(selection_probabilities(np.array([0.2, 0.1, 0.3]), "exprank", b),
                               w / w.sum(), rtol=1e-15)
    # ties share the mean of their ranks from the top: 1.5, 1.5, 3
    w = np.array([np.exp(-0.5 * b), np.exp(-0.5 * b), np.exp(-2 * b)])
    np.testing.assert_allclose(selection_probabilities(np.array([7.0, 7.0, 1.0]), "exprank", b),
                               w / w.sum(), rtol=1e-15)
    np.testing.assert_allclose(selection_probabilities(np.zeros(4), "exprank", 3.0),
                               np.full(4, 0.25), rtol=1e-15)
    # depends on the order alone: an outlier takes no more than its rank gives it
    a = selection_probabilities(np.array([1.0, 2.0, 3.0, 4.0]), "exprank", 1.0)
    c = selection_probabilities(np.array([1.0, 2.0, 3.0, 4000.0]), "exprank", 1.0)
    np.testing.assert_array_equal(a, c)
    assert c[3] / c[2] == pytest.approx(np.e, rel=1e-14)


def test_unknown_selection_refused():
    with pytest.raises(ValueError, match="unknown selection"):
        selection_probabilities(np.ones(3), "tournament")


def test_elite_indices_best_first_lowest_index_on_ties():
    assert elite_indices(np.array([0.2, 0.5, 0.5, 0.1]), 3).tolist() == [1, 2, 0]


def test_default_next_generation_is_the_thesis_step_draw_for_draw():
    rng_pop = np.random.default_rng(0)
    pop = initial_population(12, 7, rng_pop, lambda_=0.1)
    fitness = np.arange(12.0)
    params = MutationParams(lambda_=0.05)
    a, b = np.random.default_rng(5), np.random.default_rng(5)
    old = mutate(factored_sampling(pop, fitness, a), a, params)
    new = next_generation(pop, fitness, b, params)
    np.testing.assert_array_equal(old, new)
    assert a.bit_generator.state == b.bit_generator.state


def test_elite_networks_stand_whole_and_unmutated():
    pop = initial_population(10, 5, np.random.default_rng(1), lambda_=0.1)
    fitness = np.array([1.0, 9.0, 3.0, 8.0, 0.0, 2.0, 7.0, 4.0, 5.0, 6.0])
    params = MutationParams(lambda_=0.05, selection="boltzmann", beta=2.0, elite=3)
    new = next_generation(pop, fitness, np.random.default_rng(2), params)
    assert new.shape == pop.shape
    for slot, old in enumerate([1, 3, 6]):  # best first
        np.testing.assert_array_equal(new[slot], pop[old])
    mutated = new[3:]
    assert not any(np.array_equal(m, p) for m in mutated for p in pop)


def test_config_attributes_reach_the_search(tmp_path):
    text = (ROOT / "examples/thesis/dpnv.xml").read_text().replace(
        "<senmp configs='48'", "<senmp configs='48' selection='rank' elite='2'")
    path = tmp_path / "x.xml"
    path.write_text(text)
    config = load_config(path)
    params = mutation_params(config)
    assert (params.selection, params.elite, params.beta) == ("rank", 2, 2.0)
    search = Senmp.from_config(config, seed=1)
    restored = Senmp.from_state_dict(search.state_dict())
    assert restored.params == params
    thesis = mutation_params(load_config(ROOT / "examples/thesis/dpnv.xml"))
    assert (thesis.selection, thesis.elite) == ("proportional", 0)


def test_exprank_from_a_file_shapes_the_resampling(tmp_path):
    text = (ROOT / "examples/thesis/dpnv.xml").read_text().replace(
        "<senmp configs='48'", "<senmp configs='48' selection='exprank' beta='0.5'")
    path = tmp_path / "x.xml"
    path.write_text(text)
    params = mutation_params(load_config(path))
    assert (params.selection, params.beta) == ("exprank", 0.5)
    pop = initial_population(6, 4, np.random.default_rng(3), lambda_=0.1)
    fitness = np.array([0.5, 0.1, 0.9, 0.3, 0.7, 0.2])
    a, b = np.random.default_rng(4), np.random.default_rng(4)
    shaped = selection_probabilities(fitness, "exprank", 0.5)
    expected = mutate(factored_sampling(pop, fitness, a, shaped), a, params)
    np.testing.assert_array_equal(next_generation(pop, fitness, b, params), expected)


@pytest.mark.parametrize("attr,name", [("elite='48'", "elite"), ("selection='best'", "selection"),
                                       ("beta='0'", "beta")])
def test_bad_selection_attributes_are_one_line_errors(tmp_path, attr, name):
    text = (ROOT / "examples/thesis/dpnv.xml").read_text().replace(
        "<senmp configs='48'", f"<senmp configs='48' {attr}")
    path = tmp_path / "x.xml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=name) as info:
        load_config(path)
    assert "\n" not in str(info.value)
