"""neat-python on the double pole task, configured after the NEAT paper.

Stanley & Miikkulainen (2002), double pole experiments: population 150 (with velocities) or
1,000 (without); compatibility c1 = c2 = 1.0, c3 = 0.4, δt = 3.0 (the paper's c3 = 3.0,
δt = 4.0 for the large population break neat-python's speciation, see ``PAPER``); 80 % weight
mutation, 10 % of it a fresh value; perturbations of NEAT's power 2.5 (uniform ±2.5, here a
Gaussian of the same spread); add-node 0.03, add-link 0.05 (0.3 for the large population);
stagnation after 15 generations; the champion of each species kept; the steepened sigmoid
1/(1 + e^(−4.9x)) — neat-python's 5x sigmoid with a fixed gain of 0.98; the start genome
connects every input to the single output, no hidden unit. neat-python differs from the
original in details (node biases instead of a bias input, no interspecies mating, every
offspring from crossover) — those are its own choices.

Networks are converted from neat-python's ``RecurrentNetwork`` (the same pruning and edges) to
dense arrays (:class:`senmp.model.dense.DenseBatch`) that the configuration's task evaluates
(:class:`senmp.bench.peers.SeededTask`). neat-python draws from Python's
``random`` module, which ``neat.Population(seed=…)`` seeds for each run.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from senmp.bench.peers import SeededTask, budget_left, solved_at
from senmp.config.types import Config
from senmp.model.dense import DenseBatch, pad_networks
from senmp.tasks.base import make_task

try:
    import neat
except ImportError as exc:  # pragma: no cover - depends on the optional extra
    raise ModuleNotFoundError(
        "the neat-python peer needs the 'bench' extra: pip install 'senmp[bench]'",
        name="neat") from exc

PAPER = {
    "dpv": {"pop_size": 150, "c3": 0.4, "threshold": 3.0, "conn_add": 0.05},
    "dpnv": {"pop_size": 1000, "c3": 0.4, "threshold": 3.0, "conn_add": 0.3},
}
"""The paper's settings per experiment. One deliberate difference: for the population of 1,000
the paper raises c3 to 3.0 and δt to 4.0; with neat-python's distance (which also counts node
bias differences) those split the population into more than 500 species within a few
generations, after which neat-python cannot give each species its two offspring and stops.
The small-population values c3 = 0.4, δt = 3.0 are used for both."""
WEIGHT_POWER = 1.44
"""Standard deviation of a weight perturbation: that of NEAT's uniform ±2.5 (``weight_mut_power``
of its double pole parameter files), 2.5/√3."""
GAIN = 0.98
"""neat-python's sigmoid is 1/(1 + e^(−5z)); a gain of 0.98 on the summed input gives NEAT's 4.9."""

_TEMPLATE = """
[NEAT]
fitness_criterion     = max
fitness_threshold     = 1e300
no_fitness_termination = True
pop_size              = {pop_size}
reset_on_extinction   = True

[DefaultGenome]
num_inputs            = {n_inputs}
num_hidden            = 0
num_outputs           = {n_outputs}
initial_connection    = full_direct
feed_forward          = False
compatibility_disjoint_coefficient = 1.0
compatibility_weight_coefficient   = {c3}
conn_add_prob         = {conn_add}
conn_delete_prob      = 0.0
node_add_prob         = 0.03
node_delete_prob      = 0.0
single_structural_mutation = False
activation_default    = sigmoid
activation_mutate_rate = 0.0
activation_options    = sigmoid
aggregation_default   = sum
aggregation_mutate_rate = 0.0
aggregation_options   = sum
bias_init_mean        = 0.0
bias_init_stdev       = 1.0
bias_max_value        = 30.0
bias_min_value        = -30.0
bias_mutate_power     = 0.5
bias_mutate_rate      = 0.7
bias_replace_rate     = 0.1
response_init_mean    = {gain}
response_init_stdev   = 0.0
response_max_value    = {gain}
response_min_value    = {gain}
response_mutate_power = 0.0
response_mutate_rate  = 0.0
response_replace_rate = 0.0
weight_init_mean      = 0.0
weight_init_stdev     = 1.0
weight_max_value      = 30
weight_min_value      = -30
weight_mutate_power   = {weight_power}
weight_mutate_rate    = 0.8
weight_replace_rate   = 0.1
enabled_default       = True
enabled_mutate_rate   = 0.01

[DefaultSpeciesSet]
compatibility_threshold = {threshold}

[DefaultStagnation]
species_fitness_func = max
max_stagnation       = 15
species_elitism      = 1

