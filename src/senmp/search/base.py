"""What every search method provides to the run loop, and how a method is found by name.

A search proposes an ensemble ``(N, n, 6)`` (``ask``), learns its fitness (``tell``) and can be
written down and restored exactly (``state_dict`` / ``from_state_dict``): arrays plus one JSON
header, no pickle. The run loop drives any :class:`Search`; the ``method`` attribute of
``<senmp>`` picks one by its name in :data:`SEARCHES` (``senmp.config.searches``: built-ins,
``SEARCHES.register(name, cls)`` and the entry-point group ``senmp.searches``).
"""

from __future__ import annotations

import json
from abc import ABC, abstractmethod
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from senmp.config.searches import SEARCHES, NoSettings
from senmp.errors import RunError, SenmpError
from senmp.model.network import NetworkSpec
from senmp.registry import PluginError

if TYPE_CHECKING:
    from senmp.config.types import Config


def method_names() -> tuple[str, ...]:
    """Every search method a file may name: built in, registered, and from entry points."""
    return SEARCHES.names()


SELECTIONS: tuple[str, ...] = ("proportional", "rank", "boltzmann", "exprank")
"""The ``<senmp selection>`` values, each a shape of factored sampling's π
(:func:`senmp.search.operators.selection_probabilities`)."""


def network_size(config: Config, n_neurons: int | None = None) -> int:
    """The neurons of ``config``'s network; ``n_neurons``, when given, must be that number."""
    n = NetworkSpec.from_config(config.network).n
    if n_neurons is not None and n_neurons != n:
        raise ValueError(f"the configured network has {n} neurons, not {n_neurons}")
    return n


class Search(ABC):
    """One search method: ``ask()`` the ensemble to evaluate, ``tell(fitness)`` its fitness.

    ``generation`` counts the generations told so far (0 before the first ``tell``) and
    ``evaluations`` the networks told. Fitness is maximised, finite and >= 0.

    ``Settings`` is the frozen dataclass of the attributes the method adds to ``<senmp>``
    (fields declared with :func:`senmp.config.schema.attribute`, each with a default); the
    loaded file's values are ``config.senmp.settings``.
    """

    method: str
    generation: int
    evaluations: int
    Settings: ClassVar[type] = NoSettings

    @classmethod
    def check_config(cls, config: Config) -> None:
        """Refuse settings that cannot run with the rest of ``config``: raise
        :class:`senmp.config.schema.AttrProblem` naming the attribute (none by default)."""
        return None

    def state_problem(self, config: Config) -> str | None:
        """Why this restored search does not fit ``config`` (checked on resume), or ``None``."""
        return None

    @classmethod
    @abstractmethod
    def from_config(cls, config: Config, n_neurons: int | None = None,
                    seed: int | None = None,
                    initial_population: np.ndarray | None = None) -> Search:
        """A fresh search for ``config``, every random draw from ``seed``'s search stream
        (``n_neurons`` defaults to the configured network's size; ``seed`` None: fresh
        entropy)."""

    @property
    @abstractmethod
    def population_size(self) -> int:
        """N, the networks of each ``ask()``."""

    @abstractmethod
    def ask(self) -> np.ndarray:
        """The ensemble to evaluate next, ``(N, n, 6)`` float64 (a copy; the same until told)."""

    @abstractmethod
    def tell(self, fitness: np.ndarray) -> None:
        """The fitness ``(N,)`` of the ensemble last asked; moves to the next generation."""

    @abstractmethod
    def state_dict(self) -> dict[str, Any]:
        """Everything needed to continue exactly: ``{"header": JSON text, name: ndarray, …}``;
        the header names the ``method``."""

    @classmethod
    @abstractmethod
    def from_state_dict(cls, state: dict[str, Any]) -> Search:
        """The search that :meth:`state_dict` wrote down, continuing exactly where it was."""


def checked_fitness(fitness: np.ndarray, size: int) -> np.ndarray:
    """``fitness`` as float64 ``(size,)``, finite and >= 0, else ``ValueError``."""
    f = np.asarray(fitness, dtype=np.float64)
    if f.shape != (size,):
        raise ValueError(f"expected {size} fitness values, got shape {f.shape}")
    if not np.all(np.isfinite(f)) or np.any(f < 0):
        raise ValueError("fitness must be finite and non-negative")
    return f


def search_class(method: str) -> type[Search]:
    """The :class:`Search` class registered for ``method`` (``ValueError`` for an unknown
    method, :class:`~senmp.registry.PluginError` for one whose plugin is broken)."""
    cls = SEARCHES.find(method)
    if cls is None:
        raise ValueError(f"unknown method {method!r} (known: {', '.join(SEARCHES.names())})")
    if not issubclass(cls, Search):
        raise PluginError(f"search method {method!r}: {cls.__name__} is not a "
                          "senmp.search.base.Search")
    return cls


def make_search(config: Config, spec: NetworkSpec, seed: int,
                initial_population: np.ndarray | None = None) -> Search:
    """The search of ``config``'s ``method`` for networks of ``spec``, seeded by ``seed``."""
    cls = search_class(config.senmp.method)
    return cls.from_config(config, spec.n, seed, initial_population)


def restore_search(state: dict[str, Any], where: str = "checkpoint",
                   method: str | None = None) -> Search:
    """The search a checkpoint holds, by the method named in its header (which must be
    ``method`` when given: the run's configuration).

    A damaged or foreign state is one :class:`RunError` naming ``where``.
    """
    try:
        header = json.loads(str(state["header"]))
        found = header["method"] if isinstance(header, dict) else None
        if not isinstance(found, str) or found not in SEARCHES.names():
            raise ValueError(f"unknown search method {found!r}")
        if method is not None and found != method:
            raise RunError(f"the checkpoint holds a search of method={found!r}, the "
                           f"configuration says method={method!r}")
        return search_class(found).from_state_dict(state)
    except SenmpError as exc:
        raise RunError(f"{where}: {exc}") from None
    except Exception as exc:  # any damage: missing keys, wrong shapes or types
        raise RunError(f"{where}: the search state cannot be restored "
                       f"({type(exc).__name__}: {exc})") from None
