"""What every task (system) provides to the run loop.

A task turns an ensemble ``(N, n, 6)`` into fitness. It never imports the search: the run loop
connects the two. Each system is registered once, as a ``SystemSpec`` in
:mod:`senmp.config.systems`, which names its task. All randomness a task needs arrives through
:meth:`Task.draw`, from a generator that the run derives from the seed and the generation, so
that evaluation is the same in one process or many.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from senmp.config.types import Config
from senmp.model.network import NetworkSpec


@dataclass
class Evaluation:
    """Per-network results of evaluating an ensemble."""

    fitness: np.ndarray
    solved: np.ndarray
    extras: dict[str, np.ndarray] = field(default_factory=dict)

    def sanitised(self) -> Evaluation:
        """This evaluation with every non-finite result counted as a failure.

        A network is *non-finite* when its task flagged it (``extras["nonfinite"]``: a NaN or
        infinity in its genes, weights, state or outputs) or its fitness is not finite. Such a
        network gets fitness 0, the minimum (fitness is >= 0), and is never solved; the flags
        are ``extras["nonfinite"]``. The one place where NaN/inf is turned into failure, for
        every task and every caller (the run loop, :func:`senmp.evaluate`).
        """
        fitness = np.asarray(self.fitness, dtype=np.float64)
        flagged = ~np.isfinite(fitness)
        if "nonfinite" in self.extras:
            flagged |= np.asarray(self.extras["nonfinite"], dtype=bool)
        return Evaluation(
            fitness=np.where(flagged, 0.0, fitness),
            solved=np.asarray(self.solved, dtype=bool) & ~flagged,
            extras={**self.extras, "nonfinite": flagged},
        )

    @classmethod
    def concat(cls, parts: list[Evaluation]) -> Evaluation:
        """Join the evaluations of consecutive chunks of one ensemble."""
        keys = parts[0].extras.keys()
        return cls(
            fitness=np.concatenate([p.fitness for p in parts]),
            solved=np.concatenate([p.solved for p in parts]),
            extras={k: np.concatenate([p.extras[k] for p in parts]) for k in keys},
        )


def finite_networks(*arrays: np.ndarray) -> np.ndarray:
    """Per network, whether every entry of ``arrays`` (each with networks on axis 0: genes,
    weight matrices, time constants) is finite, ``(N,)`` bool."""
    ok = np.ones(len(arrays[0]), dtype=bool)
    for a in arrays:
        ok &= np.isfinite(np.asarray(a).reshape(len(a), -1)).all(axis=1)
    return ok


class Task:
    """Base of the systems. Subclasses implement :meth:`evaluate`; the rest has defaults."""

    #: end the run at the first solution (the system's ``stopifoptimal``)
    stop_if_optimal: bool = True
    #: networks can be evaluated independently (in any process), given their draws
    parallel_safe: bool = True
    #: evaluation is costly enough that all cores are used unless told otherwise
    parallel_worthwhile: bool = False
    #: keys of ``Evaluation.extras`` the run records every generation (``RunRecord.log(key)``);
    #: the node logs ``node_outputs``/``action_potentials`` are recorded whenever present
    recorded_extras: tuple[str, ...] = ()

    def __init__(self, config: Config, spec: NetworkSpec) -> None:
        self.config = config
        self.spec = spec

    def prepare(self) -> None:
        """Load (or, once per machine, compile) the kernels before the first evaluation; the
        run calls it after its directory exists and before it starts evaluation processes, so
        that an interrupted compile leaves a resumable directory and forked workers inherit the
        kernels. Evaluating without it works too: the kernels then load on first use."""

    def draw(self, count: int, rng: np.random.Generator) -> np.ndarray | None:
        """Per-network random data for one generation (e.g. start states), or ``None``."""
        return None

    def evaluate(self, population: np.ndarray, draws: np.ndarray | None) -> Evaluation:
        raise NotImplementedError

    def solution_index(self, evaluation: Evaluation) -> int | None:
        """The network at which the run counts as solved in this generation, or ``None``.

        The run then costs ``(g − 1)·N + index + 1`` evaluations (docs/decisions.md).
        """
        hits = np.flatnonzero(evaluation.solved)
        return int(hits[0]) if hits.size else None

    def milestones(self, evaluation: Evaluation) -> dict[str, bool]:
        """Named events whose first generation the run records (e.g. a first perfect network)."""
        return {}

    def metrics(self, evaluation: Evaluation) -> dict[str, float]:
        """Extra per-generation figures written to ``generations.csv``."""
        return {}

    def state_dict(self) -> dict[str, Any]:
        """State carried between evaluations (robot pose, neuron state), for checkpoints."""
        return {}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if state:
            raise ValueError(f"{type(self).__name__} carries no state")


TaskFactory = Callable[[Config, NetworkSpec], Task]


def make_task(config: Config, spec: NetworkSpec | None = None) -> Task:
    """The task of ``config``'s system element, as its :class:`~senmp.config.systems.SystemSpec`
    makes it."""
    from senmp.config.systems import spec_of

    return spec_of(config).make_task(config, spec or NetworkSpec.from_config(config.network))
