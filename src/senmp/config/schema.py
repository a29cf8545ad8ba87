"""Typed reading of XML attributes: one :class:`Attr` per attribute, with its type and range."""

from __future__ import annotations

import math
import re
import unicodedata
from collections.abc import Sequence
from dataclasses import MISSING, dataclass, field, fields, is_dataclass
from typing import Any

from senmp.config.xmltree import Node
from senmp.errors import ConfigError, SenmpError

REQUIRED = object()
SHOWN_CHARS = 40
"""Characters of a value quoted in an error message; the rest is cut (one short line)."""
MAX_DIGITS = 30
"""Digits an integer may have: beyond every bound of the schema, refused before ``int()``."""
_INT = re.compile(r"[+-]?[0-9]+")
_FLOAT = re.compile(r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")


def shown(text: str) -> str:
    """``text`` for an error message: control characters and line breaks escaped, at most
    :data:`SHOWN_CHARS` characters (then ``…``), so that the message stays one short line."""
    cut = text[:SHOWN_CHARS]
    out = "".join(c if c.isprintable() else c.encode("unicode_escape").decode("ascii")
                  for c in cut)
    return out + ("…" if len(text) > SHOWN_CHARS else "")


def quoted(text: str) -> str:
    """``'text'`` as :func:`shown` cuts it."""
    return f"'{shown(text)}'"


LISTED = 6
"""Items an error message lists at most (the first ones, ``…``, the last and the count)."""
SYSTEMS_LISTED = 12
"""System elements an error message lists at most (the built-in ones and a few plugins')."""


def listing(items: Sequence[str], most: int = LISTED) -> str:
    """``items`` joined by commas for a message, at most ``most`` of them: a list of 20,000
    layer ids is ``'0', '1', '2', '3', '4', …, '19999' (20000 in all)``, still one short line."""
    if len(items) <= most:
        return ", ".join(items)
    return f"{', '.join(items[:most - 1])}, …, {items[-1]} ({len(items)} in all)"


def comma_items(text: str, what: str = "", sep: str = ",") -> list[str]:
    """The items of a list given on the command line, e.g. ``--generations 100,300``, each
    stripped; an empty item (``,5,``, ``1,,2``, a blank list) is refused, never skipped.
    ``what`` names the list at the start of the message."""
    items = [p.strip() for p in text.split(sep)]
    empty = next((i for i, p in enumerate(items) if not p), None)
    if empty is None:
        return items
    head = f"{what} {quoted(text)}" if what else quoted(text)
    if len(items) == 1:
        raise SenmpError(f"{head}: the list is empty")
    between = {",": "commas", "/": "slashes"}.get(sep, repr(sep))
    raise SenmpError(f"{head}: item {empty + 1} of {len(items)} is empty (items are separated "
                     f"by single {between})")
    return items


def text_problem(text: str) -> str | None:
    """Why ``text`` cannot be a text attribute, or ``None``.

    Text attributes (layer ids, the world path, the host) are kept exactly as written, and
    :func:`~senmp.config.loader.config_to_xml` writes them back exactly: quotes, ``&``, ``<``,
    ``>`` and any non-ASCII character round-trip. Control characters (tabs, line breaks) are
    refused, and so is whitespace at either end, which XML attribute normalisation and the
    reading of lists would not keep.
    """
    bad = next((c for c in text if unicodedata.category(c) == "Cc"), None)
    if bad is not None:
        return f"{quoted(text)} contains the control character U+{ord(bad):04X}"
    if text != text.strip():
        return f"{quoted(text)} has whitespace at its start or end"
    return None


@dataclass(frozen=True)
class Attr:
    """An XML attribute: its name, type, default and the values it may take.

    ``kind`` is one of ``bool``, ``int``, ``float``, ``str``, ``choice``, ``intlist``,
    ``strlist``, ``choicelist``. ``low``/``high`` bound numbers (``low_open`` makes the lower
    bound strict). ``field`` is the Python name when it differs from the XML name.
    """

    name: str
    kind: str
    default: Any = REQUIRED
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    choices: tuple[str, ...] = ()
    field: str | None = None
    doc: str = ""

    @property
    def py(self) -> str:
        return self.field or self.name

    def allowed(self) -> str:
        if self.kind == "bool":
            return "allowed: 'true' or 'false'"
        if self.kind in ("choice", "choicelist"):
            opts = ", ".join(f"'{c}'" for c in self.choices)
            return f"allowed: {opts}" + (", comma-separated" if self.kind == "choicelist" else "")
        if self.kind in ("int", "float", "intlist"):
            what = {"int": "an integer", "float": "a number", "intlist": "comma-separated integers"}
            parts = [what[self.kind]]
            if self.low is not None:
                parts.append(f"{'>' if self.low_open else '>='} {_num(self.low)}")
            if self.high is not None:
                parts.append(("and " if self.low is not None else "") + f"<= {_num(self.high)}")
            return "allowed: " + " ".join(parts)
        if self.kind == "strlist":
            return "allowed: comma-separated names"
        return "allowed: text"

    def parse(self, text: str) -> Any:
        """Return the typed value of ``text``, or raise ``ValueError`` with what is wrong."""
        if self.kind == "str":
            problem = text_problem(text)
            if problem is not None:
                raise ValueError(problem)
            return text
        s = text.strip()
        if self.kind == "bool":
            if s not in ("true", "false"):
                raise ValueError(f"{quoted(text)} is not a boolean")
            return s == "true"
        if self.kind == "int":
            return self._range(_int(s))
        if self.kind == "float":
            return self._range(_float(s))
        if self.kind == "choice":
            if s not in self.choices:
                raise ValueError(f"{quoted(text)} is not a known value")
            return s
        items = [p.strip() for p in s.split(",")]
        if not s or any(not p for p in items):
            raise ValueError(f"{quoted(text)} has an empty item")
        if self.kind == "intlist":
            return tuple(self._range(_int(p)) for p in items)
        if self.kind == "choicelist":
            bad = [p for p in items if p not in self.choices]
            if bad:
                raise ValueError(f"{quoted(bad[0])} is not a known value")
        for p in items:
            problem = text_problem(p)
            if problem is not None:
                raise ValueError(problem)
        return tuple(items)

    def format(self, value: Any) -> str:
        """The XML text of a typed value (inverse of :meth:`parse`)."""
        if self.kind == "bool":
            return "true" if value else "false"
        if self.kind in ("intlist", "strlist", "choicelist"):
            return ",".join(str(v) for v in value)
        if self.kind == "float":
            return repr(float(value))
        return str(value)

    def _range(self, v: float) -> Any:
        if self.low is not None and (v < self.low or (self.low_open and v == self.low)):
            raise ValueError(f"{_num(v)} is too small")
        if self.high is not None and v > self.high:
            raise ValueError(f"{_num(v)} is too large")
        return v


def _int(s: str) -> int:
    """A plain ASCII decimal integer with an optional sign (``int()`` alone would also take
    ``'1_000'`` and other scripts' digits)."""
    if not _INT.fullmatch(s):
        raise ValueError(f"{quoted(s)} is not an integer")
    if len(s.lstrip("+-")) > MAX_DIGITS:
        raise ValueError(f"{quoted(s)} is too {'small' if s.startswith('-') else 'large'}")
    return int(s)


def _float(s: str) -> float:
    """A plain ASCII decimal number such as ``-1.5e-3`` (``float()`` alone would also take
    ``'nan'``, ``'infinity'``, ``'1_0'`` and other scripts' digits)."""
    if s.lstrip("+-").lower() in ("nan", "inf", "infinity"):
        raise ValueError(f"{quoted(s)} is not a finite number")
    if not _FLOAT.fullmatch(s):
        raise ValueError(f"{quoted(s)} is not a number")
    v = float(s)
    if not math.isfinite(v):
        raise ValueError(f"{quoted(s)} is not a finite number")
    return v


def _num(v: float) -> str:
    """A bound or value as the files write it: ``24``, ``0.05``, ``1e+200``."""
    return str(int(v)) if float(v).is_integer() and abs(v) < 1e15 else repr(float(v))


def read_attrs(node: Node, schema: tuple[Attr, ...], path: str) -> dict[str, Any]:
    """Typed values of ``node``'s attributes by Python name, defaults filled in.

    Unknown attributes, missing required ones and bad values raise :class:`ConfigError`.
    """
    by_name = {a.name: a for a in schema}
    for name in node.attrs:
        if name not in by_name:
            known = ", ".join(a.name for a in schema)
            raise ConfigError(
                path, node.attr_lines.get(name, node.line), "unknown attribute",
                element=shown(node.tag), attribute=shown(name), allowed=f"known: {known}",
            )
    out: dict[str, Any] = {}
    for a in schema:
        if a.name in node.attrs:
            try:
                out[a.py] = a.parse(node.attrs[a.name])
            except ValueError as exc:
                raise ConfigError(
                    path, node.attr_lines.get(a.name, node.line), str(exc),
                    element=node.tag, attribute=a.name, allowed=a.allowed(),
                ) from None
        elif a.default is REQUIRED:
            raise ConfigError(
                path, node.line, "missing", element=node.tag, attribute=a.name, allowed=a.allowed()
            )
        else:
            out[a.py] = a.default
    return out


ATTR_KEY = "senmp_attr"
"""The key of a dataclass field's metadata that holds its XML attribute (:func:`attribute`)."""


def attribute(kind: str, default: Any = REQUIRED, *, xml: str | None = None,
              **options: Any) -> Any:
    """A dataclass field that is also an XML attribute: the dataclass is declared once and its
    :class:`Attr` table is read from it (:func:`attrs_of`). ``xml`` is the attribute's name when
    it differs from the field's; ``options`` are :class:`Attr`'s (``low``, ``high``,
    ``choices``, ``doc``, …)."""
    meta = {ATTR_KEY: {"kind": kind, "xml": xml, **options}}
    if default is REQUIRED:
        return field(metadata=meta)
    return field(default=default, metadata=meta)


def attrs_of(cls: type) -> tuple[Attr, ...]:
    """The :class:`Attr` table of a dataclass declared with :func:`attribute` fields
    (``ValueError`` for a field declared otherwise)."""
    if not (isinstance(cls, type) and is_dataclass(cls)):
        raise ValueError(f"{getattr(cls, '__name__', cls)!r} is not a dataclass")
    out = []
    for f in fields(cls):
        meta = f.metadata.get(ATTR_KEY)
        if meta is None:
            raise ValueError(f"field {f.name!r} of {cls.__name__} is not declared with "
                             "senmp.config.schema.attribute()")
        options = dict(meta)
        kind, xml = options.pop("kind"), options.pop("xml") or f.name
        default = REQUIRED if f.default is MISSING else f.default
        out.append(Attr(xml, kind, default, field=None if xml == f.name else f.name, **options))
    return tuple(out)


class AttrProblem(ValueError):
    """A value that parses but cannot run with the rest of the element: raised by an
    extension's check naming the attribute, turned into one ``file:line`` error."""

    def __init__(self, attribute: str, message: str, allowed: str = "") -> None:
        super().__init__(message)
        self.attribute, self.allowed = attribute, allowed


def attr_error(
    node: Node, path: str, attribute: str, message: str, allowed: str = ""
) -> ConfigError:
    """A :class:`ConfigError` pointing at ``attribute`` of ``node``."""
    return ConfigError(
        path, node.attr_lines.get(attribute, node.line), message,
        element=node.tag, attribute=attribute, allowed=allowed or None,
    )
