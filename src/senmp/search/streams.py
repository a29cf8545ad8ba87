"""The run's random streams: one for the search, one per generation for its evaluation.

Both are children of the run's seed (``SeedSequence(seed, spawn_key=…)``), independent of each
other, so that a search draws the same numbers however the evaluation is split across processes,
and a generation's evaluation draws the same start data in one process or many.
"""

from __future__ import annotations

import numpy as np

SEARCH_STREAM = 0
EVALUATION_STREAM = 1


def search_generator(seed: int | None) -> np.random.Generator:
    """The search's generator for a run seed (independent of the evaluation streams)."""
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed,
                                                                      spawn_key=(SEARCH_STREAM,))))


def evaluation_generator(seed: int, generation: int) -> np.random.Generator:
    """The generator of generation ``generation``'s evaluation draws (start states etc.)."""
    ss = np.random.SeedSequence(seed, spawn_key=(EVALUATION_STREAM, generation))
    return np.random.Generator(np.random.PCG64(ss))
