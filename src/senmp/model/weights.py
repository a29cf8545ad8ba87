"""Connection weights from the geometry of the neuron plane (thesis §6.2, eq. 6.1–6.2).

The weight on the connection that carries neuron j's output into neuron k is

    w_kj = Θ(φ_k) · sin(θ_k − θ_j) · exp(−d_kj² / s_j)

with ``d_kj`` the distance of the two neurons divided by the network's diameter, ``s_j = 2σ_j²``
the sender's region of influence, Θ = 1 on forward edges and Θ = tanh(φ_k) on recurrent ones.
"""

from __future__ import annotations

import numpy as np

from senmp.model.genome import FEEDBACK, PHASE, SIGMA, X, Y, diameters
from senmp.model.network import NetworkSpec


def lateral_interaction(population: np.ndarray) -> np.ndarray:
    """``sin(θ_k − θ_j) · exp(−d_kj² / s_j)`` for every ordered pair, ``(N, n, n)``.

    ``population`` is ``(N, n, 6)`` (a single genome ``(n, 6)`` is accepted too). Genes whose
    weights overflow (or are NaN) give NaN/inf weights without NumPy's warnings: the tasks flag
    such networks as failed (``extras["nonfinite"]``), the run counts them in ``nonfinite``.
    """
    pop = population[None] if population.ndim == 2 else population
    d = diameters(pop)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore", under="ignore"):
        safe = np.where(d > 0.0, d, 1.0)[:, None, None]
        dx = pop[:, :, None, X] - pop[:, None, :, X]
        dy = pop[:, :, None, Y] - pop[:, None, :, Y]
        dist2 = (dx * dx + dy * dy) / (safe * safe)
        phase = pop[..., PHASE]
        gauss = np.exp(-dist2 / pop[:, None, :, SIGMA])
        out = np.sin(phase[:, :, None] - phase[:, None, :]) * gauss
    return out[0] if population.ndim == 2 else out


def lateral_weights(spec: NetworkSpec, population: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Forward and recurrent weight matrices of every network, each ``(N, n, n)``.

    Row = receiving neuron, column = sending neuron, zero where there is no edge; the
    recurrent matrix carries the factor tanh(φ_k) of the receiving neuron.
    """
    base = lateral_interaction(population)
    wf = np.where(spec.forward_mask, base, 0.0)
    feedback = np.tanh(population[..., FEEDBACK])[..., :, None]
    with np.errstate(invalid="ignore"):  # inf · 0: a NaN weight, flagged as above
        wr = np.where(spec.recurrent_mask, base * feedback, 0.0)
    return wf, wr
