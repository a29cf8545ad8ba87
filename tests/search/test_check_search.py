"""``senmp.check_search``, the public conformance check, over every registered search method;
and that it catches a search that breaks the protocol."""

from __future__ import annotations

import re

import numpy as np
import pytest

import senmp
from senmp.config.searches import SEARCHES
from senmp.search.check import SearchCheck
from senmp.search.senmp import Senmp


@pytest.fixture
def dpv(thesis_file):
    return senmp.load_config(thesis_file("dpv")).with_senmp(configs=6)


@pytest.mark.parametrize("method", SEARCHES.local_names())
def test_every_registered_search_keeps_the_protocol(method, dpv):
    senmp.check_search(method, dpv)


class _Forgetful(Senmp):
    """Restores without its generator state: continues, but not exactly."""

    @classmethod
    def from_state_dict(cls, state):
        search = super().from_state_dict(state)
        search.rng = np.random.Generator(np.random.PCG64(0))
        return search


class _Restless(Senmp):
    """Asks a different ensemble each time it is asked."""

    def ask(self):
        self.population = self.population + 1e-3
        return self.population.copy()


class _Lenient(Senmp):
    """Accepts any fitness."""

    def tell(self, fitness):
        super().tell(np.nan_to_num(np.abs(np.resize(fitness, self.population_size))))


@pytest.mark.parametrize("cls, what", [
    (_Forgetful, "restored from its state asked differently"),
    (_Restless, "ask() changed before tell()"),
    (_Lenient, "tell() accepted"),
])
def test_a_search_that_breaks_the_protocol_is_named(cls, what, dpv):
    with pytest.raises(SearchCheck, match=rf"^search {cls.__name__}: .*{re.escape(what)}"):
        senmp.check_search(cls, dpv)
