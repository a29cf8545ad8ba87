"""The SENMP model: genome arrays, lateral weights, the network and its compiled step."""

from senmp.model.batch import GenomeBatch, NetworkBatch, Readout
from senmp.model.genome import (
    FEEDBACK,
    GENE_NAMES,
    N_GENES,
    PHASE,
    SIGMA,
    TAU,
    X,
    Y,
    diameters,
    initial_population,
    population_sha256,
)
from senmp.model.kernel import network_step
from senmp.model.network import (
    KIND_BIAS,
    KIND_HIDDEN,
    KIND_INPUT,
    KIND_OUTPUT,
    NetworkSpec,
)
from senmp.model.weights import lateral_interaction, lateral_weights

__all__ = [
    "FEEDBACK", "GENE_NAMES", "KIND_BIAS", "KIND_HIDDEN", "KIND_INPUT", "KIND_OUTPUT", "N_GENES",
    "PHASE", "SIGMA", "TAU", "X", "Y", "GenomeBatch", "NetworkBatch", "NetworkSpec", "Readout",
    "diameters", "initial_population",
    "lateral_interaction", "lateral_weights", "network_step", "population_sha256",
]
