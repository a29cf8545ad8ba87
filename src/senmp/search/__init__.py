"""Search methods behind one protocol: factored sampling and the standard EA with the SENMP
mutation, and CMA-ES; ask/tell with exactly serialisable state.

Names are imported on first use, so that ``senmp.config`` can read the method names from
:mod:`senmp.search.base` without importing the searches (which import the configuration).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from senmp.search.base import (
        METHOD_NAMES,
        SEARCHES,
        Search,
        make_search,
        restore_search,
        search_class,
    )
    from senmp.search.operators import (
        RECOMBINATIONS,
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

_HOMES = {
    "senmp.search.base": ("METHOD_NAMES", "SEARCHES", "Search", "make_search", "restore_search",
                          "search_class"),
    "senmp.search.operators": ("RECOMBINATIONS", "MutationParams", "factored_sampling", "mutate",
                               "normalising_diameter", "selection_probabilities", "standard_ea"),
    "senmp.search.senmp": ("Senmp", "evaluation_generator", "mutation_params",
                           "search_generator"),
}
_HOME = {name: module for module, names in _HOMES.items() for name in names}

__all__ = [
    "METHOD_NAMES", "MutationParams", "RECOMBINATIONS", "SEARCHES", "Search", "Senmp",
    "evaluation_generator", "factored_sampling", "make_search", "mutate", "mutation_params",
    "normalising_diameter", "restore_search", "search_class", "search_generator",
    "selection_probabilities", "standard_ea",
]


def __getattr__(name: str) -> Any:
    module = _HOME.get(name)
    if module is None:
        raise AttributeError(f"module 'senmp.search' has no attribute {name!r}")
    return getattr(importlib.import_module(module), name)
