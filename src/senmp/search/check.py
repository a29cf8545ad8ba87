"""A conformance check for search methods, like Gymnasium's ``check_env``.

:func:`check_search` drives a search through a few generations and raises :class:`SearchCheck`
(one line saying what broke the protocol) unless: ``ask()`` gives float64 ``(N, n, 6)``, the
same until told, genomes the run may evaluate (finite, 2σ² > 0, τ >= 0 once searched);
``tell`` refuses fitness of the wrong shape, NaN or negative values and counts ``generation`` and
``evaluations``; two searches from one seed ask the same; and ``state_dict`` holds only arrays
and a JSON header naming the method, and ``from_state_dict`` continues bit for bit.
"""

from __future__ import annotations

import json
from typing import TYPE_CHECKING

import numpy as np

from senmp.errors import SenmpError
from senmp.model.genome import TAU, gene_problem
from senmp.model.network import NetworkSpec
from senmp.search.base import Search, search_class

if TYPE_CHECKING:
    from senmp.config.types import Config


class SearchCheck(SenmpError):
    """A search method that does not keep the :class:`~senmp.search.base.Search` protocol."""


def _fitness(generation: int, size: int) -> np.ndarray:
    return np.random.default_rng(1000 + generation).uniform(0.0, 5.0, size)


def _require(ok: bool, name: str, what: str) -> None:
    if not ok:
        raise SearchCheck(f"search {name}: {what}")


def _check_ask(search: Search, name: str, shape: tuple[int, int, int], told: bool
               ) -> np.ndarray:
    pop = search.ask()
    _require(isinstance(pop, np.ndarray) and pop.dtype == np.float64, name,
             f"ask() gave {type(pop).__name__} of dtype {getattr(pop, 'dtype', None)}, "
             "not float64")
    _require(pop.shape == shape, name, f"ask() gave shape {pop.shape}, expected {shape}")
    problem = gene_problem(pop)
    _require(problem is None, name, f"ask() gave an invalid genome ({problem})")
    _require(not told or bool(np.all(pop[..., TAU] >= 0)), name,
             "ask() after tell() gave a tau < 0")
    _require(np.array_equal(search.ask(), pop), name, "ask() changed before tell()")
    return pop


def _check_state(search: Search, cls: type[Search], name: str) -> Search:
    state = search.state_dict()
    _require(isinstance(state, dict) and "header" in state, name,
             "state_dict() holds no 'header'")
    for key, value in state.items():
        if key == "header":
            continue
        _require(isinstance(value, np.ndarray) and value.dtype != object, name,
                 f"state_dict()[{key!r}] is {type(value).__name__}, not a numeric array")
    try:
        header = json.loads(str(state["header"]))
    except ValueError:
        header = None
    _require(isinstance(header, dict) and header.get("method") == search.method, name,
             f"the state's header does not name method {search.method!r}")
    copied = {k: (np.array(v) if isinstance(v, np.ndarray) else str(v)) for k, v in state.items()}
    return cls.from_state_dict(copied)


def _refuses(search: Search, fitness: np.ndarray) -> bool:
    try:
        search.tell(fitness)
    except ValueError:
        return True
    return False


def check_search(search: type[Search] | str, config: Config, *, generations: int = 3,
                 seed: int = 7) -> None:
    """Check that ``search`` (a :class:`Search` class or a registered method name) keeps the
    protocol on ``config``'s network (its ``method`` set to the search's); raise
    :class:`SearchCheck` naming what does not."""
    cls = search_class(search) if isinstance(search, str) else search
    name = search if isinstance(search, str) else getattr(cls, "method", cls.__name__)
    if isinstance(search, str) and config.senmp.method != search:
        config = config.with_senmp(method=search)
    spec = NetworkSpec.from_config(config.network)
    one, two = (cls.from_config(config, spec.n, seed) for _ in range(2))
    size = one.population_size
    _require(size == config.senmp.configs, name,
             f"population_size is {size}, the configuration says {config.senmp.configs}")
    shape = (size, spec.n, 6)
    _require((one.generation, one.evaluations) == (0, 0), name,
             "a fresh search has generation or evaluations other than 0")
    for bad in (np.zeros(size + 1), np.full(size, np.nan), np.full(size, -1.0)):
        _require(_refuses(cls.from_config(config, spec.n, seed), bad), name,
                 f"tell() accepted {bad[:1]} x {bad.size} (wrong size, NaN or negative)")
    resumed: Search | None = None
    for g in range(generations):
        pop = _check_ask(one, name, shape, told=g > 0)
        _require(np.array_equal(two.ask(), pop), name,
                 f"two searches from seed {seed} asked differently in generation {g + 1}")
        if resumed is not None:
            _require(np.array_equal(resumed.ask(), pop), name,
                     f"the search restored from its state asked differently in generation "
                     f"{g + 1}")
            resumed.tell(_fitness(g, size))
        one.tell(_fitness(g, size))
        two.tell(_fitness(g, size))
        _require((one.generation, one.evaluations) == (g + 1, (g + 1) * size), name,
                 f"after {g + 1} tell(): generation {one.generation}, evaluations "
                 f"{one.evaluations}, expected {g + 1} and {(g + 1) * size}")
        if g == 0:
            resumed = _check_state(one, cls, name)
            _require((resumed.generation, resumed.evaluations) ==
                     (one.generation, one.evaluations), name,
                     "from_state_dict() lost the generation or evaluation count")
    assert resumed is not None
    _require(np.array_equal(resumed.ask(), one.ask()), name,
             "the search restored from its state asked differently")


__all__ = ["SearchCheck", "check_search"]
