"""Factored sampling, the standard EA, the SENMP mutation and the ask/tell state."""

from __future__ import annotations

import numpy as np
import pytest

import senmp
from senmp.model import FEEDBACK, PHASE, SIGMA, TAU, X, Y, diameters, initial_population
from senmp.search import (
    RECOMBINATIONS,
    MutationParams,
    Senmp,
    factored_sampling,
    mutate,
    selection_probabilities,
    standard_ea,
)


def _marked(size: int, neurons: int) -> np.ndarray:
    """Network i's neuron k carries x = i (its network) and y = k (its cluster)."""
    pop = np.zeros((size, neurons, 6))
    pop[..., X] = np.arange(size)[:, None]
    pop[..., Y] = np.arange(neurons)[None, :]
    return pop


def test_selection_probabilities():
    np.testing.assert_allclose(selection_probabilities(np.array([1.0, 3.0])), [0.25, 0.75])
    np.testing.assert_allclose(selection_probabilities(np.zeros(4)), [0.25] * 4)
    for bad in ([1.0, -1.0], [np.nan, 1.0], [np.inf, 1.0]):
        with pytest.raises(ValueError, match="finite and non-negative"):
            selection_probabilities(np.array(bad))


def test_factored_sampling_mixes_clusters_from_different_parents():
    rng = np.random.default_rng(0)
    pop = _marked(20, 10)
    new = factored_sampling(pop, np.ones(20), rng)
    assert np.array_equal(new[..., Y], pop[..., Y])  # neuron k comes from cluster k
    parents_per_network = [len(set(new[i, :, X])) for i in range(20)]
    assert max(parents_per_network) >= 5  # a network recombines many old networks
    assert len(set(new[..., X].ravel())) > 10


def test_factored_sampling_follows_fitness():
    rng = np.random.default_rng(1)
    pop = _marked(8, 6)
    only = np.zeros(8)
    only[3] = 2.0
    assert np.all(factored_sampling(pop, only, rng)[..., X] == 3)
    fitness = np.array([1.0, 0, 0, 0, 0, 0, 0, 3.0])
    draws = np.concatenate([factored_sampling(pop, fitness, rng)[..., X].ravel()
                            for _ in range(400)])
    assert set(np.unique(draws)) == {0.0, 7.0}
    assert np.mean(draws == 7.0) == pytest.approx(0.75, abs=0.02)


def test_standard_ea_takes_whole_genes_from_two_different_parents():
    rng = np.random.default_rng(2)
    pop = _marked(10, 12)
    pop[..., PHASE] = pop[..., X] * 10 + pop[..., Y]  # gene identity: all columns agree
    fitness = np.zeros(10)
    fitness[[2, 5]] = 1.0
    for _ in range(20):
        new = standard_ea(pop, fitness, rng)
        assert np.array_equal(new[..., PHASE], new[..., X] * 10 + new[..., Y])
        for i in range(10):
            assert set(new[i, :, X]) <= {2.0, 5.0}
    # two different parents even if only one network has fitness: 4 and one of the others
    one = np.zeros(10)
    one[4] = 1.0
    new = standard_ea(pop, one, rng)
    for i in range(10):
        parents = set(new[i, :, X])
        assert len(parents) <= 2 and (4.0 in parents or len(parents) == 1)
    assert any(len(set(new[i, :, X])) == 2 for i in range(10))


def test_normalised_phase_noise_shrinks_as_one_over_diameter():
    base = initial_population(30, 8, np.random.default_rng(3), lambda_=0.01)
    base[..., SIGMA] = 0.05
    wide = base.copy()
    wide[..., X] *= 40
    wide[..., Y] *= 40
    d_small, d_wide = diameters(base), diameters(wide)
    np.testing.assert_allclose(d_wide, 40 * d_small)
    params = MutationParams(lambda_=0.01, normalize_phase=True)
    dtheta_small = mutate(base, np.random.default_rng(9), params)[..., PHASE] - base[..., PHASE]
    dtheta_wide = mutate(wide, np.random.default_rng(9), params)[..., PHASE] - wide[..., PHASE]
    np.testing.assert_allclose(dtheta_small, 40 * dtheta_wide, rtol=1e-12)
    # and the bound: |Δθ| <= 2πλ/d per network
    assert np.all(np.abs(dtheta_small) <= 2 * np.pi * 0.01 / d_small[:, None] + 1e-15)
    assert np.abs(dtheta_small).max() > 0.8 * 2 * np.pi * 0.01 / d_small.min()
    raw = MutationParams(lambda_=0.01, normalize_phase=False)
    d1 = mutate(base, np.random.default_rng(9), raw)[..., PHASE] - base[..., PHASE]
    d2 = mutate(wide, np.random.default_rng(9), raw)[..., PHASE] - wide[..., PHASE]
    np.testing.assert_allclose(d1, d2)
    assert np.abs(d1).max() <= 0.01


