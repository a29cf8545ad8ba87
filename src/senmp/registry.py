"""One registry per extension point: built-ins by name, ``register()``, and entry points.

A :class:`Registry` maps names to objects of one kind (a system spec, a search class, …).
Built-ins are given as ``module:object`` strings, imported the first time their name is looked
up, so that listing or checking names imports no implementation. Other packages add entries
through an entry-point group, read only when a name is neither built in nor registered
(:meth:`Registry.names` lists them all); :meth:`Registry.register` adds one in this process.

Whatever a plugin does wrong while it loads — an exception or ``sys.exit`` on import, an object
of the wrong kind — is one :class:`PluginError` naming the entry point, its distribution and what
it did. This module imports only the standard library and :mod:`senmp.errors`: every layer may
use it.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any, Generic, TypeVar

from senmp.errors import SenmpError

T = TypeVar("T")

MESSAGE_CHARS = 200
"""Characters of a third-party exception's message quoted in an error (one short line)."""


class PluginError(SenmpError):
    """A registered or declared extension that cannot be used: one line naming it."""


def failure(exc: BaseException) -> str:
    """``Type: first line of the message`` of what third-party code raised, for one line
    (``SystemExit: 7`` for a ``sys.exit(7)``)."""
    text = str(exc).strip()
    first = text.splitlines()[0] if text else ""
    if len(first) > MESSAGE_CHARS:
        first = first[:MESSAGE_CHARS] + "…"
    return f"{type(exc).__name__}: {first}" if first else type(exc).__name__


def import_ref(ref: str) -> Any:
    """The object a ``module:object`` string names (``ValueError`` for another form); whatever
    the import raises passes through."""
    module, colon, name = ref.partition(":")
    if not colon or not module or not name:
        raise ValueError(f"{ref!r} is not of the form 'module:object'")
    obj: Any = importlib.import_module(module)
    for part in name.split("."):
        obj = getattr(obj, part)
    return obj


def resolve(ref: str | Callable[..., Any], what: str) -> Callable[..., Any]:
    """The callable ``ref`` names (``module:object``), or ``ref`` itself; a failure to import is
    one :class:`PluginError` starting with ``what``."""
    if not isinstance(ref, str):
        return ref
    try:
        return import_ref(ref)  # type: ignore[no-any-return]
    except KeyboardInterrupt:
        raise
    except BaseException as exc:  # a third-party module that fails (or exits) on import
        raise PluginError(f"{what}: cannot load {ref!r} ({failure(exc)})") from None


def _distribution(ep: Any) -> str:
    """`` of distribution 'NAME'`` for an entry point of an installed package, else ``""``."""
    name = getattr(getattr(ep, "dist", None), "name", None)
    return f" of distribution {name!r}" if name else ""


class Registry(Generic[T]):
    """The entries of one extension point: ``kind`` names it in messages, ``group`` is its
    entry-point group, ``builtins`` maps names to objects or ``module:object`` strings.

    ``check(name, obj)`` turns what a name resolves to into the registry's kind (e.g. calls a
    factory) or raises ``TypeError``/``ValueError`` saying what is wrong with it; ``reserved``
    are names no plugin may take.
    """

    def __init__(self, kind: str, group: str, builtins: dict[str, Any],
                 check: Callable[[str, Any], T] | None = None,
                 reserved: tuple[str, ...] = ()) -> None:
        self.kind, self.group = kind, group
        self._builtins = dict(builtins)
        self._check = check
        self._reserved = reserved
        self._registered: dict[str, Any] = {}
        self._loaded: dict[str, T] = {}
        self._failed: dict[str, str] = {}

    # -- adding ------------------------------------------------------------------------------
    def register(self, name: str, obj: Any) -> Any:
        """Make ``obj`` (or the ``module:object`` string naming it) known as ``name`` in this
        process; a built-in name cannot be replaced. Returns ``obj``."""
        if name in self._builtins or name in self._reserved:
            raise SenmpError(f"{name!r} is a built-in {self.kind} of senmp and cannot be replaced")
        self._registered[name] = obj
        self._loaded.pop(name, None)
        self._failed.pop(name, None)
        return obj

    def unregister(self, name: str) -> None:
        """Forget a name registered in this process (tests; a no-op for an unknown name)."""
        self._registered.pop(name, None)
        self._loaded.pop(name, None)
        self._failed.pop(name, None)

    # -- listing -----------------------------------------------------------------------------
    def entry_points(self) -> dict[str, Any]:
        """The entry points of this registry's group, by name."""
        from importlib.metadata import entry_points

        return {ep.name: ep for ep in entry_points(group=self.group)}

    def names(self) -> tuple[str, ...]:
        """Every known name: built in, registered, and declared by an entry point."""
        return tuple(dict.fromkeys((*self._builtins, *self._registered, *self.entry_points())))

    def local_names(self) -> tuple[str, ...]:
        """The names built in or registered in this process (no entry point read)."""
        return tuple(dict.fromkeys((*self._builtins, *self._registered)))

    def is_builtin(self, name: str) -> bool:
        return name in self._builtins

    def __contains__(self, name: object) -> bool:
        return isinstance(name, str) and name in self.names()

    # -- looking up --------------------------------------------------------------------------
    def find(self, name: str) -> T | None:
        """The entry of ``name``, imported the first time; ``None`` if no one declares it.

        A broken entry (its import raises or exits, or it gives the wrong kind of object) is
        one :class:`PluginError`, the same each time it is asked for.
        """
        if name in self._loaded:
            return self._loaded[name]
        if name in self._failed:
            raise PluginError(self._failed[name])
        if name in self._builtins or name in self._registered:
            source = self._builtins if name in self._builtins else self._registered
            obj, where = source[name], f"{self.kind} {name!r}"
            if isinstance(obj, str):
                where += f" = {obj!r}"
            load: Callable[[], Any] = (lambda: import_ref(obj)) if isinstance(obj, str) \
                else (lambda: obj)
        else:
            ep = self.entry_points().get(name)
            if ep is None:
                return None
            where = (f"entry point {ep.name!r} = {ep.value!r} of group {self.group!r}"
                     f"{_distribution(ep)}")
            load = ep.load
        try:
            entry = self._loaded[name] = self._load(name, load, where)
        except PluginError as exc:
            self._failed[name] = str(exc)
            raise
        return entry

    def _load(self, name: str, load: Callable[[], Any], where: str) -> T:
        try:
            obj = load()
        except SenmpError as exc:
            raise PluginError(f"{where}: {exc}") from None
        except KeyboardInterrupt:
            raise
        except BaseException as exc:  # a broken third-party package (sys.exit too): one line
            raise PluginError(f"{where} failed to load ({failure(exc)})") from None
        if self._check is None:
            return obj  # type: ignore[no-any-return]
        try:
            return self._check(name, obj)
        except SenmpError as exc:
            raise PluginError(f"{where}: {exc}") from None
        except (TypeError, ValueError) as exc:
            raise PluginError(f"{where} {exc}") from None
        except KeyboardInterrupt:
            raise
        except BaseException as exc:  # a factory of the plugin's that fails
            raise PluginError(f"{where} failed to load ({failure(exc)})") from None

    def get(self, name: str) -> T:
        """The entry of a known ``name`` (:class:`PluginError` listing the known ones
        otherwise)."""
        entry = self.find(name)
        if entry is None:
            raise PluginError(f"no {self.kind} {name!r} is registered "
                              f"(known: {', '.join(self.names())})")
        return entry
