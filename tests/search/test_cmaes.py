"""CMA-ES on the SENMP genome: searched genes, decoding, objective sense, exact replay."""

from __future__ import annotations

import json

import cma
import numpy as np
import pytest

import senmp
from senmp.errors import RunError
from senmp.model import FEEDBACK, PHASE, SIGMA, TAU, X, Y
from senmp.model.network import NetworkSpec
from senmp.search import make_search, restore_search
from senmp.search.cmaes import CmaEs, gene_steps, searched_genes
from senmp.search.senmp import mutation_params


@pytest.fixture
def xor(thesis_file):
    return senmp.load_config(thesis_file("xor")).with_senmp(method="cmaes", configs=8)


def _cmaes(config, seed=1) -> CmaEs:
    s = make_search(config, NetworkSpec.from_config(config.network), seed)
    assert isinstance(s, CmaEs)
    return s


def test_only_the_evolving_genes_are_searched(xor, thesis_file):
    s = _cmaes(xor)  # xor.xml: τ and φ disabled
    assert s.genes == (X, Y, PHASE, SIGMA) and s.es.N == 5 * 4 and s.es.popsize == 8
    dpv = senmp.load_config(thesis_file("dpv")).with_senmp(method="cmaes", configs=8)
    assert _cmaes(dpv).genes == (X, Y, PHASE, FEEDBACK, TAU, SIGMA)
    locked = _cmaes(dpv.with_senmp(locksigma=True))
    assert locked.genes == (X, Y, PHASE, FEEDBACK, TAU) and locked.es.N == 19 * 5
    for _ in range(3):
        locked.tell(np.ones(8))
    assert np.all(locked.ask()[..., SIGMA] == dpv.senmp.offsetsigma)


def test_start_and_step_sizes_follow_the_senmp_initialisation(xor):
    s = _cmaes(xor.with_senmp(cmasigma=0.5))
    assert s.sigma0 == 0.5
    assert np.array_equal(s.es.mean, s.start[:, s.genes].ravel())
    assert np.all(np.abs(s.start[:, [X, Y]]) <= 0.01) and np.all(s.start[:, SIGMA] == 0.05)
    steps = gene_steps(mutation_params(xor), s.start, s.genes)
    assert steps[0] == steps[1] == 0.01 and steps[3] == pytest.approx(0.001)
    assert steps[2] > 0.01  # the normalised phase: 2πλ/d with d < 2π
    np.testing.assert_array_equal(s.stds, np.tile(steps, 5))


def test_decoding_keeps_the_genome_constraints(xor, thesis_file):
    dpv = senmp.load_config(thesis_file("dpv")).with_senmp(method="cmaes", configs=8)
    s = _cmaes(dpv)
    z = np.random.default_rng(0).normal(0.0, 1.0, (3, s.es.N))
    z[0, 5] = 0.0  # the 2σ² of neuron 0 exactly 0
    pop = s.decode(z)
    assert pop.shape == (3, 19, 6)
    assert np.all(pop[..., TAU] >= 0) and np.all(pop[..., SIGMA] > 0)
    np.testing.assert_array_equal(pop[..., X], z.reshape(3, 19, 6)[..., X])
    np.testing.assert_array_equal(np.abs(z.reshape(3, 19, 6)[1:, :, TAU]), pop[1:, :, TAU])
    assert searched_genes(mutation_params(xor)) == (X, Y, PHASE, SIGMA)


def test_cmaes_maximises_fitness(xor):
    """CMA-ES minimises; told −fitness it must climb a smooth fitness, not descend it."""
    s = _cmaes(xor.with_senmp(configs=12))

    def fitness(pop):
        return 1.0 / (1.0 + np.sum((pop[..., X] - 0.3) ** 2, axis=1))

    first = fitness(s.ask()).mean()
    for _ in range(60):
        s.tell(fitness(s.ask()))
    assert fitness(s.ask()).mean() > 0.95 > first


def test_another_cma_version_is_refused(xor):
    s = _cmaes(xor)
    s.tell(np.ones(8))
    state = s.state_dict()
    header = json.loads(state["header"])
    header["cma_version"] = "0.0.1"
    state["header"] = json.dumps(header)
    with pytest.raises(RunError, match=f"cma 0.0.1, cma {cma.__version__}.*cma==0.0.1"):
        restore_search(state, "ckpt")


def test_a_replay_that_diverges_is_refused(xor):
    s = _cmaes(xor)
    for g in range(3):
        s.tell(np.arange(8.0) + g)
    state = s.state_dict()
    state["told"] = state["told"][:, ::-1].copy()
    with pytest.raises(RunError, match="ckpt: replaying the CMA-ES state did not reproduce"):
        restore_search(state, "ckpt")


@pytest.mark.parametrize("changes", [
    {"cmasigma": 1e6}, {"cmasigma": 1e-6}, {"cmasigma": 1e-6, "lambda_": 1e-12},
    {"cmasigma": 1e6, "lambda_": 1.0}, {"cmasigma": 1e-6, "lambda_": 1e-12, "offsetradius": 1000},
])
def test_the_ends_of_the_allowed_ranges_give_a_working_strategy(xor, thesis_file, changes):
    """cmasigma and lambda at the bounds of docs/decisions.md: pycma starts, samples finite
    candidates and adapts (beyond them it fails an assertion of its own)."""
    for config in (xor, senmp.load_config(thesis_file("dpnv")).with_senmp(method="cmaes",
                                                                          configs=8)):
        s = _cmaes(config.with_senmp(**changes))
        for _ in range(20):
            assert np.isfinite(s.ask()).all()
            s.tell(np.random.default_rng(s.generation).random(8))
        assert np.isfinite(s.es.mean).all() and 0 < s.es.sigma < np.inf

