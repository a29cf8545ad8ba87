"""Peer networks on the double pole task: same physics, same protocol, same counting.

A peer's networks are written as dense arrays and stepped by a small compiled kernel with the
signature of :attr:`senmp.model.NetworkSpec.step`, so that they run through exactly the episode
kernels and :func:`senmp.tasks.double_pole.task.evaluate_networks` that SENMP's networks use.

For a batch of N networks with m units (outputs first) and I sensory inputs:
``w`` ``(N, m, I + m)`` — row = receiving unit, columns the inputs then the units; ``bias_gain``
``(N, 2, m)`` — bias and the gain on the summed input; ``active`` ``(N, m)`` — 1 where the unit
is computed, 0 where it stays at 0 (a unit without incoming connections). A step computes every
active unit from the current inputs and the units' previous values (a synchronous update, as
neat-python's ``RecurrentNetwork``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numba import njit

from senmp.config.types import Config
from senmp.model.network import NetworkSpec
from senmp.search.senmp import evaluation_generator
from senmp.tasks.base import Evaluation
from senmp.tasks.double_pole import physics
from senmp.tasks.double_pole.task import Setup, episode_kernels, evaluate_networks


@njit(cache=True)
def _net_input(w, k, previous, inputs):
    """Σ w z of unit k over the inputs and the previous outputs."""
    n_in = inputs.shape[0]
    acc = 0.0
    for j in range(n_in):
        acc += w[k, j] * inputs[j]
    for j in range(previous.shape[0]):
        acc += w[k, n_in + j] * previous[j]
    return acc


@njit(cache=True)
def sigmoid_step(w, bias_gain, active, previous, y, inputs):
    """neat-python's ``sigmoid`` units: y = 1/(1 + exp(−clip(5 (b + g·Σ w z), ±60)))."""
    for k in range(y.shape[0]):  # previous[:] = y (senmp.model.codegen)
        previous[k] = y[k]
    for k in range(y.shape[0]):
        if active[k] != 0.0:
            z = 5.0 * (bias_gain[0, k] + bias_gain[1, k] * _net_input(w, k, previous, inputs))
            z = max(-60.0, min(60.0, z))
            y[k] = 1.0 / (1.0 + math.exp(-z))


@njit(cache=True)
def tanh_step(w, bias_gain, active, previous, y, inputs):
    """Fully recurrent tanh units: y = tanh(b + g·Σ w z)."""
    for k in range(y.shape[0]):  # previous[:] = y (senmp.model.codegen)
        previous[k] = y[k]
    for k in range(y.shape[0]):
        if active[k] != 0.0:
            y[k] = math.tanh(bias_gain[0, k] + bias_gain[1, k] * _net_input(w, k, previous,
                                                                             inputs))


@njit(cache=True)
def tanh_layered_step(w, bias_gain, active, previous, y, inputs):
    """Tanh units computed from the last to the first, each from the inputs and the units'
    values of this step: a unit reads the units after it as they are now. With the outputs first
    and only output ← hidden weights, a network with one hidden layer and no delay (a
    feed-forward net)."""
    for k in range(y.shape[0]):  # previous[:] = y (senmp.model.codegen)
        previous[k] = y[k]
    for k in range(y.shape[0] - 1, -1, -1):
        if active[k] != 0.0:
            y[k] = math.tanh(bias_gain[0, k] + bias_gain[1, k] * _net_input(w, k, y, inputs))


STEPS = {"sigmoid": (sigmoid_step, 0.5), "tanh": (tanh_step, 0.0),
         "tanh-layered": (tanh_layered_step, 0.0)}
"""Unit kind → (step kernel, output midpoint of the bang-bang force)."""


def budget_left(spent: int, budget: int, size: int) -> int:
    """How many of a generation of ``size`` networks may still be evaluated: a peer run never
    spends more than its evaluation budget (the last generation is cut at it)."""
    return max(0, min(size, budget - spent))


@dataclass
class DenseBatch:
    """N peer networks as dense arrays (see the module docstring)."""

    w: np.ndarray
    bias_gain: np.ndarray
    active: np.ndarray

    @property
    def units(self) -> int:
        return self.w.shape[1]


def pad_networks(nets: list[tuple[np.ndarray, np.ndarray, np.ndarray]], n_inputs: int
                 ) -> DenseBatch:
    """One batch from networks of different sizes, padded with inactive, unconnected units."""
    m = max(b.shape[1] for _, b, _ in nets)
    size = len(nets)
    w = np.zeros((size, m, n_inputs + m))
    bias_gain = np.zeros((size, 2, m))
    active = np.zeros((size, m))
    for i, (wi, bi, ai) in enumerate(nets):
        k = bi.shape[1]
        w[i, :k, :n_inputs] = wi[:, :n_inputs]
        w[i, :k, n_inputs : n_inputs + k] = wi[:, n_inputs:]
        bias_gain[i, :, :k] = bi
        active[i, :k] = ai
    return DenseBatch(w, bias_gain, active)


class PeerProblem:
    """The double pole system of an experiment file, for networks of a peer method.

    The protocol, track, start angles (drawn from the run seed and generation exactly as for
    SENMP) and the solution test are those of ``config``; outputs are read by one output unit
    (unit 0): +10 N when it is at least the midpoint of its range, else −10 N.
    """

    def __init__(self, config: Config, unit: str) -> None:
        spec = NetworkSpec.from_config(config.network)
        base = Setup.from_config(config, spec)
        self.step, midpoint = STEPS[unit]
        self.kernels = episode_kernels(self.step)
        # the papers' force law: no gain of SENMP's output mapping (forcegain)
        self.setup = replace(base, out0=0, n_out=1, midpoint=midpoint, reset=True,
                             force_gain=1.0)
        self.n_inputs = 6 if base.markov else 3
        self.seed = 0

    def draw(self, count: int, generation: int) -> np.ndarray | None:
        if self.setup.protocol != "thesis":
            return None
        return physics.draw_theta1(count, evaluation_generator(self.seed, generation))

    def evaluate(self, batch: DenseBatch, generation: int) -> Evaluation:
        size = batch.w.shape[0]
        draws = self.draw(size, generation)
        previous, y = np.zeros(batch.units), np.zeros(batch.units)
        return evaluate_networks(self.kernels, batch.w, batch.bias_gain, batch.active, draws,
                                 self.setup, previous, y)
