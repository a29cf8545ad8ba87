"""Which generations a figure or an animation shows (pure Python and NumPy, no plotting)."""

from __future__ import annotations

import numpy as np

from senmp.config.schema import comma_items, quoted
from senmp.errors import SenmpError


def parse_generations(text: str) -> list[int]:
    """``'100,300,600,1000'`` → ``[100, 300, 600, 1000]`` (1-based, increasing, unique)."""
    try:
        gens = [int(part) for part in comma_items(text, "generations")]
    except ValueError:
        raise SenmpError(f"generations must be a comma list of integers, got {quoted(text)}"
                         ) from None
    if min(gens) < 1:
        raise SenmpError(f"generations are numbered from 1, got {quoted(text)}")
    return sorted(set(gens))


def frame_generations(available: int, max_frames: int) -> list[int]:
    """Up to ``max_frames`` generations (1-based) evenly spread over ``1..available``, first and
    last included."""
    if available < 1:
        raise SenmpError("the run has no evaluated generation to animate")
    count = max(1, min(max_frames, available))
    if count == 1:
        return [available]
    return sorted(set(np.rint(np.linspace(1, available, count)).astype(int).tolist()))
