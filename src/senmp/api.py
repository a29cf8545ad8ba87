"""The three fixed top-level entry points: ``load_config``, ``weights`` and ``evaluate``."""

from __future__ import annotations

import numpy as np

from senmp.config import Config, load_config
from senmp.model.network import NetworkSpec
from senmp.model.weights import lateral_weights


def weights(config: Config, genome: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(W_forward, W_recurrent)`` of one genome ``(n, 6)``: dense ``(n, n)``, row = receiving
    neuron, column = sending neuron, zero where there is no edge (eq. 6.1)."""
    genome = np.asarray(genome, dtype=np.float64)
    spec = NetworkSpec.from_config(config.network)
    if genome.shape != (spec.n, 6):
        raise ValueError(f"a genome of this network has shape {(spec.n, 6)}, got {genome.shape}")
    wf, wr = lateral_weights(spec, genome[None])
    return wf[0], wr[0]


def evaluate(config: Config, genomes: np.ndarray, seed: int | None = None) -> np.ndarray:
    """Fitness of each genome of ``genomes`` ``(N, n, 6)`` on the configured system, every
    network from a reset state; random start data drawn from ``seed``."""
    from senmp.tasks.base import make_task

    genomes = np.ascontiguousarray(genomes, dtype=np.float64)
    spec = NetworkSpec.from_config(config.network)
    if genomes.ndim != 3 or genomes.shape[1:] != (spec.n, 6):
        raise ValueError(f"genomes of this network have shape (N, {spec.n}, 6), "
                         f"got {genomes.shape}")
    task = make_task(config, spec)
    task.prepare()
    draws = task.draw(genomes.shape[0], np.random.default_rng(seed))
    return np.asarray(task.evaluate(genomes, draws).fitness, dtype=np.float64)


__all__ = ["evaluate", "load_config", "weights"]
