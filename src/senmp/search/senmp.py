"""Ask/tell interface of the neuron migration process, with exactly serialisable state."""

from __future__ import annotations

import json
import math
from dataclasses import asdict
from typing import TYPE_CHECKING, Any

import numpy as np

from senmp.model.genome import diameters
from senmp.model.genome import initial_population as _initial_population
from senmp.search.base import Search, checked_fitness, network_size
from senmp.search.operators import RECOMBINATIONS, MutationParams, next_generation

if TYPE_CHECKING:
    from senmp.config.types import Config

SEARCH_STREAM = 0
EVALUATION_STREAM = 1


def search_generator(seed: int | None) -> np.random.Generator:
    """The search's generator for a run seed (independent of the evaluation streams)."""
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed,
                                                                      spawn_key=(SEARCH_STREAM,))))


def evaluation_generator(seed: int, generation: int) -> np.random.Generator:
    """The generator of generation ``generation``'s evaluation draws (start states etc.)."""
    ss = np.random.SeedSequence(seed, spawn_key=(EVALUATION_STREAM, generation))
    return np.random.Generator(np.random.PCG64(ss))


def mutation_params(config: Config) -> MutationParams:
    """The mutation switches of ``config``'s ``<senmp>`` and system (every system configuration
    declares ``enabletau`` and ``enablefeedback``: ``senmp.config.systems``)."""
    s = config.senmp
    return MutationParams(
        lambda_=s.lambda_, normalize_phase=s.normalizephase,
        normalize_feedback=s.normalizefeedback, normalize_tau=s.normalizetau,
        lock_sigma=s.locksigma, enable_tau=bool(config.system.enabletau),
        enable_feedback=bool(config.system.enablefeedback),
        normalization_radius=s.normalizationradius, selection=s.selection, beta=s.beta,
        elite=s.elite, crossover=s.crossover, restart=s.restart, restart_diameter=s.restartdiameter,
        offset_radius=s.offsetradius,
        offset_sigma=s.offsetsigma, lambda_diameter=s.lambdadiameter,
    )


class Senmp(Search):
    """The SENMP search: ``ask()`` the ensemble to evaluate, ``tell(fitness)`` to migrate it.

    One class for both recombinations, ``method='factoredsampling'`` and ``method='ea'``.
    ``generation`` counts the generations told so far (0 before the first ``tell``), and
    ``evaluations`` the networks evaluated.
    """

    def __init__(self, population: np.ndarray, rng: np.random.Generator,
                 params: MutationParams, method: str = "factoredsampling") -> None:
        if method not in RECOMBINATIONS:
            raise ValueError(f"unknown method {method!r} (known: {', '.join(RECOMBINATIONS)})")
        self.population = np.ascontiguousarray(population, dtype=np.float64)
        if self.population.ndim != 3 or self.population.shape[2] != 6:
            raise ValueError(f"an ensemble is (N, n, 6), got shape {self.population.shape}")
        self.rng = rng
        self.params = params
        self.method = method
        self.generation = 0
        self.evaluations = 0
        #: with ``restart``: the best fitness since the last (re)start, the generations told
        #: since it last rose, and the restarts so far
        self.best = -math.inf
        self.stalled = 0
        self.restarts = 0

    @classmethod
    def from_config(cls, config: Config, n_neurons: int | None = None,
                    seed: int | None = None,
                    initial_population: np.ndarray | None = None) -> Senmp:
        """A fresh search for ``config`` (an initial ensemble drawn from the seed, unless one
        is given).

        ``n_neurons`` defaults to the size of the configured network (and must equal it when
        given); ``seed`` None draws fresh entropy.
        """
        n_neurons = network_size(config, n_neurons)
        rng = search_generator(seed)
        params = mutation_params(config)
        s = config.senmp
        if initial_population is not None:
            return cls(initial_population, rng, params, s.method)
        pop = _initial_population(
            s.configs, n_neurons, rng, lambda_=s.lambda_, offset_radius=s.offsetradius,
            offset_sigma=s.offsetsigma, enable_tau=params.enable_tau,
            enable_feedback=params.enable_feedback,
        )
        return cls(pop, rng, params, s.method)

    @property
    def population_size(self) -> int:
        return int(self.population.shape[0])

    def ask(self) -> np.ndarray:
        """The ensemble to evaluate next, ``(N, n, 6)`` (a copy)."""
        return self.population.copy()

    def tell(self, fitness: np.ndarray) -> None:
        """Resample the ensemble in proportion to ``fitness`` (or as ``selection`` shapes it)
        and mutate it, the elite excepted."""
        fitness = checked_fitness(fitness, self.population_size)
        self.generation += 1
        self.evaluations += fitness.size
        if self.params.restart:
            top = float(fitness.max())
            if top > self.best:
                self.best, self.stalled = top, 0
            else:
                self.stalled += 1
            if self.stalled >= self.params.restart:  # stalled: start again from a fresh draw
                self._restart()
                return
        if self.params.restart_diameter and (
                float(diameters(self.population).mean()) >= self.params.restart_diameter):
            self._restart()  # the cloud too hot: start again from a fresh draw
            return
        population = next_generation(self.population, fitness, self.rng, self.params,
                                     self.method)
        if not np.all(np.isfinite(population)):  # a NaN gene would be evaluated as a network
            raise FloatingPointError(f"generation {self.generation}: the ensemble's genes are "
                                     "no longer finite (a position or step overflowed)")
        self.population = population

    def _restart(self) -> None:
        self.population = self._fresh()
        self.best, self.stalled = -math.inf, 0
        self.restarts += 1

    def _fresh(self) -> np.ndarray:
        p = self.params
        size, n = self.population.shape[:2]
        return _initial_population(size, n, self.rng, lambda_=p.lambda_,
                                   offset_radius=p.offset_radius, offset_sigma=p.offset_sigma,
                                   enable_tau=p.enable_tau, enable_feedback=p.enable_feedback)

    def state_dict(self) -> dict[str, Any]:
        """Everything needed to continue exactly: arrays and a JSON-able header."""
        return {
            "population": self.population.copy(),
            "header": json.dumps({
                "rng": self.rng.bit_generator.state,
                "generation": self.generation,
                "evaluations": self.evaluations,
                "method": self.method,
                "params": asdict(self.params),
                **({"restart": [self.best if math.isfinite(self.best) else None,
                                self.stalled, self.restarts]}
                   if self.params.restart or self.params.restart_diameter else {}),
            }),
        }

    @classmethod
    def from_state_dict(cls, state: dict[str, Any]) -> Senmp:
        """The search of :meth:`state_dict` (also reads checkpoints of earlier versions)."""
        header = json.loads(str(state["header"]))
        rng = np.random.Generator(np.random.PCG64())
        rng.bit_generator.state = header["rng"]
        search = cls(np.asarray(state["population"]), rng, MutationParams(**header["params"]),
                     header["method"])
        search.generation = int(header["generation"])
        search.evaluations = int(header["evaluations"])
        if "restart" in header:
            best, stalled, restarts = header["restart"]
            search.best = -math.inf if best is None else float(best)
            search.stalled, search.restarts = int(stalled), int(restarts)
        return search
