"""CMA-ES (the ``cma`` package) on a fixed-topology recurrent network, after Igel (2003).

The network: ``hidden`` tanh units and one tanh output unit, fully recurrent (every unit sees
every unit's previous value, itself included), every unit fed by all sensory inputs and a bias;
the output unit's sign gives the bang-bang force. Its weights are the search vector:
``(hidden + 1) · (inputs + 1 + hidden + 1)`` of them, starting from 0 with step size
``sigma0`` and the package's default population size. Samples come from a generator seeded by
the run seed (the ``randn`` option), never from NumPy's global state. The strategy is
:class:`senmp.search.cmaes.Pycma`, the one ``method='cmaes'`` runs on SENMP's genome.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from senmp.bench.peers import SeededTask, budget_left, solved_at
from senmp.config.types import Config
from senmp.model.dense import DenseBatch
from senmp.tasks.base import make_task

try:
    import cma  # noqa: F401 - the extra's package, before the strategy that wraps it
except ImportError as exc:  # pragma: no cover - depends on the optional extra
    raise ModuleNotFoundError(
        "the CMA-ES peer needs the 'bench' extra: pip install 'senmp[bench]'",
        name="cma") from exc

from senmp.search.cmaes import Pycma  # noqa: E402 - after the extra's check

DEFAULT_HIDDEN = 2
DEFAULT_SIGMA0 = 1.0


def weight_count(n_inputs: int, hidden: int, outputs: int = 1) -> int:
    units = hidden + outputs
    return units * (n_inputs + 1 + units)


def batch_from_vectors(x: np.ndarray, n_inputs: int, hidden: int, outputs: int = 1,
                       unit: str = "tanh") -> DenseBatch:
    """Networks of the search vectors ``x`` ``(N, D)``: per unit (outputs first) its input
    weights, its bias, then its recurrent weights; ``unit`` the units' kind
    (:data:`senmp.model.dense.STEPS`)."""
    units = hidden + outputs
    size = x.shape[0]
    per_unit = x.reshape(size, units, n_inputs + 1 + units)
    w = np.empty((size, units, n_inputs + units))
    w[:, :, :n_inputs] = per_unit[:, :, :n_inputs]
    w[:, :, n_inputs:] = per_unit[:, :, n_inputs + 1 :]
    bias_gain = np.empty((size, 2, units))
    bias_gain[:, 0] = per_unit[:, :, n_inputs]
    bias_gain[:, 1] = 1.0
    return DenseBatch(np.ascontiguousarray(w), bias_gain, np.ones((size, units)), unit, outputs)


def linear_vectors(x: np.ndarray, n_inputs: int, outputs: int = 1) -> np.ndarray:
    """Search vectors of a linear network (per output: one weight per input, no bias, no
    recurrence) written as vectors of the fully recurrent layout with no hidden unit."""
    size = x.shape[0]
    full = np.zeros((size, outputs, n_inputs + 1 + outputs))
    full[:, :, :n_inputs] = x.reshape(size, outputs, n_inputs)
    return full.reshape(size, -1)


def feedforward_vectors(x: np.ndarray, n_inputs: int, hidden: int) -> np.ndarray:
    """Search vectors of a feed-forward net — ``hidden`` tanh units over the inputs, one tanh
    output over them, no bias (``hidden·n_inputs + hidden`` weights: per hidden unit its input
    weights, then the output's) — written in the fully recurrent layout (output unit first),
    to be stepped by the layered kernel (:func:`senmp.model.dense.tanh_layered_step`)."""
    size = x.shape[0]
    units = hidden + 1
    full = np.zeros((size, units, n_inputs + 1 + units))
    full[:, 1:, :n_inputs] = x[:, : hidden * n_inputs].reshape(size, hidden, n_inputs)
    full[:, 0, n_inputs + 2:] = x[:, hidden * n_inputs:]
    return full.reshape(size, -1)


def run_cma(config: Config, seed: int, *, max_evaluations: int, hidden: int = DEFAULT_HIDDEN,
            sigma0: float = DEFAULT_SIGMA0, popsize: int | None = None,
            problem: SeededTask | None = None, linear: bool = False,
            feedforward: int | None = None) -> dict[str, Any]:
    """One seeded CMA-ES run on ``config``'s task (``problem``: that task for this seed,
    :class:`senmp.bench.peers.SeededTask`, made here if not given); its summary.
    At most ``max_evaluations`` networks are evaluated: the generation that reaches the budget
    is evaluated only up to it, and the run ends there. ``linear``: tanh output units over the
    inputs alone, no bias, no recurrence (``hidden`` is then ignored). ``feedforward`` H: a
    feed-forward net of H hidden tanh units and one tanh output without biases
    (:func:`feedforward_vectors`; Igel 2003's double pole network as secondary sources give
    it: 6–6–1, 42 weights)."""
    if feedforward is not None and (linear or (problem is not None and problem.n_outputs != 1)):
        raise ValueError("a feed-forward CMA-ES network has one output unit and weights")
    unit = "tanh" if feedforward is None else "tanh-layered"
    problem = problem if problem is not None else SeededTask(make_task(config), seed)
    outputs = problem.n_outputs
    dim = problem.n_inputs * outputs if linear else weight_count(problem.n_inputs, hidden,
                                                                  outputs)
    if linear:
        hidden = 0
    if feedforward is not None:
        hidden = feedforward
        dim = feedforward * problem.n_inputs + feedforward
    rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed, spawn_key=(0,))))
    es = Pycma(np.zeros(dim), sigma0, rng, popsize=popsize)
    evaluations, generation, best = 0, 0, 0.0
    solved: int | None = None
    started = time.perf_counter()
    while solved is None and evaluations < max_evaluations:
        generation += 1
        xs = es.ask()
        take = budget_left(evaluations, max_evaluations, len(xs))
        x = np.array(xs[:take])
        if linear:
            x = linear_vectors(x, problem.n_inputs, outputs)
        elif feedforward is not None:
            x = feedforward_vectors(x, problem.n_inputs, feedforward)
        ev, index = problem.evaluate(batch_from_vectors(x, problem.n_inputs, hidden, outputs,
                                                        unit), generation)
        best = max(best, float(ev.fitness.max()))
        solved = solved_at(evaluations, index)
        evaluations += take
        if take < len(xs):  # the budget ends within this generation: the run ends here
            break
        es.tell(xs, ev.fitness)
    wall = time.perf_counter() - started
    return {
        "solved": solved is not None,
        "evaluations": solved if solved is not None else evaluations,
        "generations": generation,
        "wall_seconds": wall,
        "population_size": es.popsize,
        "best_fitness": best,
        "network": (f"linear, {dim} weights, no bias" if linear else
                    f"{problem.n_inputs}-{hidden}-1 feed-forward, {dim} weights, no bias"
                    if feedforward is not None else
                    f"{hidden} hidden + {outputs} output, fully recurrent, {dim} weights"),
    }