[TrimmedReproduction]
elitism            = 1
survival_threshold = 0.2
min_species_size   = 2
"""


class TrimmedReproduction(neat.DefaultReproduction):
    """neat-python's reproduction with its spawn-count adjustment completed.

    neat-python 2.0.0 trims an overshooting total by at most one genome per species and then
    raises when that is not enough (large populations with few species); this keeps trimming,
    largest species first, as its docstring describes, until the total is the population size.
    """

    def _adjust_spawn_exact(self, spawn_amounts, pop_size, min_species_size):  # type: ignore[no-untyped-def]
        amounts = list(spawn_amounts)
        while sum(amounts) > pop_size:
            big = max(range(len(amounts)), key=lambda i: amounts[i])
            if amounts[big] <= min_species_size:
                break
            amounts[big] -= 1
        return super()._adjust_spawn_exact(amounts, pop_size, min_species_size)


def neat_config(kind: str, n_inputs: int, pop_size: int | None = None, n_outputs: int = 1
                ) -> neat.Config:
    """The neat-python configuration for ``kind`` ('dpv' or 'dpnv' parameters)."""
    params = dict(PAPER[kind])
    if pop_size is not None:
        params["pop_size"] = pop_size
    text = _TEMPLATE.format(n_inputs=n_inputs, n_outputs=n_outputs, gain=GAIN,
                            weight_power=WEIGHT_POWER, **params)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "neat.cfg"
        path.write_text(text)
        return neat.Config(neat.DefaultGenome, TrimmedReproduction,
                           neat.DefaultSpeciesSet, neat.DefaultStagnation, str(path))


def dense_network(genome: Any, config: neat.Config
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(w, bias_gain, active)`` of one genome, output unit first (see senmp.model.dense)."""
    net = neat.nn.RecurrentNetwork.create(genome, config)
    inputs = list(config.genome_config.input_keys)
    units = list(config.genome_config.output_keys)
    for node, *_rest, links in net.node_evals:
        for key in [node] + [i for i, _ in links]:
            if key not in units and key not in inputs:
                units.append(key)
    col = {k: i for i, k in enumerate(inputs)}
    col.update({k: len(inputs) + i for i, k in enumerate(units)})
    m = len(units)
    w = np.zeros((m, len(inputs) + m))
    bias_gain = np.zeros((2, m))
    active = np.zeros(m)
    for node, _act, _agg, bias, response, links in net.node_evals:
        row = units.index(node)
        active[row] = 1.0
        bias_gain[:, row] = bias, response
        for i, weight in links:
            w[row, col[i]] += weight
    return w, bias_gain, active


def run_neat(config: Config, seed: int, kind: str, *, max_evaluations: int,
             pop_size: int | None = None, problem: SeededTask | None = None) -> dict[str, Any]:
    """One seeded neat-python run on ``config``'s system (or on ``problem``, see
    :func:`senmp.bench.cma_peer.run_cma`); the run's summary. At most ``max_evaluations``
    networks are evaluated: the generation that reaches the budget is evaluated only up to it,
    and the run ends there."""
    problem = problem if problem is not None else SeededTask(make_task(config), seed)
    outputs = problem.n_outputs
    ncfg = neat_config(kind, problem.n_inputs, pop_size, outputs)
    population = neat.Population(ncfg, seed=seed)
    state: dict[str, Any] = {"evaluations": 0, "generation": 0, "solved_at": None,
                             "best": 0.0, "max_units": 0}

    def fitness(genomes: list[tuple[int, Any]], cfg: neat.Config) -> None:
        state["generation"] += 1
        take = budget_left(state["evaluations"], max_evaluations, len(genomes))
        for _, g in genomes[take:]:
            g.fitness = 0.0  # past the budget: not evaluated, not counted; the run ends here
        genomes = genomes[:take]
        batch: DenseBatch = pad_networks([dense_network(g, cfg) for _, g in genomes],
                                         problem.n_inputs, "sigmoid", outputs)
        ev, index = problem.evaluate(batch, state["generation"])
        for (_, g), f in zip(genomes, ev.fitness, strict=True):
            g.fitness = float(f)
        state["best"] = max(state["best"], float(ev.fitness.max()))
        state["max_units"] = max(state["max_units"], batch.units)
        if state["solved_at"] is None:
            state["solved_at"] = solved_at(state["evaluations"], index)
        state["evaluations"] += len(genomes)

    started = time.perf_counter()
    while state["solved_at"] is None and state["evaluations"] < max_evaluations:
        population.run(fitness, 1)
    wall = time.perf_counter() - started
    solved = state["solved_at"] is not None
    return {
        "solved": solved,
        "evaluations": state["solved_at"] if solved else state["evaluations"],
        "generations": state["generation"],
        "wall_seconds": wall,
        "population_size": ncfg.pop_size,
        "best_fitness": state["best"],
        "network": f"up to {state['max_units']} units",
    }
