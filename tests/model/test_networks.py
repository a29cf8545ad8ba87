"""``Networks``: an ensemble ready to step, checked against weights and a plain loop by hand."""

from __future__ import annotations

import numpy as np
import pytest

import senmp
from senmp.config import loads_config
from senmp.model import FEEDBACK, PHASE, SIGMA, TAU, X, Y
from senmp.model.network import NetworkSpec
from senmp.model.networks import Networks

LINEAR_2_1 = """<controller epochs='2'>
  <functionsystem inputs='2' outputs='1'/>
  <senmp configs='3'>
    <neuralnetwork>
      <layer id='in' size='2' type='input' function='linear' time='0'/>
      <layer id='out' size='1' type='output' function='linear' time='2'/>
      <connection from='in' to='out' function='forward' time='1'/>
      <interval id='forward' begin='0' end='2'/>
      <interval id='recurrent' begin='3' end='3'/>
    </neuralnetwork>
  </senmp>
</controller>"""
TOLERANCE = 1e-12  # against a plain loop in Python floats: a few roundings apart


@pytest.fixture
def linear():
    config = loads_config(LINEAR_2_1, "linear.xml")
    rng = np.random.default_rng(7)
    pop = np.empty((3, 3, 6))
    pop[..., X], pop[..., Y] = rng.uniform(-1, 1, (3, 3)), rng.uniform(-1, 1, (3, 3))
    pop[..., PHASE] = rng.uniform(-np.pi, np.pi, (3, 3))
    pop[..., FEEDBACK] = 0.0
    pop[..., TAU] = rng.uniform(0.1, 0.9, (3, 3))
    pop[..., SIGMA] = rng.uniform(0.2, 2.0, (3, 3))
    return config, pop


def _by_hand(config, genome, inputs):
    """Outputs of the linear 2-1 network from rest, step after step, as the thesis defines
    one step: inputs added to the input potentials, y = v, then v ← τ·v, and the output
    neuron sums w·y of the inputs before its own update."""
    wf, _ = senmp.weights(config, genome)
    w = [float(wf[2, 0]), float(wf[2, 1])]
    tau = [float(t) for t in genome[:, TAU]]
    v = [0.0, 0.0, 0.0]
    outs = []
    for x in inputs:
        y_in = []
        for k in range(2):
            v[k] += float(x[k])
            y_in.append(v[k])
            v[k] *= tau[k]
        v[2] += w[0] * y_in[0] + w[1] * y_in[1]
        outs.append(v[2])
        v[2] *= tau[2]
    return outs


def test_ensemble_step_matches_the_weights_and_a_plain_loop(linear):
    config, pop = linear
    inputs = np.array([[1.0, 0.0], [0.5, -2.0], [0.0, 0.0], [3.0, 1.0]])
    nets = Networks(NetworkSpec.from_config(config.network), pop)
    assert len(nets) == 3 and (nets.n_inputs, nets.n_outputs) == (2, 1)
    got = np.stack([nets.step(np.tile(x, (3, 1))) for x in inputs])  # (T, N, 1)
    assert got.shape == (4, 3, 1)
    for i in range(3):
        assert got[:, i, 0] == pytest.approx(_by_hand(config, pop[i], inputs), rel=TOLERANCE,
                                             abs=TOLERANCE)


def test_one_network_steps_as_its_row_of_the_ensemble(linear):
    config, pop = linear
    spec = NetworkSpec.from_config(config.network)
    whole, alone = Networks(spec, pop), Networks(spec, pop)
    x = np.array([[0.3, -0.7], [1.0, 2.0], [0.0, 1.0]])
    for _ in range(3):
        rows = whole.step(x)
        for i in range(3):
            assert alone[i].step(x[i]) == pytest.approx(rows[i], rel=TOLERANCE, abs=0)
    assert np.array_equal(alone[1].weights[0], whole.weights[0][1])
    assert np.array_equal(alone[1].tau, pop[1, :, TAU])


def test_reset_returns_to_rest_and_one_input_row_goes_to_every_network(linear):
    config, pop = linear
    nets = Networks(NetworkSpec.from_config(config.network), pop)
    first = nets.step(np.array([1.0, 2.0]))  # (n_inputs,) broadcast to every network
    nets.step(np.array([5.0, 5.0]))
    nets.reset()
    assert np.array_equal(nets.step(np.array([1.0, 2.0])), first)
    nets[0].reset()
    assert not nets.potentials[0].any() and nets.potentials[1].any()


def test_the_xor_task_and_networks_give_the_same_outputs(thesis_file):
    from senmp.tasks.xor import PATTERNS, responses

    config = senmp.load_config(thesis_file("xor"))
    spec = NetworkSpec.from_config(config.network)
    pop = senmp.model.initial_population(5, spec.n, np.random.default_rng(3))
    nets = Networks(spec, pop)
    out = []
    for x in PATTERNS:
        nets.reset()
        out.append(nets.step(x))
    assert np.array_equal(np.stack(out, axis=1), responses(spec, pop))


@pytest.mark.parametrize("shape", [(3,), (2, 2), (3, 3)])
def test_inputs_of_the_wrong_shape_are_refused(linear, shape):
    config, pop = linear
    nets = Networks(NetworkSpec.from_config(config.network), pop)
    with pytest.raises(ValueError, match="inputs of shape"):
        nets.step(np.zeros(shape))
    with pytest.raises(IndexError):
        nets[3]
