"""Resampling and mutation of a neural network ensemble (thesis §6.2.1, Appendix A pseudo-code)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from senmp.model.genome import FEEDBACK, PHASE, SIGMA, TAU, X, Y, diameters


@dataclass(frozen=True)
class MutationParams:
    """The mutation switches of ``<senmp>`` and the system (thesis §6.2.1)."""

    lambda_: float = 0.01
    normalize_phase: bool = True
    normalize_feedback: bool = False
    normalize_tau: bool = False
    lock_sigma: bool = False
    enable_tau: bool = True
    enable_feedback: bool = True
    normalization_radius: float | None = None


def selection_probabilities(fitness: np.ndarray) -> np.ndarray:
    """π_i = f_i / Σf, uniform when every fitness is 0. Fitness must be finite and >= 0."""
    f = np.asarray(fitness, dtype=np.float64)
    if f.ndim != 1 or f.size == 0:
        raise ValueError("fitness must be a non-empty 1-D array")
    if not np.all(np.isfinite(f)) or np.any(f < 0):
        raise ValueError("fitness must be finite and non-negative for fitness-proportional "
                         "selection")
    total = f.sum()
    if total <= 0.0:
        return np.full(f.size, 1.0 / f.size)
    return f / total


def factored_sampling(population: np.ndarray, fitness: np.ndarray,
                      rng: np.random.Generator) -> np.ndarray:
    """For each neuron k independently, draw N states of cluster k with probability π.

    A new network is thus a recombination of 1 to N old networks (thesis §6.2.1).
    """
    size, neurons = population.shape[:2]
    p = selection_probabilities(fitness)
    idx = rng.choice(size, size=(neurons, size), p=p)  # idx[k, i]: parent of neuron k of net i
    return population[idx.T, np.arange(neurons)[None, :]]


def standard_ea(population: np.ndarray, fitness: np.ndarray,
                rng: np.random.Generator) -> np.ndarray:
    """Two different roulette-wheel parents per new network, each neuron's whole gene taken
    from one or the other with probability ½, no elitism (thesis §6.2.1)."""
    size, neurons = population.shape[:2]
    p = selection_probabilities(fitness)
    out = np.empty_like(population)
    for i in range(size):
        a = rng.choice(size, p=p)
        rest = np.delete(np.arange(size), a)
        q = np.delete(p, a)
        q = q / q.sum() if q.sum() > 0 else np.full(size - 1, 1.0 / (size - 1))
        b = rest[rng.choice(size - 1, p=q)]
        take_a = np.less(rng.random(neurons), 0.5)
        out[i] = np.where(take_a[:, None], population[a], population[b])
    return out


def normalising_diameter(population: np.ndarray, params: MutationParams) -> np.ndarray:
    """The d of the normalisation functions for each network, ``(N,)``."""
    d = diameters(population)
    if params.normalization_radius is not None:
        d = np.maximum(d, 2.0 * np.sqrt(2.0) * (params.normalization_radius + params.lambda_))
    return np.where(d > 0.0, d, 1.0)


def mutate(population: np.ndarray, rng: np.random.Generator, params: MutationParams) -> np.ndarray:
    """The SENMP mutation of every gene of every network (a new array).

    ν ~ U[−λ, λ] afresh per parameter; d is each network's diameter before mutation, so the
    phase (and optionally feedback and τ) noise shrinks as 1/d while the cloud spreads — the
    annealing schedule of SENMP.
    """
    lam = params.lambda_
    size, neurons = population.shape[:2]
    d = normalising_diameter(population, params)[:, None]
    nu = rng.uniform(-lam, lam, (5, size, neurons))
    nu_sigma = rng.uniform(-lam / 10.0, lam / 10.0, (size, neurons))
    out = population.copy()
    out[..., X] += nu[0]
    out[..., Y] += nu[1]
    out[..., PHASE] += 2.0 * np.pi * nu[2] / d if params.normalize_phase else nu[2]
    if params.enable_feedback:
        out[..., FEEDBACK] += nu[3] / d if params.normalize_feedback else nu[3]
    else:
        out[..., FEEDBACK] = 0.0
    if params.enable_tau:
        out[..., TAU] = np.abs(out[..., TAU] + (nu[4] / d if params.normalize_tau else nu[4]))
    else:
        out[..., TAU] = 0.0
    if not params.lock_sigma:
        out[..., SIGMA] = np.abs(out[..., SIGMA] + nu_sigma)
    return out


Recombination = Callable[[np.ndarray, np.ndarray, np.random.Generator], np.ndarray]

METHODS: dict[str, Recombination] = {
    "factoredsampling": factored_sampling,
    "ea": standard_ea,
}
"""Registry of search methods by their ``method`` attribute value."""
