"""Network batches a task can step: SENMP's genomes and the peers' dense networks keep one
protocol, and a readout's function gives the midpoint and range a task reads them with."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from senmp.config import load_config
from senmp.model import (
    FEEDBACK,
    GenomeBatch,
    NetworkBatch,
    NetworkSpec,
    Readout,
    initial_population,
)
from senmp.model.dense import DenseBatch, pad_networks
from senmp.model.weights import lateral_weights

ROOT = Path(__file__).resolve().parents[2]


def test_senmp_networks_are_a_batch_of_their_weights_and_tau():
    config = load_config(ROOT / "examples/thesis/dpv.xml")
    spec = NetworkSpec.from_config(config.network)
    rng = np.random.default_rng(1)
    pop = initial_population(3, spec.n, rng)
    pop[..., FEEDBACK] = rng.uniform(-3.0, 3.0, pop.shape[:2])  # recurrent weights, not 0
    batch = GenomeBatch.of(spec, pop, recurrent=False)
    assert isinstance(batch, NetworkBatch) and len(batch) == 3
    wf, wr = lateral_weights(spec, pop)
    np.testing.assert_array_equal(batch.parameters[0], wf)
    assert not batch.parameters[1].any() and wr.any()  # recurrent=False: none
    assert batch.step is spec.program and batch.units == spec.n and batch.n_inputs == 6
    out = spec.output_slice
    assert batch.readout == Readout(out.start, out.stop - out.start, "tanh")
    pop[2, 0, 0] = np.nan
    assert GenomeBatch.of(spec, pop).finite().tolist() == [True, True, False]


def test_dense_networks_are_a_batch_read_by_the_papers_mapping():
    a = (np.ones((1, 3)), np.array([[0.5], [1.0]]), np.ones(1))
    b = (np.full((2, 4), np.inf), np.full((2, 2), 3.0), np.ones(2))
    batch = pad_networks([a, b], n_inputs=2, unit="sigmoid")
    assert isinstance(batch, NetworkBatch)
    assert (len(batch), batch.units, batch.n_inputs, batch.carried) == (2, 2, 2, None)
    assert batch.readout == Readout(0, 1, "logistic", gain=1.0)
    assert batch.finite().tolist() == [True, False]
    with pytest.raises(ValueError, match="unit kind 'relu'"):
        DenseBatch(batch.w, batch.bias_gain, batch.active, "relu")


@pytest.mark.parametrize(("function", "midpoint", "span"), [
    ("tanh", 0.0, (-1.0, 1.0)), ("linear", 0.0, (-1.0, 1.0)), ("logistic", 0.5, (0.0, 1.0)),
    ("threshold", 0.5, (0.0, 1.0)), ("pulsed", 0.5, (0.0, 1.0))])
def test_a_readout_midpoint_is_that_of_its_functions_range(function, midpoint, span):
    readout = Readout(0, 1, function)
    assert readout.midpoint == midpoint and readout.range == span and readout.gain is None


def test_an_unknown_output_function_is_refused():
    with pytest.raises(ValueError, match="output function 'relu'"):
        Readout(0, 1, "relu")
