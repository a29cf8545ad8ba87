"""A small XML element tree that remembers where every element and attribute stands.

Parsing goes through defusedxml, so entity expansion, external entities and DTD tricks are
refused. Each :class:`Node` knows its line, and the line of each of its attributes, so that a
configuration error can name the exact place in the file.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from xml.etree.ElementTree import ParseError

from defusedxml import DefusedXmlException
from defusedxml.ElementTree import DefusedXMLParser

from senmp.errors import ConfigError


@dataclass
class Node:
    """One XML element: tag, attributes in document order, and source positions."""

    tag: str
    attrs: dict[str, str]
    line: int
    attr_lines: dict[str, int]
    children: list[Node] = field(default_factory=list)
    text: str = ""


class _Builder:
    def __init__(self, raw: bytes) -> None:
        self.raw = raw
        self.parser: DefusedXMLParser | None = None
        self.stack: list[Node] = []
        self.root: Node | None = None

    def _attr_lines(self, start: int, line: int, names: list[str]) -> dict[str, int]:
        end = self.raw.find(b">", start)
        tag_text = self.raw[start : end if end >= 0 else len(self.raw)]
        out = {}
        for name in names:
            m = re.search(rb"[\s]" + re.escape(name.encode()) + rb"\s*=", tag_text)
            out[name] = line + (tag_text[: m.start() + 1].count(b"\n") if m else 0)
        return out

    def start(self, tag: str, attrs: dict[str, str]) -> None:
        assert self.parser is not None
        expat = self.parser.parser
        line, start = expat.CurrentLineNumber, expat.CurrentByteIndex
        node = Node(tag, dict(attrs), line, self._attr_lines(start, line, list(attrs)))
        if self.stack:
            self.stack[-1].children.append(node)
        else:
            self.root = node
        self.stack.append(node)

    def end(self, tag: str) -> None:
        self.stack.pop()

    def data(self, text: str) -> None:
        if self.stack:
            self.stack[-1].text += text

    def close(self) -> Node | None:
        return self.root


def parse_xml(source: str | Path, raw: bytes | None = None) -> Node:
    """Parse an XML file (or ``raw`` bytes labelled ``source``) into a :class:`Node` tree."""
    path = str(source)
    if raw is None:
        try:
            raw = Path(source).read_bytes()
        except OSError as exc:
            raise ConfigError(path, None, f"cannot read file: {exc.strerror}") from None
    builder = _Builder(raw)
    parser = DefusedXMLParser(target=builder, forbid_dtd=True)
    builder.parser = parser
    try:
        parser.feed(raw)
        root = parser.close()
    except ParseError as exc:
        line = exc.position[0] if exc.position else None
        msg = re.sub(r": line \d+, column \d+$", "", str(exc))
        raise ConfigError(path, line, f"malformed XML: {msg}") from None
    except DefusedXmlException as exc:
        line = parser.parser.CurrentLineNumber if parser.parser else None
        raise ConfigError(
            path, line, f"refused XML construct: {type(exc).__name__} "
            "(DTDs and entities are not allowed)",
        ) from None
    if root is None:
        raise ConfigError(path, None, "malformed XML: no root element")
    return root
