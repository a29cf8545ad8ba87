"""Search: factored sampling and the standard EA with the SENMP mutation, as ask/tell."""

from senmp.search.operators import (
    METHODS,
    MutationParams,
    factored_sampling,
    mutate,
    normalising_diameter,
    selection_probabilities,
    standard_ea,
)
from senmp.search.senmp import (
    Senmp,
    evaluation_generator,
    mutation_params,
    search_generator,
)

__all__ = [
    "METHODS", "MutationParams", "Senmp", "evaluation_generator", "factored_sampling", "mutate",
    "mutation_params", "normalising_diameter", "search_generator", "selection_probabilities",
    "standard_ea",
]
