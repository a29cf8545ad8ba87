"""The network step: node functions, slot order, τ retention, feedback one step late."""

from __future__ import annotations

import math

import numpy as np
import pytest

import senmp
from senmp.config import loads_config
from senmp.model import TAU, NetworkSpec, initial_population, lateral_weights, network_step
from senmp.model.network import KIND_BIAS, KIND_HIDDEN, KIND_INPUT, KIND_OUTPUT


def _net(function: str, *, bias: int = 0, recurrent: bool = False) -> NetworkSpec:
    rec = ("<connection from='1' to='1' function='recurrent' time='3'/>" if recurrent else "")
    xml = f"""<controller epochs='1'><xorsystem/><senmp configs='2'>
      <neuralnetwork biasnodes='{bias}'>
        <layer id='0' size='2' type='input' function='linear' time='0'/>
        <layer id='1' size='1' type='output' function='{function}' time='2'/>
        <connection from='0' to='1' function='forward' time='1'/>{rec}
        <interval id='forward' begin='0' end='2'/>
        <interval id='recurrent' begin='3' end='3'/>
      </neuralnetwork></senmp></controller>"""
    return NetworkSpec.from_config(loads_config(xml).network)


def _step(spec, wf, wr, tau, v, y, x):
    network_step(spec.program, wf, wr, tau, v, y, np.asarray(x, dtype=float))
    v2, y2 = v.copy(), y.copy()
    return v2, y2


@pytest.mark.parametrize("function,potential,expected", [
    ("linear", 0.7, 0.7), ("threshold", 0.7, 1.0), ("threshold", 0.0, 0.0),
    ("threshold", -0.2, 0.0), ("tanh", 0.7, math.tanh(0.7)),
    ("logistic", 0.7, 1 / (1 + math.exp(-0.7))), ("pulsed", 0.7, 1.0), ("pulsed", -0.3, 0.0),
])
def test_node_functions(function, potential, expected):
    spec = _net(function)
    wf = np.zeros((3, 3))
    wf[2, 0] = 1.0
    wr = np.zeros((3, 3))
    tau = np.array([0.0, 0.0, 0.5])
    v, y = np.zeros(3), np.zeros(3)
    network_step(spec.program, wf, wr, tau, v, y, np.array([potential, 0.0]))
    assert y[2] == pytest.approx(expected)
    if function == "pulsed" and potential > 0:
        assert v[2] == 0.0  # a spike resets the potential
    else:
        assert v[2] == pytest.approx(0.5 * potential)  # retention factor τ


def test_tau_retains_action_potential_across_steps():
    spec = _net("linear")
    wf = np.zeros((3, 3))
    wf[2, 0] = 2.0
    tau = np.array([0.5, 0.0, 0.25])
    v, y = np.zeros(3), np.zeros(3)
    network_step(spec.program, wf, np.zeros((3, 3)), tau, v, y, np.array([1.0, 0.0]))
    # input: v0 = 1, y0 = 1, v0 -> 0.5; output: v2 = 2, y2 = 2, v2 -> 0.5
    assert (y[0], v[0], y[2], v[2]) == (1.0, 0.5, 2.0, 0.5)
    network_step(spec.program, wf, np.zeros((3, 3)), tau, v, y, np.array([1.0, 0.0]))
    # input: v0 = 0.5 + 1 = 1.5; output: v2 = 0.5 + 3 = 3.5
    assert (y[0], y[2]) == (1.5, 3.5)


def test_feedback_reaches_the_receiver_one_step_later():
    spec = NetworkSpec.from_config(loads_config(_TWO_OUT).network)  # 3 inputs, outputs 3, 4
    wf = np.zeros((5, 5))
    wf[3, 0] = 1.0
    wr = np.zeros((5, 5))
    wr[4, 3] = 0.5  # output neuron 3 feeds back into output neuron 4
    tau = np.zeros(5)
    v, y = np.zeros(5), np.zeros(5)
    network_step(spec.program, wf, wr, tau, v, y, np.array([1.0, 0.0, 0.0]))
    assert y[3] == 1.0 and y[4] == 0.0 and v[4] == 0.5  # arrived after outputs were computed
    network_step(spec.program, wf, wr, tau, v, y, np.zeros(3))
    assert y[4] == 0.5 and y[3] == 0.0


_TWO_OUT = """<controller epochs='1'><doublepolesystem nonmarkov='true'/><senmp configs='2'>
  <neuralnetwork biasnodes='0'>
    <layer id='0' size='3' type='input' function='linear' time='0'/>
    <layer id='1' size='2' type='output' function='linear' time='2'/>
    <connection from='0' to='1' function='forward' time='1'/>
    <connection from='1' to='1' function='recurrent' time='3'/>
    <interval id='forward' begin='0' end='2'/>
    <interval id='recurrent' begin='3' end='3'/>
  </neuralnetwork></senmp></controller>"""


