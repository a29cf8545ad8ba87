"""Every registered search method keeps the one protocol the run loop drives."""

from __future__ import annotations

import json
import re
import sys
import types
from pathlib import Path

import numpy as np
import pytest

import senmp
from senmp.errors import ConfigError, RunError
from senmp.model import FEEDBACK, SIGMA, TAU
from senmp.model.network import NetworkSpec
from senmp.run.records import RunDirectory
from senmp.search import (
    RECOMBINATIONS,
    SEARCHES,
    Search,
    Senmp,
    make_search,
    restore_search,
    search_class,
)

SIZE = 6
DOCS = Path(__file__).resolve().parents[2] / "docs" / "architecture.md"
EXAMPLE = "random"  # the method that docs/architecture.md adds, "Adding a search method"


def _docs_example() -> types.ModuleType:
    """The ``RandomSearch`` of docs/architecture.md as a module (the code block run as is)."""
    blocks = re.findall(r"```python\n(.*?)```", DOCS.read_text(), re.S)
    (code,) = [b for b in blocks if "class RandomSearch(Search)" in b]
    module = types.ModuleType("senmp_docs_search_example")
    exec(compile(code, str(DOCS), "exec"), module.__dict__)
    return module


@pytest.fixture(params=(*SEARCHES.local_names(), EXAMPLE))
def method(request, monkeypatch):
    """Every registered method, and the documented example registered as the docs say."""
    if request.param == EXAMPLE:
        monkeypatch.setitem(sys.modules, "senmp_docs_search_example", _docs_example())
        SEARCHES.register(EXAMPLE, "senmp_docs_search_example:RandomSearch")
        yield request.param
        SEARCHES.unregister(EXAMPLE)
        return
    yield request.param


@pytest.fixture
def dpv(thesis_file):
    """The DPV network (19 neurons, τ and φ evolve) with a small ensemble."""
    return senmp.load_config(thesis_file("dpv")).with_senmp(configs=SIZE)


def _search(config, method, seed=3) -> Search:
    config = config.with_senmp(method=method)
    return make_search(config, NetworkSpec.from_config(config.network), seed)


def _fitness(g: int) -> np.ndarray:
    return np.random.default_rng(100 + g).uniform(0.0, 5.0, SIZE)


def _through_checkpoint(state, tmp_path):
    """``state`` written to a checkpoint file and read back (what a resume sees)."""
    d = RunDirectory(tmp_path)
    d.write_checkpoint(state, {"generation": 0}, {})
    return d.read_checkpoint()[0]


def test_method_names_are_listed_once():
    names = SEARCHES.names()
    assert {"factoredsampling", "ea", "cmaes"} <= set(names)
    for name in names:
        cls = search_class(name)
        assert issubclass(cls, Search)
    senmp_family = {name for name in names if search_class(name) is Senmp}
    assert senmp_family == set(RECOMBINATIONS)  # Senmp's recombination by method name
    with pytest.raises(ValueError, match="unknown method 'nope'.*cmaes"):
        search_class("nope")


def test_an_unknown_method_in_a_file_names_the_known_ones(thesis_file, tmp_path):
    text = thesis_file("xor").read_text().replace("locksigma='false'",
                                                  "locksigma='false' method='nope'")
    (tmp_path / "x.xml").write_text(text)
    with pytest.raises(ConfigError, match=r"x\.xml.*method.*'cmaes'"):
        senmp.load_config(tmp_path / "x.xml")


def test_ask_shape_and_tell_counts(dpv, method):
    s = _search(dpv, method)
    assert s.population_size == SIZE and (s.generation, s.evaluations) == (0, 0)
    pop = s.ask()
    assert pop.shape == (SIZE, 19, 6) and pop.dtype == np.float64 and pop.flags.c_contiguous
    assert np.array_equal(pop, s.ask())  # the same ensemble until told
    pop[:] = 0.0
    assert s.ask().any()  # ask gives a copy
    for g in range(3):
        s.tell(_fitness(g))
    assert (s.generation, s.evaluations) == (3, 3 * SIZE)
    assert not np.array_equal(s.ask(), pop)


@pytest.mark.parametrize("bad", [np.ones(SIZE - 1), np.full(SIZE, np.nan),
                                 np.r_[np.ones(SIZE - 1), np.inf], np.r_[np.ones(SIZE - 1), -1]])
