"""The search methods ``<senmp method>`` can name, and the attributes each adds to ``<senmp>``.

:data:`SEARCHES` is a :class:`~senmp.registry.Registry` of :class:`~senmp.search.base.Search`
classes: the built-ins as ``module:class`` strings, others registered in this process
(``SEARCHES.register(name, cls)``) or declared under the entry-point group ``senmp.searches``.
The configuration reads the method names from it when a file is loaded, and asks the method's
class for its own attributes (``Settings``, a dataclass of :func:`~senmp.config.schema.attribute`
fields) through the registry's lazy import: this module names the searches by string and
imports none of them, so the configuration layer stays below ``senmp.search``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from senmp.config.schema import REQUIRED, Attr, attrs_of
from senmp.registry import Registry

ENTRY_POINT_GROUP = "senmp.searches"
"""The entry-point group third-party packages declare their search methods in."""

PROTOCOL = ("from_config", "from_state_dict", "ask", "tell", "state_dict", "population_size")
"""What a search class provides (``senmp.search.base.Search``)."""


@dataclass(frozen=True)
class NoSettings:
    """The settings of a search that adds no attribute to ``<senmp>``."""


def _search_class(name: str, obj: Any) -> type:
    """``obj`` if it is a search class with a valid ``Settings`` dataclass (else ``TypeError``
    saying what it is)."""
    if not isinstance(obj, type):
        raise TypeError(f"gives {type(obj).__name__}, not a senmp Search class")
    missing = [m for m in PROTOCOL if not hasattr(obj, m)]
    if missing:
        raise TypeError(f"gives class {obj.__name__}, which lacks {', '.join(missing)} "
                        "(not a senmp Search)")
    settings = getattr(obj, "Settings", NoSettings)
    try:
        settings_attrs(settings)
    except ValueError as exc:
        raise TypeError(f"gives class {obj.__name__} whose Settings cannot be read: {exc}") \
            from None
    return obj


SEARCHES: Registry[type] = Registry(
    "search method", ENTRY_POINT_GROUP, {
        "factoredsampling": "senmp.search.senmp:Senmp",
        "ea": "senmp.search.senmp:Senmp",
        "cmaes": "senmp.search.cmaes:CmaEs",
    }, check=_search_class)
"""The search methods by their ``<senmp method>`` value. The XML choices, ``senmp validate``,
the run loop and the checkpoints all read this registry."""

CORE_NAMES = frozenset(("configs", "offsetradius", "offsetsigma", "normalizephase",
                        "normalizefeedback", "normalizetau", "resetactionpotential",
                        "locksigma", "enablenodeoutputlog", "enablenodeactionpotentiallog",
                        "lambda", "method", "seed", "normalizationradius"))
"""The attributes of ``<senmp>`` that belong to the configuration itself; a search may not
declare one of these."""


def settings_attrs(settings: type) -> tuple[Attr, ...]:
    """The attributes a search's ``Settings`` dataclass declares (``ValueError`` if one is not
    declared with ``attribute()``, has no default, or takes a name of the core ``<senmp>``)."""
    attrs = attrs_of(settings)
    for a in attrs:
        if a.name in CORE_NAMES or a.py in ("network", "settings"):
            raise ValueError(f"attribute {a.name!r} is one of <senmp>'s own")
        if a.default is REQUIRED:
            raise ValueError(f"attribute {a.name!r} has no default (files without it must load)")
    return attrs


def settings_class(method: str) -> type:
    """The ``Settings`` dataclass of ``method`` (loads its search class;
    :class:`~senmp.registry.PluginError` for an unknown or broken one)."""
    return getattr(SEARCHES.get(method), "Settings", NoSettings)  # type: ignore[no-any-return]


def method_attrs(method: str) -> tuple[Attr, ...]:
    """The ``<senmp>`` attributes that ``method`` adds."""
    return settings_attrs(settings_class(method))