def test_bias_neurons_output_one(thesis_file):
    spec = NetworkSpec.from_config(senmp.load_config(thesis_file("dpv")).network)
    assert (spec.n, spec.n_sensory, spec.n_bias, spec.n_outputs) == (19, 6, 1, 2)
    assert spec.layer_kind.tolist() == [KIND_INPUT] * 6 + [KIND_BIAS] + [KIND_HIDDEN] * 10 + \
        [KIND_OUTPUT] * 2
    v, y = np.zeros(19), np.zeros(19)
    zero = np.zeros((19, 19))
    network_step(spec.program, zero, zero, np.zeros(19), v, y, np.full(6, 0.3))
    assert y[6] == 1.0 and np.all(y[:6] == 0.3)


def test_edge_masks_of_the_dpv_file(thesis_file):
    spec = NetworkSpec.from_config(senmp.load_config(thesis_file("dpv")).network)
    inp, hid, out = slice(0, 7), slice(7, 17), slice(17, 19)
    f = spec.forward_mask
    assert f[hid, inp].all() and f[out, inp].all() and f[out, hid].all()
    assert f.sum() == 7 * 12 + 10 * 2
    r = spec.recurrent_mask
    assert r[inp, hid].all() and r[inp, out].all() and r[hid, out].all()
    assert r.sum() == 7 * 12 + 10 * 2 + 7 * 6 + 10 * 9 + 2 * 1
    assert not np.diag(r).any() and not (f & f.T).any()


@pytest.mark.parametrize("stem", ["xor", "dpv", "dpnv", "navigation"])
def test_specialised_step_is_bit_identical_to_the_interpreter(thesis_file, stem):
    """Bit equality is the claim here, and it holds on any machine: both steps are compiled by
    Numba from the same operations in the same order, without fastmath, so LLVM may neither
    contract a multiply-add into an FMA nor reorder a sum, and both call the same tanh/exp."""
    spec = NetworkSpec.from_config(senmp.load_config(thesis_file(stem)).network)
    rng = np.random.default_rng(3)
    pop = initial_population(1, spec.n, rng, lambda_=0.3)
    pop[..., 3] = rng.normal(0, 1, pop.shape[:2])
    pop[..., TAU] = rng.uniform(0, 0.9, pop.shape[:2])
    wf, wr = lateral_weights(spec, pop)
    tau = np.ascontiguousarray(pop[0, :, TAU])
    a, b = (np.zeros(spec.n), np.zeros(spec.n)), (np.zeros(spec.n), np.zeros(spec.n))
    for _ in range(40):
        x = rng.uniform(-1, 1, spec.n_sensory)
        network_step(spec.program, wf[0], wr[0], tau, *a, x)
        spec.step(wf[0], wr[0], tau, *b, x)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    assert np.any(a[1] != 0)


def test_interpreter_matches_dense_reference(thesis_file):
    """One step of the DPV network equals the slot semantics written out with NumPy."""
    spec = NetworkSpec.from_config(senmp.load_config(thesis_file("dpv")).network)
    rng = np.random.default_rng(8)
    pop = initial_population(1, spec.n, rng, lambda_=0.4)
    pop[..., 3] = rng.normal(0, 1, pop.shape[:2])
    pop[..., TAU] = rng.uniform(0, 0.9, pop.shape[:2])
    wf, wr = (m[0] for m in lateral_weights(spec, pop))
    tau = np.ascontiguousarray(pop[0, :, TAU])
    v, y = rng.normal(0, 1, 19), rng.normal(0, 1, 19)
    vr, yr = v.copy(), y.copy()
    x = rng.uniform(-1, 1, 6)
    network_step(spec.program, wf, wr, tau, v, y, x)
    inp, hid, out = slice(0, 7), slice(7, 17), slice(17, 19)
    vr[:6] += x                                   # slot 0: input layer
    yr[:6] = vr[:6]
    yr[6] = 1.0
    vr[inp] *= tau[inp]
    vr[7:19] += wf[7:19, inp] @ yr[inp]           # slot 1: 0 -> 1, 2
    yr[hid] = np.tanh(vr[hid])                    # slot 2
    vr[hid] *= tau[hid]
    vr[out] += wf[out, hid] @ yr[hid]             # slot 3: 1 -> 2
    yr[out] = np.tanh(vr[out])                    # slot 4
    vr[out] *= tau[out]
    vr += wr @ yr                                 # slot 5: every feedback edge
    np.testing.assert_allclose(y, yr, rtol=1e-12, atol=1e-12)
    keep = np.arange(19) != 6  # a bias neuron's potential is never read
    np.testing.assert_allclose(v[keep], vr[keep], rtol=1e-12, atol=1e-12)
