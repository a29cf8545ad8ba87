"""Genome arrays of a neural network ensemble (thesis §6.2.1).

An ensemble of ``N`` networks of ``n`` neurons is one float64 array of shape ``(N, n, 6)``;
neuron ``k`` of every network together form *cluster k*. The six genes of a neuron are:
"""

from __future__ import annotations

import numpy as np

X, Y, PHASE, FEEDBACK, TAU, SIGMA = range(6)
"""Columns of a gene: position (x, y), phase θ, feedback factor φ, time constant τ and region of
influence stored as ``2σ²`` (as the thesis implementation does)."""

GENE_NAMES = ("x", "y", "phase", "feedback", "tau", "sigma2x2")
N_GENES = 6


def initial_population(
    size: int,
    neurons: int,
    rng: np.random.Generator,
    *,
    lambda_: float = 0.01,
    offset_radius: float = 0.0,
    offset_sigma: float = 0.05,
    enable_tau: bool = True,
    enable_feedback: bool = True,
) -> np.ndarray:
    """A fresh ensemble ``(size, neurons, 6)`` as in the pseudo-code of Appendix A.

    Positions are uniform in the square of half-width ``offset_radius + lambda_`` around the
    origin (docs/decisions.md), phases uniform in [−π, π], feedback 0, τ ~ U[−λ, λ] (0 when
    time constants are disabled) and ``2σ² = offset_sigma``.
    """
    if size < 1 or neurons < 1:
        raise ValueError("an ensemble needs at least one network of one neuron")
    half = offset_radius + lambda_
    pop = np.empty((size, neurons, N_GENES))
    pop[..., X] = rng.uniform(-half, half, (size, neurons))
    pop[..., Y] = rng.uniform(-half, half, (size, neurons))
    pop[..., PHASE] = rng.uniform(-np.pi, np.pi, (size, neurons))
    pop[..., FEEDBACK] = 0.0
    tau = rng.uniform(-lambda_, lambda_, (size, neurons))
    pop[..., TAU] = tau if enable_tau else 0.0
    pop[..., SIGMA] = offset_sigma
    if not enable_feedback:
        pop[..., FEEDBACK] = 0.0
    return pop


def diameters(population: np.ndarray) -> np.ndarray:
    """Diameter of each network: the diagonal of the bounding box of its neurons (Appendix A,
    ``getnetworkdiameter``). ``population`` is ``(..., n, 6)``; the result drops the last two axes.
    Positions beyond ±1e154 give an infinite diameter without NumPy's overflow warning: such a
    network's weights are not finite either, and the task counts it as failed (``nonfinite``).
    """
    x = population[..., X]
    y = population[..., Y]
    with np.errstate(over="ignore", invalid="ignore"):
        dx = x.max(axis=-1) - x.min(axis=-1)
        dy = y.max(axis=-1) - y.min(axis=-1)
        return np.sqrt(dx * dx + dy * dy)


def population_sha256(population: np.ndarray) -> str:
    """SHA-256 of the ensemble's bytes as float64 in C order."""
    import hashlib

    return hashlib.sha256(np.ascontiguousarray(population, dtype=np.float64).tobytes()).hexdigest()


def gene_problem(population: np.ndarray) -> str | None:
    """What makes ``population`` (``(N, n, 6)``) an ensemble no search makes: its first
    non-finite gene, or a ``2σ²`` that is not > 0; None for a sound one."""
    pop = np.asarray(population, dtype=np.float64)
    for bad, rule in ((~np.isfinite(pop), "genes must be finite"),
                      (np.isfinite(pop) & (np.arange(N_GENES) == SIGMA) & ~(pop > 0),
                       "2σ² must be > 0")):
        if bad.any():
            k, j, gene = (int(i) for i in np.argwhere(bad)[0])
            return (f"network {k + 1}, neuron {j + 1}: gene {GENE_NAMES[gene]} is "
                    f"{float(pop[k, j, gene])!r} ({rule})")
    return None
