"""The comparison protocol of the literature (Gruau et al. 1996, as NEAT's ``pole2`` code runs it).

docs/double_pole.md, ``protocol='gruau'``: each network is scored by one 1,000-step episode from
θ1 = 0.07 rad with the damping fitness, which rewards balancing and penalises oscillation of
the cart and the long pole; a candidate counts as a solution when it balances 100,000 steps
from that start and then at least 200 of the 625 generalisation starts for 1,000 steps each.
"""

from __future__ import annotations

import numpy as np
from numba import njit

EPISODE_STEPS = 1_000
"""Length of the fitness episode and of each generalisation trial."""
LONG_TEST_STEPS = 100_000
"""Steps of NEAT's long test, the first half of its solution test (the system's ``time``)."""
START_THETA1 = 0.07
"""Initial angle of the long pole, radians (about 4 degrees)."""
DAMPING_WINDOW = 100
"""The oscillation term sums the last this many balanced steps."""
GENERALISATION_PASS = 200
"""Starts (out of 625) a solution must balance for ``EPISODE_STEPS`` steps."""
GENERALISATION_LEVELS = (0.05, 0.25, 0.5, 0.75, 0.95)


@njit(cache=True, inline="always")
def jiggle(state):
    """|x| + |ẋ| + |θ1| + |θ̇1|: the oscillation one step contributes to the damping term."""
    return abs(state[0]) + abs(state[1]) + abs(state[2]) + abs(state[3])


@njit(cache=True)
def damping_fitness(jiggles, balanced):
    """F = 0.1·t/1000 + 0.9·0.75/Σ jiggle over the last 100 balanced steps, for t > 100 balanced
    steps; 0.1·t/1000 otherwise. ``jiggles[i]`` belongs to the state after action i+1."""
    f1 = 0.1 * balanced / EPISODE_STEPS
    if balanced <= DAMPING_WINDOW:
        return f1
    total = 0.0
    for i in range(balanced - DAMPING_WINDOW, balanced):
        total += jiggles[i]
    return f1 + 0.9 * 0.75 / total


def generalisation_starts() -> np.ndarray:
    """The 625 starts ``(625, 6)`` of NEAT's ``pole2_epoch``, in its loop order (x outermost).

    x = 4.32v − 2.16, ẋ = 2.70w − 1.35, θ1 = 0.12566304a − 0.06283152 (±3.6°),
    θ̇1 = 0.30019504b − 0.15009752 (±8.6°/s), θ2 = θ̇2 = 0, with v, w, a, b each from
    {0.05, 0.25, 0.5, 0.75, 0.95}.
    """
    levels = GENERALISATION_LEVELS
    starts = np.zeros((len(levels) ** 4, 6))
    i = 0
    for v in levels:
        for w in levels:
            for a in levels:
                for b in levels:
                    starts[i, 0] = v * 4.32 - 2.16
                    starts[i, 1] = w * 2.70 - 1.35
                    starts[i, 2] = a * 0.12566304 - 0.06283152
                    starts[i, 3] = b * 0.30019504 - 0.15009752
                    i += 1
    return starts


GENERALISATION_STARTS = generalisation_starts()
