"""The compiled network step (thesis §6.2.2 and Appendix A).

``network_step`` runs one step of one network: the program's slots in order, layer slots
applying the node function, edge slots adding weighted outputs to action potentials. Tasks call
it from their own ``@njit`` episode loops so that a whole evaluation is one compiled call.
"""

from __future__ import annotations

import math

from numba import njit

from senmp.model.network import OP_FORWARD, OP_LAYER

LINEAR, THRESHOLD, TANH, LOGISTIC, PULSED = 0, 1, 2, 3, 4


@njit(cache=True)
def _add_blocks(w, blocks, first, last, v, y):
    for b in range(first, last):
        r0, r1, c0, c1 = blocks[b, 0], blocks[b, 1], blocks[b, 2], blocks[b, 3]
        for k in range(r0, r1):
            acc = 0.0
            for j in range(c0, c1):
                acc += w[k, j] * y[j]
            v[k] += acc


@njit(cache=True)
def _apply_function(func, start, stop, tau, v, y):
    if func == LINEAR:
        for k in range(start, stop):
            y[k] = v[k]
            v[k] *= tau[k]
    elif func == THRESHOLD:
        for k in range(start, stop):
            y[k] = 1.0 if v[k] > 0.0 else 0.0
            v[k] *= tau[k]
    elif func == TANH:
        for k in range(start, stop):
            y[k] = math.tanh(v[k])
            v[k] *= tau[k]
    elif func == LOGISTIC:
        for k in range(start, stop):
            y[k] = 1.0 / (1.0 + math.exp(-v[k]))
            v[k] *= tau[k]
    else:  # PULSED: leaky integrate-and-fire
        for k in range(start, stop):
            if v[k] > 0.0:
                y[k] = 1.0
                v[k] = 0.0
            else:
                y[k] = 0.0
                v[k] *= tau[k]


@njit(cache=True)
def _apply_layer(layers, li, n_sensory, n_bias, tau, v, y, inputs):
    start, stop, func, is_input = layers[li, 0], layers[li, 1], layers[li, 2], layers[li, 3]
    if is_input == 1:  # sensory neurons take their input; bias neurons output 1
        for k in range(start, n_sensory):
            v[k] += inputs[k]
        _apply_function(func, start, n_sensory, tau, v, y)
        for k in range(n_sensory, n_sensory + n_bias):
            y[k] = 1.0
        _apply_function(func, n_sensory + n_bias, stop, tau, v, y)
    else:
        _apply_function(func, start, stop, tau, v, y)


@njit(cache=True)
def network_step(program, wf, wr, tau, v, y, inputs):
    """One step of one network; ``v`` and ``y`` (float64 ``(n,)``) are updated in place.

    ``program`` is :attr:`NetworkSpec.program`, ``wf``/``wr`` the network's ``(n, n)`` forward
    and recurrent weights, ``tau`` its ``(n,)`` retention factors, ``inputs`` the sensory inputs.
    """
    ops, blocks, layers, n_sensory, n_bias = program
    for i in range(ops.shape[0]):
        op = ops[i, 0]
        if op == OP_LAYER:
            _apply_layer(layers, ops[i, 1], n_sensory, n_bias, tau, v, y, inputs)
        elif op == OP_FORWARD:
            _add_blocks(wf, blocks, ops[i, 1], ops[i, 2], v, y)
        else:
            _add_blocks(wr, blocks, ops[i, 1], ops[i, 2], v, y)
