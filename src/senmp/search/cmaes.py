"""CMA-ES (pycma) on the SENMP genome: the same encoding, another optimiser.

Each CMA-ES candidate is one network's genome ``(n, 6)``, flattened over the genes that the
configuration lets evolve: x, y, θ always, φ unless ``enablefeedback`` is off, τ unless
``enabletau`` is off, 2σ² unless ``locksigma``. Decoding keeps the genome's constraints as the
SENMP mutation does: τ = |·|, 2σ² = |·| (at least the smallest positive float); disabled genes
are 0 and a locked 2σ² keeps its initial value. The population size is ``configs``.

Start: the mean is the first network of the initial ensemble (drawn by the SENMP initialisation
from the run's search stream, or given), the step size ``cmasigma`` times the SENMP mutation's
half-width per gene (λ for x, y, φ, τ, each divided by the initial diameter where
``normalize…`` divides the mutation; 2πλ/d for a normalised phase; λ/10 for 2σ²).

CMA-ES minimises: it is told −fitness. Its normal samples come from the run's search generator
(the ``randn`` option), never from NumPy's global state. The state is written down without
pickle as the fitness told so far plus the start; restoring replays ask/tell with that fitness,
which reproduces the strategy bit for bit under the same pycma version (recorded and checked)
and is verified against the recorded mean.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import cma  # type: ignore[import-untyped]
import numpy as np

from senmp.config.schema import attribute
from senmp.errors import RunError
from senmp.model.genome import FEEDBACK, PHASE, SIGMA, TAU, X, Y
from senmp.model.genome import initial_population as _initial_population
from senmp.search.base import Search, checked_fitness, network_size
from senmp.search.operators import MutationParams, normalising_diameter
from senmp.search.senmp import mutation_params
from senmp.search.streams import search_generator

if TYPE_CHECKING:
    from senmp.config.types import Config

_SMALLEST = float(np.finfo(np.float64).tiny)


def searched_genes(params: MutationParams) -> tuple[int, ...]:
    """The gene columns CMA-ES moves: disabled and locked genes are left out."""
    genes = [X, Y, PHASE]
    if params.enable_feedback:
        genes.append(FEEDBACK)
    if params.enable_tau:
        genes.append(TAU)
    if not params.lock_sigma:
        genes.append(SIGMA)
    return tuple(genes)


def gene_steps(params: MutationParams, genome: np.ndarray,
               genes: tuple[int, ...]) -> np.ndarray:
    """The SENMP mutation's half-width of each searched gene for ``genome`` ``(n, 6)``."""
    lam = params.lambda_
    d = float(normalising_diameter(genome[None], params)[0])
    step = {
        X: lam, Y: lam,
        PHASE: 2.0 * np.pi * lam / d if params.normalize_phase else lam,
        FEEDBACK: lam / d if params.normalize_feedback else lam,
        TAU: lam / d if params.normalize_tau else lam,
        SIGMA: lam / 10.0,
    }
    return np.array([step[g] for g in genes])


def pycma_options(rng: np.random.Generator, popsize: int | None = None,
                  stds: np.ndarray | None = None) -> dict[str, Any]:
    """pycma options: samples from ``rng``, a population size (pycma's default if ``None``),
    per-coordinate initial steps ``stds`` (all 1 if ``None``), no output, no termination."""
    opts: dict[str, Any] = {
        "randn": lambda *shape: rng.standard_normal(shape), "seed": np.nan,
        "verbose": -9, "verb_log": 0, "verb_disp": 0,
        "maxiter": np.inf, "maxfevals": np.inf, "ftarget": -np.inf, "timeout": np.inf,
        "tolfun": 0.0, "tolfunhist": 0.0, "tolfunrel": 0.0, "tolx": 0.0,
        "tolflatfitness": np.inf, "tolstagnation": np.inf,
    }
    if popsize is not None:
        opts["popsize"] = popsize
    if stds is not None:
        opts["CMA_stds"] = np.asarray(stds, dtype=np.float64).tolist()
    return opts


class Pycma:
    """pycma's CMA-ES as senmp uses it, maximising: ``ask()`` the candidates ``(D,)`` of a
    generation, ``tell(candidates, fitness)`` with their fitness (told negated, as pycma
    minimises). Shared by ``method='cmaes'`` (SENMP's genome) and the CMA-ES bench peer (a
    direct weight encoding of its own network), so the two run the one strategy."""

    def __init__(self, x0: np.ndarray, sigma0: float, rng: np.random.Generator, *,
                 popsize: int | None = None, stds: np.ndarray | None = None) -> None:
        self.es = cma.CMAEvolutionStrategy(x0, sigma0, pycma_options(rng, popsize, stds))

    @property
    def popsize(self) -> int:
        return int(self.es.popsize)

    @property
    def mean(self) -> np.ndarray:
        return np.array(self.es.mean, dtype=np.float64)

    def ask(self) -> list[np.ndarray]:
        return self.es.ask()  # type: ignore[no-any-return]

    def tell(self, candidates: list[np.ndarray], fitness: np.ndarray) -> None:
        self.es.tell(candidates, (-np.asarray(fitness, dtype=np.float64)).tolist())


@dataclass(frozen=True)
class CmaSettings:
    """CMA-ES's own ``<senmp>`` attribute."""

    cmasigma: float = attribute(
        "float", 1.0, low=1e-6, high=1e6,
        doc="method='cmaes': initial step size in units of the SENMP mutation's steps")


