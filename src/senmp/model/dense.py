"""The bench peers' networks as dense arrays: a :class:`~senmp.model.batch.NetworkBatch` of
direct weight encodings (CMA-ES, CoSyNE) and of NEAT graphs padded to one size.

For a batch of N networks with m units (outputs first) and I sensory inputs:
``w`` ``(N, m, I + m)`` — row = receiving unit, columns the inputs then the units; ``bias_gain``
``(N, 2, m)`` — bias and the gain on the summed input; ``active`` ``(N, m)`` — 1 where the unit
is computed, 0 where it stays at 0 (a unit without incoming connections). A step computes every
active unit from the current inputs and the units' previous values (a synchronous update, as
neat-python's ``RecurrentNetwork``); the state's ``v`` holds the previous outputs. The kernels
have the signature of :attr:`senmp.model.NetworkSpec.step`, so that a task's episode kernels
compiled with one of them step these networks exactly as they step SENMP's. A task reads the
first ``outputs`` units, with the range of the units' function (tanh, or the logistic sigmoid),
by the papers' mapping (no output gain of SENMP's), from rest in every episode.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numba import njit

from senmp.model.batch import Readout, finite_rows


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


STEPS = {"sigmoid": (sigmoid_step, "logistic"), "tanh": (tanh_step, "tanh"),
         "tanh-layered": (tanh_layered_step, "tanh")}
"""Unit kind → (step kernel, the node function whose range its outputs have)."""
UNITS = tuple(STEPS)
"""The unit kinds of dense networks."""


@dataclass
class DenseBatch:
    """N dense networks of one unit kind (see the module docstring); the task reads units
    ``0 … outputs − 1``."""

    w: np.ndarray
    bias_gain: np.ndarray
    active: np.ndarray
    unit: str = "tanh"
    outputs: int = 1

    def __post_init__(self) -> None:
        if self.unit not in STEPS:
            raise ValueError(f"unit kind {self.unit!r} (known: {', '.join(STEPS)})")

    @property
    def step(self) -> Callable[..., None]:
        return STEPS[self.unit][0]  # type: ignore[no-any-return]

    @property
    def parameters(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.w, self.bias_gain, self.active

    @property
    def units(self) -> int:
        return int(self.w.shape[1])

    @property
    def n_inputs(self) -> int:
        return int(self.w.shape[2] - self.w.shape[1])

    @property
    def readout(self) -> Readout:
        return Readout(0, self.outputs, STEPS[self.unit][1], gain=1.0)

    @property
    def carried(self) -> None:
        return None

    def __len__(self) -> int:
        return int(self.w.shape[0])

    def finite(self) -> np.ndarray:
        return finite_rows(self.w, self.bias_gain, self.active)


def pad_networks(nets: list[tuple[np.ndarray, np.ndarray, np.ndarray]], n_inputs: int,
                 unit: str = "tanh", outputs: int = 1) -> DenseBatch:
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
    return DenseBatch(w, bias_gain, active, unit, outputs)


__all__ = ["STEPS", "UNITS", "DenseBatch", "pad_networks", "sigmoid_step", "tanh_layered_step",
           "tanh_step"]
