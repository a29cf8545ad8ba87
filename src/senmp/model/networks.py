"""An ensemble of networks ready to step, for fitness functions written in Python.

:class:`Networks` turns an ensemble of genomes ``(N, n, 6)`` into what a controller needs: the
weight matrices (eq. 6.1–6.2), the time constants τ, a neuron state per network and
``step(inputs) -> outputs`` for the whole ensemble, or ``networks[i].step(x)`` for one network.
The step is the compiled kernel every task of senmp runs, so a network stepped here behaves
exactly as in the thesis's systems. This interface is stable: a fitness function passed as
``Run(config, fitness=f)`` receives one of these.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator

import numpy as np
from numba import njit

from senmp.model.genome import TAU
from senmp.model.network import NetworkSpec
from senmp.model.weights import lateral_weights


@njit
def _step_all(step, wf, wr, tau, v, y, inputs):  # pragma: no cover - compiled
    for i in range(tau.shape[0]):
        step(wf[i], wr[i], tau[i], v[i], y[i], inputs[i])


class Network:
    """One network of a :class:`Networks` ensemble; its state is the ensemble's row ``index``."""

    def __init__(self, ensemble: Networks, index: int) -> None:
        self.ensemble, self.index = ensemble, index

    @property
    def weights(self) -> tuple[np.ndarray, np.ndarray]:
        """``(forward, recurrent)`` weight matrices ``(n, n)``: row receives, column sends."""
        return self.ensemble.forward[self.index], self.ensemble.recurrent[self.index]

    @property
    def tau(self) -> np.ndarray:
        return self.ensemble.tau[self.index]

    def reset(self) -> None:
        """Action potentials and outputs of this network to 0."""
        self.ensemble.potentials[self.index] = 0.0
        self.ensemble.activations[self.index] = 0.0

    def step(self, inputs: np.ndarray) -> np.ndarray:
        """One step with sensory ``inputs`` ``(n_inputs,)``; the outputs ``(n_outputs,)``."""
        e, i = self.ensemble, self.index
        x = e.checked_inputs(inputs, single=True)
        e.kernel(e.forward[i], e.recurrent[i], e.tau[i], e.potentials[i], e.activations[i], x)
        return e.activations[i, e.spec.output_slice].copy()


class Networks:
    """``N`` networks of one :class:`NetworkSpec`, each with its own neuron state.

    - ``len(networks)``: N; ``networks[i]``: one :class:`Network` (same ``reset``/``step``);
    - ``weights``: ``(forward, recurrent)``, each ``(N, n, n)``; ``tau``: ``(N, n)``;
    - ``spec``: the network structure; ``kernel``: the compiled one-network step
      ``kernel(wf, wr, tau, v, y, inputs)`` for users writing their own ``@njit`` loops;
    - ``potentials`` / ``activations``: the state ``(N, n)`` (action potentials, outputs);
    - ``reset()``; ``step(inputs)``: ``(N, n_inputs)`` (or ``(n_inputs,)`` for every network)
      to outputs ``(N, n_outputs)``.

    The state starts at rest (all zero); nothing resets it between steps except ``reset()``.
    """

    def __init__(self, spec: NetworkSpec, population: np.ndarray) -> None:
        pop = np.ascontiguousarray(population, dtype=np.float64)
        if pop.ndim != 3 or pop.shape[1:] != (spec.n, 6):
            raise ValueError(f"an ensemble of this network has shape (N, {spec.n}, 6), got "
                             f"{pop.shape}")
        self.spec = spec
        self.population = pop
        self.forward, self.recurrent = lateral_weights(spec, pop)
        self.tau = np.ascontiguousarray(pop[..., TAU])
        self.potentials = np.zeros((len(pop), spec.n))
        self.activations = np.zeros((len(pop), spec.n))

    def __len__(self) -> int:
        return len(self.population)

    def __getitem__(self, index: int) -> Network:
        if not -len(self) <= index < len(self):
            raise IndexError(f"network {index} of an ensemble of {len(self)}")
        return Network(self, index % len(self))

    def __iter__(self) -> Iterator[Network]:
        return (Network(self, i) for i in range(len(self)))

    @property
    def weights(self) -> tuple[np.ndarray, np.ndarray]:
        """``(forward, recurrent)``, each ``(N, n, n)``: row receives, column sends."""
        return self.forward, self.recurrent

    @property
    def kernel(self) -> Callable[..., None]:
        """The compiled step of one network (``NetworkSpec.step``)."""
        return self.spec.step

    @property
    def n_inputs(self) -> int:
        return self.spec.n_sensory

    @property
    def n_outputs(self) -> int:
        return self.spec.n_outputs

    def reset(self) -> None:
        """Action potentials and outputs of every network to 0."""
        self.potentials[:] = 0.0
        self.activations[:] = 0.0

    def checked_inputs(self, inputs: np.ndarray, single: bool = False) -> np.ndarray:
        """``inputs`` as contiguous float64 of the right shape, else ``ValueError``."""
        x = np.asarray(inputs, dtype=np.float64)
        if not single and x.shape == (self.n_inputs,):
            x = np.broadcast_to(x, (len(self), self.n_inputs))
        want = (self.n_inputs,) if single else (len(self), self.n_inputs)
        if x.shape != want:
            raise ValueError(f"inputs of shape {want} expected, got {x.shape}")
        return np.ascontiguousarray(x)

    def step(self, inputs: np.ndarray) -> np.ndarray:
        """One step of every network; the outputs ``(N, n_outputs)`` (a copy)."""
        x = self.checked_inputs(inputs)
        _step_all(self.kernel, self.forward, self.recurrent, self.tau, self.potentials,
                  self.activations, x)
        return self.activations[:, self.spec.output_slice].copy()
