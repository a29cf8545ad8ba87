"""CoSyNE, Cooperative Synapse Neuroevolution (Gomez, Schmidhuber & Miikkulainen, JMLR 9, 2008).

No maintained implementation installs here without PyTorch (EvoTorch's needs it), so this is
one written after the paper's Algorithm 1. The network's n weights each have a subpopulation
of m values; row j of the m × n matrix P is the j-th network. Per generation:

1. evaluate the m networks (rows);
2. recombine: the top quarter of the rows by fitness (l = m/4 parents) make l offspring by
   one-point crossover of two parents drawn from them, every offspring weight mutated with
   probability ``mutation_rate`` by adding Cauchy noise of scale ``mutation_scale``;
3. per subpopulation (column) i: sort by the fitness of the network each weight last took part
   in, replace the l worst with the offspring's weights, then permute: every surviving weight is
   marked with probability 1 − ((f − f_min)/(f_max − f_min))^(1/n), f_min and f_max over the
   surviving networks (the paper's probabilistic marking: the best network is never broken
   up), and the marked weights of the column are shuffled among themselves.

Taken from the paper: the weight-wise subpopulations, the top-quarter recombination with
crossover and mutation replacing the worst quarter, the permutation of each subpopulation with
the fitness-dependent marking probability, Cauchy mutation noise. Choices of ours (the paper
leaves them to its code or gives them per experiment): m = 40, one-point crossover, mutation
rate 0.3 and Cauchy scale 0.3, initial weights N(0, 1), the offspring kept out of the permutation
of the generation that makes them, and the network — the CMA-ES peer's fully recurrent tanh
network (:mod:`senmp.bench.cma_peer`: 2 hidden + 1 output with velocities, 3 + 1 without).
All draws come from a generator seeded by the run seed.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from senmp.bench.cma_peer import batch_from_vectors, weight_count
from senmp.bench.peers import SeededTask, budget_left, solved_at
from senmp.config.types import Config
from senmp.tasks.base import make_task

SUBPOPULATION = 40
MUTATION_RATE = 0.3
MUTATION_SCALE = 0.3


def permutation_marks(fitness: np.ndarray, n_weights: int, rng: np.random.Generator
                      ) -> np.ndarray:
    """Which networks' weights a subpopulation permutes, ``(m,)`` bool: each with probability
    1 − ((f − f_min)/(f_max − f_min))^(1/n); all when every fitness is equal."""
    f = np.asarray(fitness, dtype=np.float64)
    spread = f.max() - f.min()
    if not spread > 0.0:
        return np.ones(f.size, dtype=bool)
    prob = 1.0 - ((f - f.min()) / spread) ** (1.0 / n_weights)
    return rng.random(f.size) < prob


def offspring(parents: np.ndarray, count: int, rng: np.random.Generator,
              rate: float = MUTATION_RATE, scale: float = MUTATION_SCALE) -> np.ndarray:
    """``count`` children of the rows of ``parents``: one-point crossover of two parents drawn
    at random, then Cauchy noise on each weight with probability ``rate``."""
    n = parents.shape[1]
    kids = np.empty((count, n))
    for c in range(count):
        a, b = rng.integers(parents.shape[0], size=2)
        cut = int(rng.integers(1, n)) if n > 1 else 1
        kids[c, :cut] = parents[a, :cut]
        kids[c, cut:] = parents[b, cut:]
    mutate = rng.random(kids.shape) < rate
    return kids + mutate * scale * rng.standard_cauchy(kids.shape)


def cosyne_generation(P: np.ndarray, fitness: np.ndarray, rng: np.random.Generator
                      ) -> np.ndarray:
    """The next matrix P after the rows' ``fitness`` (Algorithm 1, steps 2–3)."""
    m, n = P.shape
    quarter = max(1, m // 4)
    order = np.argsort(-fitness, kind="stable")
    kids = offspring(P[order[:quarter]], quarter, rng)
    # rows sorted best first: a column sorted by its weights' networks is the same order
    survivors = P[order[: m - quarter]].copy()
    f_surv = fitness[order[: m - quarter]]
    for i in range(n):
        marked = np.flatnonzero(permutation_marks(f_surv, n, rng))
        survivors[marked, i] = survivors[rng.permutation(marked), i]
    return np.concatenate([survivors, kids])


# -- the authors' code (Gomez's CoSyNE 1.1 defaults) -------------------------------------------

CODE_MUTATION_RATE = 0.8
CODE_MUTATION_SCALE = 0.3
CODE_WEIGHT_RANGE = 10.0
CODE_STAGNATION = 20
CODE_BURST_SCALE = 0.05


class CodeCoSyNE:
    """CoSyNE as the authors' CoSyNE 1.1 code runs it by default, which differs from the
    paper's Algorithm 1 (our :func:`cosyne_generation`):

    - weights start uniform in ±10 (``wtrange``);
    - every column (one weight's subpopulation) is sorted by its own weights' fitness and cut
      to m; the top quarter's l = m/4 "rows" (the j-th best weight of every column) breed
      without crossover (``crossover_type = 3``): parent j and a mate drawn among the rows
      above it (j = 0: among all l) are copied, 2l children appended (2l more networks are
      evaluated per generation: m + 2l after the first);
    - every weight but the top l of each column, children included, gets Cauchy noise of
      scale 0.3 with probability 0.8;
    - before each evaluation every column's weights with a fitness (all but the new children)
      are permuted among themselves — probability 1, not the paper's fitness-dependent marking
      (``proportional = false``);
    - after 20 generations without a better best of the phase, burst mutation: every weight
      becomes the best network's + Cauchy noise of scale 0.05, and the next recombination is
      skipped.
    """

    def __init__(self, n: int, m: int, rng: np.random.Generator) -> None:
        self.m, self.rng = m, rng
        self.W = rng.uniform(-CODE_WEIGHT_RANGE, CODE_WEIGHT_RANGE, (m, n))
        self.fit = np.zeros((m, n))  # the fitness each weight last had (0: new)
        self.best_w, self.best_f = self.W[0].copy(), -np.inf
        self.phase_best, self.prev_best = -np.inf, 0.0
        self.queue: list[float] = []
        self.recombine_next = True

    def networks(self) -> np.ndarray:
        """Permute every column's weights that have a fitness; the rows are the networks."""
        for i in range(self.W.shape[1]):
            old = np.flatnonzero(self.fit[:, i] != 0.0)
            perm = self.rng.permutation(old)
            self.W[old, i] = self.W[perm, i]
            self.fit[old, i] = self.fit[perm, i]
        return self.W

    def tell(self, fitness: np.ndarray) -> None:
        f = np.asarray(fitness, dtype=np.float64)
        rows = f.size
        self.W, self.fit = self.W[:rows], np.repeat(f[:, None], self.W.shape[1], axis=1)
        top = int(np.argmax(f))
        if f[top] > self.phase_best:
            self.phase_best = float(f[top])
        if f[top] > self.best_f:
            self.best_f, self.best_w = float(f[top]), self.W[top].copy()
        self.queue.insert(0, self.phase_best)
        if len(self.queue) >= CODE_STAGNATION and self.phase_best <= self.queue[
                CODE_STAGNATION - 1]:
            self.queue = []
            self.prev_best = max(self.prev_best, self.phase_best)
            self.W = self.best_w[None, :] + CODE_BURST_SCALE * self.rng.standard_cauchy(
                (self.m, self.W.shape[1]))
            self.fit = np.zeros_like(self.W)
            self.phase_best = -np.inf
            self.recombine_next = False
            return
        if not self.recombine_next:
            self.recombine_next = True
            return
        self._recombine()

    def _recombine(self) -> None:
        m, n = self.m, self.W.shape[1]
        order = np.argsort(-self.fit, axis=0, kind="stable")[:m]  # each column best first
        cols = np.arange(n)[None, :]
        W, fit = self.W[order, cols], self.fit[order, cols]
        breed = max(1, m // 4)
        kids = []
        for j in range(breed):
            mate = int(self.rng.integers(breed)) if j == 0 else int(self.rng.integers(j))
            kids += [W[j].copy(), W[mate].copy()]
        W = np.concatenate([W, np.array(kids)])
        fit = np.concatenate([fit, np.zeros((len(kids), n))])
        mutate = self.rng.random(W.shape) < CODE_MUTATION_RATE
        mutate[:breed] = False
        W = W + mutate * CODE_MUTATION_SCALE * self.rng.standard_cauchy(W.shape)
        self.W, self.fit = W, fit


def run_cosyne(config: Config, seed: int, *, max_evaluations: int, hidden: int = 2,
               subpopulation: int = SUBPOPULATION, variant: str = "paper",
               problem: SeededTask | None = None) -> dict[str, Any]:
    """One seeded CoSyNE run on ``config``'s system, at most ``max_evaluations`` networks:
    ``variant='paper'`` the paper's Algorithm 1, ``'code'`` the authors' code
    (:class:`CodeCoSyNE`); ``problem`` as for :func:`senmp.bench.cma_peer.run_cma`."""
    problem = problem if problem is not None else SeededTask(make_task(config), seed)
    n = weight_count(problem.n_inputs, hidden)
    rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed, spawn_key=(2,))))
    code = CodeCoSyNE(n, subpopulation, rng) if variant == "code" else None
    P = rng.standard_normal((subpopulation, n)) if code is None else code.W
    evaluations, generation, best = 0, 0, 0.0
    solved: int | None = None
    started = time.perf_counter()
    while solved is None and evaluations < max_evaluations:
        generation += 1
        if code is not None:
            P = code.networks()
        rows = P.shape[0]
        take = budget_left(evaluations, max_evaluations, rows)
        ev, index = problem.evaluate(batch_from_vectors(P[:take], problem.n_inputs, hidden),
                                     generation)
        best = max(best, float(ev.fitness.max()))
        solved = solved_at(evaluations, index)
        evaluations += take
        if take < rows:
            break
        if code is not None:
            code.tell(ev.fitness)
        else:
            P = cosyne_generation(P, ev.fitness, rng)
    return {
        "solved": solved is not None,
        "evaluations": solved if solved is not None else evaluations,
        "generations": generation,
        "wall_seconds": time.perf_counter() - started,
        "population_size": subpopulation,
        "best_fitness": best,
        "network": f"{hidden} hidden + 1 output, fully recurrent, {n} weights, m = {subpopulation}"
                   + (" (the authors' code)" if code is not None else ""),
    }