def test_tell_refuses_bad_fitness(dpv, method, bad):
    s = _search(dpv, method)
    with pytest.raises(ValueError, match="fitness"):
        s.tell(bad)
    assert s.generation == 0


def test_state_round_trip_is_exact(dpv, method, tmp_path):
    s = _search(dpv, method)
    for g in range(4):
        s.ask()
        s.tell(_fitness(g))
    state = _through_checkpoint(s.state_dict(), tmp_path)
    assert json.loads(state["header"])["method"] == method
    copy = restore_search(state, method=method)
    assert type(copy) is type(s)
    assert (copy.generation, copy.evaluations) == (4, 4 * SIZE)
    for g in range(4, 7):
        assert np.array_equal(s.ask(), copy.ask())
        s.tell(_fitness(g))
        copy.tell(_fitness(g))
    assert np.array_equal(s.ask(), copy.ask())


def test_state_between_ask_and_tell_continues_exactly(dpv, method):
    s = _search(dpv, method)
    s.tell(_fitness(0))
    asked = s.ask()
    copy = restore_search(s.state_dict())
    assert np.array_equal(copy.ask(), asked)


def test_determinism_from_the_seed_alone(dpv, method):
    """Same seed, same searches whatever NumPy's global generator holds (it is never used)."""
    runs = []
    saved = np.random.get_state()  # noqa: NPY002 - the legacy global state is what is tested
    try:
        for global_seed in (1, 2):
            np.random.seed(global_seed)  # noqa: NPY002
            before = np.random.get_state()[1].copy()  # noqa: NPY002
            s = _search(dpv, method, seed=8)
            asks = []
            for g in range(3):
                asks.append(s.ask())
                s.tell(_fitness(g))
            assert np.array_equal(np.random.get_state()[1], before)  # noqa: NPY002
            runs.append(np.array(asks))
    finally:
        np.random.set_state(saved)  # noqa: NPY002
    assert np.array_equal(runs[0], runs[1])
    other = _search(dpv, method, seed=9)
    other.tell(_fitness(0))
    assert not np.array_equal(other.ask(), runs[0][1])


def test_genome_constraints_hold(dpv, method):
    """2σ² > 0 always, τ >= 0 once searched (the initial τ of the pseudo-code is U[−λ, λ])."""
    for config in (dpv, dpv.with_senmp(locksigma=True)):
        s = _search(config, method)
        first = s.ask()
        for g in range(4):
            pop = s.ask()
            assert np.all(np.isfinite(pop)) and np.all(pop[..., SIGMA] > 0)
            assert g == 0 or np.all(pop[..., TAU] >= 0)
            s.tell(_fitness(g))
        if config.senmp.locksigma:
            assert np.array_equal(s.ask()[..., SIGMA], first[..., SIGMA])


def test_disabled_genes_stay_zero(thesis_file, method):
    xor = senmp.load_config(thesis_file("xor")).with_senmp(configs=SIZE)  # τ, φ disabled
    s = _search(xor, method)
    for g in range(4):
        pop = s.ask()
        assert not pop[..., TAU].any() and not pop[..., FEEDBACK].any()
        s.tell(_fitness(g))


def test_an_initial_ensemble_is_used(dpv, method):
    spec = NetworkSpec.from_config(dpv.network)
    given = _search(dpv, "factoredsampling", seed=42).ask()
    s = make_search(dpv.with_senmp(method=method), spec, 3, initial_population=given)
    fresh = _search(dpv, method, seed=3)
    assert not np.array_equal(s.ask(), fresh.ask())


@pytest.mark.parametrize("header", [
    "{}", '{"method": "nope"}', "[1, 2]", "not json", '{"method": "cmaes"}',
    '{"method": "factoredsampling"}',
])
def test_a_tampered_search_state_is_one_clear_error(header):
    with pytest.raises(RunError, match="ckpt: the search state cannot be restored"):
        restore_search({"header": header, "population": np.zeros(3)}, "ckpt")


def test_a_state_of_another_method_is_refused(dpv):
    state = _search(dpv, "cmaes").state_dict()
    with pytest.raises(RunError, match="holds a search of method='cmaes'.*says method='ea'"):
        restore_search(state, "ckpt", method="ea")
