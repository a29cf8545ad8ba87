"""A batch of networks that a task can step: SENMP's networks, or another method's.

A task's compiled episode loops call one network's step, ``step(a, b, c, v, y, inputs)``:
three per-network parameter arrays (SENMP: the forward and recurrent weights and τ), the
neuron state ``v``/``y`` ``(units,)`` changed in place, and the sensory inputs. A
:class:`NetworkBatch` is N such networks: the step (a network program, whose step is
generated, or a module-level ``@njit`` function; :data:`senmp.model.codegen.Step`), the three
arrays with networks on axis 0, how the task reads the outputs (:class:`Readout`), whether the
state is reset before each episode, and which networks are finite. :class:`GenomeBatch` is
SENMP's (genomes ``(N, n, 6)`` through the lateral weights, eq. 6.1–6.2, and τ);
:class:`senmp.model.dense.DenseBatch` the direct encodings and graphs of the bench's peers.
Tasks that step foreign networks take any of them (``Task.evaluate_networks``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from senmp.model.codegen import Step
from senmp.model.genome import TAU
from senmp.model.network import NetworkSpec
from senmp.model.weights import lateral_weights

OUTPUT_RANGES = {"tanh": (-1.0, 1.0), "linear": (-1.0, 1.0), "logistic": (0.0, 1.0),
                 "threshold": (0.0, 1.0), "pulsed": (0.0, 1.0)}
"""The range of each node function, the part of it that a task maps onto its actions."""


def finite_rows(*arrays: np.ndarray) -> np.ndarray:
    """Per network, whether every entry of ``arrays`` (networks on axis 0) is finite."""
    ok = np.ones(len(arrays[0]), dtype=bool)
    for a in arrays:
        ok &= np.isfinite(np.asarray(a).reshape(len(a), -1)).all(axis=1)
    return ok


@dataclass(frozen=True)
class Readout:
    """How a task reads a network's outputs: units ``start … start + count − 1``, whose node
    ``function`` gives their range (:data:`OUTPUT_RANGES`; its midpoint is the bang-bang
    threshold and the zero of a continuous drive), and ``gain`` on the outputs' drive where a
    task scales it (``None``: the system's own scaling, the double pole's ``forcegain``; the
    papers' force law is gain 1)."""

    start: int
    count: int
    function: str
    gain: float | None = None

    def __post_init__(self) -> None:
        if self.function not in OUTPUT_RANGES:
            raise ValueError(f"output function {self.function!r} (known: "
                             f"{', '.join(OUTPUT_RANGES)})")

    @property
    def range(self) -> tuple[float, float]:
        return OUTPUT_RANGES[self.function]

    @property
    def midpoint(self) -> float:
        low, high = OUTPUT_RANGES[self.function]
        return (low + high) / 2.0


@runtime_checkable
class NetworkBatch(Protocol):
    """N networks a task can step (see the module docstring).

    ``parameters`` are C-contiguous float64 arrays, networks on axis 0; ``step`` takes
    ``(parameters[0][i], parameters[1][i], parameters[2][i], v, y, inputs)`` with ``v``/``y``
    ``(units,)`` and ``inputs`` ``(n_inputs,)``. ``carried`` is the neuron state ``(v, y)``
    that runs on from network to network and call to call (SENMP with
    ``resetactionpotential='false'``), or ``None``: every episode starts at rest.
    """

    @property
    def step(self) -> Step: ...

    @property
    def parameters(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...

    @property
    def units(self) -> int: ...

    @property
    def n_inputs(self) -> int: ...

    @property
    def readout(self) -> Readout: ...

    @property
    def carried(self) -> tuple[np.ndarray, np.ndarray] | None: ...

    def __len__(self) -> int: ...

    def finite(self) -> np.ndarray:
        """``(N,)`` bool: the networks whose parameters (and genes) are all finite."""
        ...


@dataclass
class GenomeBatch:
    """SENMP's networks: genomes ``(N, n, 6)`` as weights (eq. 6.1–6.2) and τ, stepped by the
    step generated for ``spec``; outputs read from the output layer with its function."""

    spec: NetworkSpec
    population: np.ndarray
    parameters: tuple[np.ndarray, np.ndarray, np.ndarray]
    readout: Readout
    carried: tuple[np.ndarray, np.ndarray] | None = None

    @classmethod
    def of(cls, spec: NetworkSpec, population: np.ndarray, *, recurrent: bool = True,
           carried: tuple[np.ndarray, np.ndarray] | None = None,
           gain: float | None = None) -> GenomeBatch:
        """The networks of ``population``; ``recurrent=False`` zeroes the recurrent weights
        (a task's variant without them)."""
        wf, wr = lateral_weights(spec, population)
        if not recurrent:
            wr = np.zeros_like(wr)
        tau = np.ascontiguousarray(population[..., TAU])
        out = spec.output_slice
        readout = Readout(out.start, out.stop - out.start, spec.config.layers[-1].function,
                          gain)
        return cls(spec, population, (wf, wr, tau), readout, carried)

    @property
    def step(self) -> Step:
        return self.spec.program

    @property
    def units(self) -> int:
        return self.spec.n

    @property
    def n_inputs(self) -> int:
        return self.spec.n_sensory

    def __len__(self) -> int:
        return len(self.population)

    def finite(self) -> np.ndarray:
        return finite_rows(*self.parameters) & finite_rows(self.population)


__all__ = ["OUTPUT_RANGES", "GenomeBatch", "NetworkBatch", "Readout", "finite_rows"]
