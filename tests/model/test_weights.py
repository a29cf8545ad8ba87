"""Eq. 6.1 weights on genomes worked out by hand, and the top-level ``senmp.weights``."""

from __future__ import annotations

import math

import numpy as np
import pytest

import senmp
from senmp.config import loads_config
from senmp.model import diameters, lateral_weights
from senmp.model.network import NetworkSpec

E = math.e


def _gene(x, y, phase, feedback=0.0, tau=0.0, s=0.5):
    return [x, y, phase, feedback, tau, s]


def test_diameter_is_bounding_box_diagonal():
    g = np.array([_gene(0, 0, 0), _gene(3, 1, 0), _gene(1, 4, 0)])
    assert diameters(g) == pytest.approx(5.0)
    assert diameters(np.stack([g, g * 2])).tolist() == pytest.approx([5.0, 10.0])


def test_forward_weights_by_hand(thesis_file):
    config = senmp.load_config(thesis_file("xor"))  # 2 inputs, 2 hidden, 1 output
    genome = np.array([
        _gene(0, 0, 0.0, s=0.5),            # 0 input
        _gene(1, 0, math.pi / 6, s=0.5),    # 1 input
        _gene(0, 1, math.pi / 2, s=1.0),    # 2 hidden
        _gene(1, 1, -math.pi / 2, s=0.5),   # 3 hidden
        _gene(0.5, 0.5, math.pi, s=0.5),    # 4 output
    ])
    wf, wr = senmp.weights(config, genome)
    # diameter sqrt(2); normalised squared distances: 0-2, 1-3: 1/2; 0-3, 1-2: 1; to 4: 1/4
    expected = np.zeros((5, 5))
    expected[2, 0] = math.sin(math.pi / 2 - 0) * E ** (-0.5 / 0.5)
    expected[2, 1] = math.sin(math.pi / 2 - math.pi / 6) * E ** (-1 / 0.5)
    expected[3, 0] = math.sin(-math.pi / 2 - 0) * E ** (-1 / 0.5)
    expected[3, 1] = math.sin(-math.pi / 2 - math.pi / 6) * E ** (-0.5 / 0.5)
    expected[4, 2] = math.sin(math.pi - math.pi / 2) * E ** (-0.25 / 1.0)
    expected[4, 3] = math.sin(math.pi + math.pi / 2) * E ** (-0.25 / 0.5)
    np.testing.assert_allclose(wf, expected, atol=1e-15)
    assert expected[2, 0] == pytest.approx(1 / E)
    assert expected[3, 1] == pytest.approx(-math.sqrt(3) / 2 / E)
    assert not wr.any()  # XOR has no recurrent connection


TWO_LAYERS = """<controller epochs='1'>
  <doublepolesystem nonmarkov='true'/>
  <senmp configs='2'>
    <neuralnetwork biasnodes='1'>
      <layer id='in' size='3' type='input' function='linear' time='0'/>
      <layer id='out' size='2' type='output' function='tanh' time='2'/>
      <connection from='in' to='out' function='forward,recurrent' time='1,3'/>
      <connection from='out' to='out' function='recurrent' time='3'/>
      <interval id='forward' begin='0' end='2'/>
      <interval id='recurrent' begin='3' end='3'/>
    </neuralnetwork>
  </senmp>
</controller>"""


def test_recurrent_weights_carry_tanh_of_the_receivers_feedback():
    config = loads_config(TWO_LAYERS)
    rng = np.random.default_rng(4)
    genome = np.column_stack([
        rng.uniform(-1, 1, 6), rng.uniform(-1, 1, 6), rng.uniform(-3, 3, 6),
        rng.normal(0, 1, 6), np.zeros(6), rng.uniform(0.05, 1, 6),
    ])
    wf, wr = senmp.weights(config, genome)
    d = math.dist((genome[:, 0].min(), genome[:, 1].min()), (genome[:, 0].max(),
                                                            genome[:, 1].max()))
    inputs, outputs = range(4), range(4, 6)

    def w(k, j):  # eq. 6.1 written out for one pair
        dkj = math.dist(genome[k, :2], genome[j, :2]) / d
        return math.sin(genome[k, 2] - genome[j, 2]) * math.exp(-dkj**2 / genome[j, 5])

    for k in range(6):
        for j in range(6):
            fwd = w(k, j) if (k in outputs and j in inputs) else 0.0
            rec_edge = (k in inputs and j in outputs) or (k in outputs and j in outputs and k != j)
            rec = math.tanh(genome[k, 3]) * w(k, j) if rec_edge else 0.0
            assert wf[k, j] == pytest.approx(fwd, abs=1e-14)
            assert wr[k, j] == pytest.approx(rec, abs=1e-14)
    assert np.count_nonzero(wr) == 4 * 2 + 2 and np.count_nonzero(wf) == 4 * 2


def test_ensemble_weights_equal_per_genome_weights():
    config = loads_config(TWO_LAYERS)
    spec = NetworkSpec.from_config(config.network)
    pop = np.random.default_rng(1).uniform(0.05, 1, (7, spec.n, 6))
    wf, wr = lateral_weights(spec, pop)
    for i in range(7):  # NumPy's SIMD exp, sin and tanh loops may round a batch of 7 and a
        a, b = senmp.weights(config, pop[i])  # batch of 1 differently: allow an ulp or two
        np.testing.assert_allclose(wf[i], a, rtol=1e-15, atol=1e-300)
        np.testing.assert_allclose(wr[i], b, rtol=1e-15, atol=1e-300)


def test_weights_rejects_wrong_shape(thesis_file):
    with pytest.raises(ValueError, match="shape"):
        senmp.weights(senmp.load_config(thesis_file("xor")), np.zeros((4, 6)))
