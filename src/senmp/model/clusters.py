"""Statistics of neuron clusters: what the neuron-distribution figures draw (thesis Figs. 16, 22,
27, 36).

Neuron ``k`` of every network of an ensemble ``(N, n, 6)`` together form *cluster k* (§6.2.1).
Per cluster the figures show the centre of gravity of its neurons, the mean region of influence
σ as a circle, the mean phase θ as a line through the centre and the mean feedback factor φ as a
circle scaled by σ. Pure NumPy, so it is usable without the plotting extra.

Two readings are ours (documented in ``docs/figures.md``):

- the genome stores ``s = 2σ²`` (Appendix A), so a neuron's σ is ``sqrt(s / 2)``; the cluster's
  "average σ (= √σ²)" is the mean of the neurons' σ, in the units of the plane;
- phase is never wrapped by the search, so the cluster phase is the circular mean
  ``atan2(Σ sin θ, Σ cos θ)``; its mean resultant length ``R`` in [0, 1] says how well the
  phases agree (R = 0: no mean direction, the angle returned is then 0).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from senmp.errors import SenmpError
from senmp.model.genome import FEEDBACK, N_GENES, PHASE, SIGMA, TAU, X, Y

_RESULTANT_EPS = 1e-12


def _check(population: np.ndarray) -> np.ndarray:
    pop = np.asarray(population, dtype=np.float64)
    if pop.ndim != 3 or pop.shape[2] != N_GENES or pop.shape[0] < 1 or pop.shape[1] < 1:
        raise SenmpError(
            f"an ensemble must be an array (N, n, {N_GENES}) with N, n >= 1, got shape "
            f"{tuple(pop.shape)}"
        )
    return pop


def sigma_of(stored: np.ndarray | float) -> np.ndarray:
    """σ from the stored region of influence ``s = 2σ²`` (Appendix A): ``sqrt(s / 2)``."""
    return np.sqrt(np.abs(np.asarray(stored, dtype=np.float64)) / 2.0)


def centre_of_gravity(population: np.ndarray) -> np.ndarray:
    """Mean position of each cluster over the ensemble: ``(n, 2)`` with columns x, y."""
    pop = _check(population)
    return np.stack([pop[:, :, X].mean(axis=0), pop[:, :, Y].mean(axis=0)], axis=1)


def mean_sigma(population: np.ndarray) -> np.ndarray:
    """Mean σ of each cluster ``(n,)``, in the units of the plane (not normalised)."""
    pop = _check(population)
    return sigma_of(pop[:, :, SIGMA]).mean(axis=0)


def circular_mean_phase(population: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Circular mean phase of each cluster in (−π, π] and its mean resultant length in [0, 1].

    Phases differing by whole turns are the same direction, so θ and θ + 2π count alike. Where
    the resultant vanishes (no mean direction) the angle is 0 and the length is 0.
    """
    pop = _check(population)
    s = np.sin(pop[:, :, PHASE]).mean(axis=0)
    c = np.cos(pop[:, :, PHASE]).mean(axis=0)
    length = np.hypot(s, c)
    flat = length < _RESULTANT_EPS
    angle = np.where(flat, 0.0, np.arctan2(s, c))
    angle = np.where(angle <= -np.pi, np.pi, angle)
    return angle, np.where(flat, 0.0, np.minimum(length, 1.0))


def mean_feedback(population: np.ndarray) -> np.ndarray:
    """Mean feedback factor φ of each cluster ``(n,)`` (the raw gene, before tanh)."""
    pop = _check(population)
    return pop[:, :, FEEDBACK].mean(axis=0)


def mean_tau(population: np.ndarray) -> np.ndarray:
    """Mean time constant τ of each cluster ``(n,)``."""
    pop = _check(population)
    return pop[:, :, TAU].mean(axis=0)


def spatial_spread(population: np.ndarray) -> np.ndarray:
    """Root-mean-square distance of each cluster's neurons from its centre of gravity ``(n,)``.

    The thesis reads a small spatial variance as a neuron whose position is critical (§7.2.1).
    """
    pop = _check(population)
    centre = centre_of_gravity(pop)
    dx = pop[:, :, X] - centre[:, 0]
    dy = pop[:, :, Y] - centre[:, 1]
    return np.sqrt((dx * dx + dy * dy).mean(axis=0))


def feedback_radius(feedback: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    """Radius of the feedback circle: the mean φ scaled by the mean σ, so that the circle equals
    the σ circle at the largest magnitude of φ, 1 (thesis §7.2.1); larger |φ| saturate at σ.
    """
    phi = np.abs(np.asarray(feedback, dtype=np.float64))
    return np.minimum(phi, 1.0) * np.asarray(sigma, dtype=np.float64)


@dataclass(frozen=True)
class ClusterStats:
    """Everything a neuron-distribution panel draws per cluster; arrays indexed by neuron."""

    centre: np.ndarray  # (n, 2) centre of gravity
    sigma: np.ndarray  # (n,) mean σ
    phase: np.ndarray  # (n,) circular mean θ in (−π, π]
    phase_resultant: np.ndarray  # (n,) mean resultant length of θ in [0, 1]
    feedback: np.ndarray  # (n,) mean φ
    tau: np.ndarray  # (n,) mean τ
    spread: np.ndarray  # (n,) RMS distance of the neurons from the centre

    @property
    def feedback_radius(self) -> np.ndarray:
        return feedback_radius(self.feedback, self.sigma)

    @property
    def n(self) -> int:
        return int(self.sigma.shape[0])


def cluster_stats(population: np.ndarray) -> ClusterStats:
    """All cluster statistics of one ensemble ``(N, n, 6)``."""
    pop = _check(population)
    phase, resultant = circular_mean_phase(pop)
    return ClusterStats(
        centre=centre_of_gravity(pop),
        sigma=mean_sigma(pop),
        phase=phase,
        phase_resultant=resultant,
        feedback=mean_feedback(pop),
        tau=mean_tau(pop),
        spread=spatial_spread(pop),
    )