def test_mutation_switches():
    rng = np.random.default_rng(5)
    pop = initial_population(12, 5, rng, lambda_=0.01)
    pop[..., FEEDBACK] = 0.3
    lam = 0.01
    m = mutate(pop, np.random.default_rng(1), MutationParams(lambda_=lam))
    assert np.all(np.abs(m[..., X] - pop[..., X]) <= lam)
    assert np.all(np.abs(m[..., Y] - pop[..., Y]) <= lam)
    assert not np.allclose(m[..., X] - pop[..., X], m[..., Y] - pop[..., Y])  # afresh per gene
    assert np.all(m[..., TAU] >= 0) and np.all(m[..., SIGMA] > 0)
    assert np.all(np.abs(m[..., SIGMA] - pop[..., SIGMA]) <= lam / 10 + 1e-15)
    assert np.all(np.abs(m[..., FEEDBACK] - 0.3) <= lam)
    locked = mutate(pop, np.random.default_rng(1), MutationParams(lock_sigma=True))
    assert np.array_equal(locked[..., SIGMA], pop[..., SIGMA])
    off = mutate(pop, np.random.default_rng(1),
                 MutationParams(enable_tau=False, enable_feedback=False))
    assert not off[..., TAU].any() and not off[..., FEEDBACK].any()
    d = diameters(pop)[:, None]
    nf = mutate(pop, np.random.default_rng(1), MutationParams(normalize_feedback=True,
                                                              normalize_tau=True))
    assert np.all(np.abs(nf[..., FEEDBACK] - 0.3) <= lam / d + 1e-15)
    assert np.abs(nf[..., FEEDBACK] - 0.3).max() > lam  # 1/d > 1 in a small cloud


def test_normalization_radius_floors_the_diameter():
    pop = initial_population(10, 5, np.random.default_rng(5), lambda_=0.01)
    r = 0.5
    p = MutationParams(normalize_phase=True, normalization_radius=r)
    dtheta = mutate(pop, np.random.default_rng(2), p)[..., PHASE] - pop[..., PHASE]
    assert np.abs(dtheta).max() <= 2 * np.pi * 0.01 / (2 * np.sqrt(2) * (r + 0.01)) + 1e-15


def test_initial_population_follows_the_pseudo_code():
    rng = np.random.default_rng(0)
    pop = initial_population(200, 6, rng, lambda_=0.01, offset_radius=0.2, offset_sigma=0.05)
    assert np.abs(pop[..., [X, Y]]).max() <= 0.21
    assert np.abs(pop[..., [X, Y]]).max() > 0.2
    assert np.abs(pop[..., PHASE]).max() <= np.pi
    assert not pop[..., FEEDBACK].any() and np.all(pop[..., SIGMA] == 0.05)
    assert np.abs(pop[..., TAU]).max() <= 0.01 and pop[..., TAU].min() < 0


def test_registry_and_ask_tell_state_round_trip(thesis_file):
    assert set(RECOMBINATIONS) == {"factoredsampling", "ea"}
    config = senmp.load_config(thesis_file("dpv"))
    for method in RECOMBINATIONS:
        s = Senmp.from_config(config.with_senmp(method=method), 19, seed=11)
        s.tell(np.arange(48, dtype=float))
        copy = Senmp.from_state_dict(s.state_dict())
        fit = np.random.default_rng(0).uniform(0, 1, 48)
        s.tell(fit)
        copy.tell(fit)
        assert np.array_equal(s.ask(), copy.ask())
        assert (copy.generation, copy.evaluations) == (2, 96)
    with pytest.raises(ValueError, match="fitness values"):
        s.tell(np.ones(3))


def test_xor_switches_reach_the_search(thesis_file):
    config = senmp.load_config(thesis_file("xor"))  # enabletau, enablefeedback false
    s = Senmp.from_config(config, 5, seed=1)
    assert not s.ask()[..., TAU].any()
    for _ in range(3):
        s.tell(np.ones(24))
    assert not s.ask()[..., TAU].any() and not s.ask()[..., FEEDBACK].any()


def test_from_config_takes_the_network_size_from_the_config(thesis_file):
    config = senmp.load_config(thesis_file("dpv"))
    s = Senmp.from_config(config, seed=2)
    assert s.ask().shape == (48, 19, 6)
    assert np.array_equal(s.ask(), Senmp.from_config(config, 19, 2).ask())
    with pytest.raises(ValueError, match="has 19 neurons, not 5"):
        Senmp.from_config(config, 5, seed=2)