class CmaEs(Search):
    """CMA-ES over the flattened genes of one network; ``ask()`` gives ``configs`` networks."""

    method = "cmaes"
    Settings = CmaSettings

    def __init__(self, start: np.ndarray, genes: tuple[int, ...], stds: np.ndarray,
                 sigma0: float, popsize: int, rng_state: dict[str, Any],
                 told: np.ndarray | None = None) -> None:
        self.start = np.ascontiguousarray(start, dtype=np.float64)
        if self.start.ndim != 2 or self.start.shape[1] != 6:
            raise ValueError(f"a start genome is (n, 6), got shape {self.start.shape}")
        self.genes = tuple(int(g) for g in genes)
        self.stds = np.asarray(stds, dtype=np.float64)
        if self.stds.shape != (self.start.shape[0] * len(self.genes),):
            raise ValueError(f"expected {self.start.shape[0] * len(self.genes)} step sizes, "
                             f"got shape {self.stds.shape}")
        self.sigma0 = float(sigma0)
        self._popsize = int(popsize)
        self._rng_state0 = rng_state
        self.rng = np.random.Generator(np.random.PCG64())
        self.rng.bit_generator.state = rng_state
        self.strategy = Pycma(self.start[:, self.genes].ravel(), self.sigma0, self.rng,
                              popsize=self._popsize, stds=self.stds)
        self.es = self.strategy.es
        self.generation = 0
        self.evaluations = 0
        self._told: list[np.ndarray] = []
        self._pending: list[np.ndarray] | None = None
        for fitness in np.zeros((0, popsize)) if told is None else told:  # replay
            self.ask()
            self.tell(fitness)


    @classmethod
    def from_config(cls, config: Config, n_neurons: int | None = None,
                    seed: int | None = None,
                    initial_population: np.ndarray | None = None) -> CmaEs:
        """CMA-ES for ``config``, started at the first network of the initial ensemble."""
        n_neurons = network_size(config, n_neurons)
        rng = search_generator(seed)
        params = mutation_params(config)
        s = config.senmp
        if initial_population is None:
            initial_population = _initial_population(
                s.configs, n_neurons, rng, lambda_=s.lambda_, offset_radius=s.offsetradius,
                offset_sigma=s.offsetsigma, enable_tau=params.enable_tau,
                enable_feedback=params.enable_feedback,
            )
        start = np.array(initial_population[0], dtype=np.float64)
        if not params.enable_feedback:
            start[:, FEEDBACK] = 0.0
        if not params.enable_tau:
            start[:, TAU] = 0.0
        genes = searched_genes(params)
        stds = np.tile(gene_steps(params, start, genes), start.shape[0])
        return cls(start, genes, stds, s.settings.cmasigma, s.configs,
                   dict(rng.bit_generator.state))

    @property
    def population_size(self) -> int:
        return self._popsize

    def decode(self, candidates: np.ndarray) -> np.ndarray:
        """Networks ``(N, n, 6)`` of CMA-ES candidates ``(N, D)``, constraints applied."""
        size, n = candidates.shape[0], self.start.shape[0]
        pop = np.repeat(self.start[None], size, axis=0)
        pop[:, :, self.genes] = candidates.reshape(size, n, len(self.genes))
        if TAU in self.genes:
            pop[..., TAU] = np.abs(pop[..., TAU])
        if SIGMA in self.genes:
            pop[..., SIGMA] = np.maximum(np.abs(pop[..., SIGMA]), _SMALLEST)
        return pop

    def ask(self) -> np.ndarray:
        """The candidates of this generation as networks (drawn once, then the same)."""
        if self._pending is None:
            self._pending = self.strategy.ask()
        return self.decode(np.array(self._pending))

    def tell(self, fitness: np.ndarray) -> None:
        """Update the strategy with −fitness (CMA-ES minimises, SENMP maximises fitness)."""
        f = checked_fitness(fitness, self._popsize)
        if self._pending is None:
            self.ask()
        assert self._pending is not None
        self.strategy.tell(self._pending, f)
        self._pending = None
        self._told.append(f.copy())
        self.generation += 1
        self.evaluations += f.size

    def state_dict(self) -> dict[str, Any]:
        """The start, the step sizes and every fitness told: enough to replay exactly."""
        told = np.array(self._told).reshape(len(self._told), self._popsize)
        return {
            "start": self.start.copy(), "stds": self.stds.copy(), "told": told,
            "mean": self.strategy.mean,
            "header": json.dumps({
                "method": self.method, "cma_version": cma.__version__,
                "rng": self._rng_state0, "sigma0": self.sigma0, "popsize": self._popsize,
                "genes": list(self.genes), "generation": self.generation,
                "evaluations": self.evaluations,
            }),
        }

    @classmethod
    def from_state_dict(cls, state: dict[str, Any]) -> CmaEs:
        """Rebuild the strategy by replaying its told fitness; refuse another pycma version."""
        header = json.loads(str(state["header"]))
        if header["cma_version"] != cma.__version__:
            raise RunError(f"this CMA-ES state was written with cma {header['cma_version']}, "
                           f"cma {cma.__version__} is installed: install "
                           f"cma=={header['cma_version']} to resume it exactly")
        told = np.asarray(state["told"], dtype=np.float64)
        search = cls(np.asarray(state["start"]), tuple(header["genes"]),
                     np.asarray(state["stds"]), float(header["sigma0"]),
                     int(header["popsize"]), header["rng"], told)
        if (search.generation, search.evaluations) != (header["generation"],
                                                       header["evaluations"]) or \
                not np.array_equal(search.es.mean, np.asarray(state["mean"])):
            raise RunError("replaying the CMA-ES state did not reproduce its recorded mean "
                           "(a damaged checkpoint, or another NumPy/BLAS)")
        return search
