"""Search methods behind one protocol: factored sampling and the standard EA with the SENMP
mutation, and CMA-ES; ask/tell with exactly serialisable state.

Names are imported on first use, so that importing the package loads no search method; the
methods themselves are found by name in ``senmp.config.searches.SEARCHES``.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from senmp.search.base import (
        SEARCHES,
        Search,
        make_search,
        method_names,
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
    from senmp.search.senmp import Levers, Senmp, mutation_params
    from senmp.search.streams import evaluation_generator, search_generator

_HOMES = {
    "senmp.search.base": ("SEARCHES", "Search", "make_search", "method_names",
                          "restore_search", "search_class"),
    "senmp.search.operators": ("RECOMBINATIONS", "MutationParams", "factored_sampling", "mutate",
                               "normalising_diameter", "selection_probabilities", "standard_ea"),
    "senmp.search.senmp": ("Levers", "Senmp", "mutation_params"),
    "senmp.search.streams": ("evaluation_generator", "search_generator"),
}
_HOME = {name: module for module, names in _HOMES.items() for name in names}

__all__ = [
    "Levers", "MutationParams", "RECOMBINATIONS", "SEARCHES", "Search", "Senmp",
    "evaluation_generator", "factored_sampling", "make_search", "method_names", "mutate",
    "mutation_params",
    "normalising_diameter", "restore_search", "search_class", "search_generator",
    "selection_probabilities", "standard_ea",
]


def __getattr__(name: str) -> Any:
    module = _HOME.get(name)
    if module is None:
        raise AttributeError(f"module 'senmp.search' has no attribute {name!r}")
    return getattr(importlib.import_module(module), name)
