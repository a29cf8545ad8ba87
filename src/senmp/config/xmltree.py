"""A small XML element tree that remembers where every element and attribute stands.

Parsing goes through defusedxml, so entity expansion, external entities and DTD tricks are
refused. Each :class:`Node` knows its line, and the line of each of its attributes, so that a
configuration error can name the exact place in the file.
"""

from __future__ import annotations

import os
import re
import stat
from dataclasses import dataclass, field
from pathlib import Path
from xml.etree.ElementTree import ParseError

from defusedxml import DefusedXmlException
from defusedxml.ElementTree import DefusedXMLParser

from senmp.errors import ConfigError

MAX_FILE_BYTES = 16 * 1024 * 1024
"""Largest configuration file read (the thesis files are about 2 kB)."""
_ATTRIBUTE = re.compile(rb"""\s*([^\s=/>]+)\s*=\s*(?:"[^"]*"|'[^']*')""")
_TAG_NAME = re.compile(rb"<[^\s/>]+")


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
        """The line of each attribute of the start tag at byte ``start``, in one pass.

        The parser reports attributes in document order, so the k-th ``name='value'`` of the
        tag text is ``names[k]``; each attribute's line is the tag's line plus the line breaks
        before it. (An attribute that cannot be matched falls back to the tag's line.)
        """
        out = dict.fromkeys(names, line)
        m = _TAG_NAME.match(self.raw, start)
        if m is None:
            return out
        pos, current = m.end(), line
        for name in names:
            a = _ATTRIBUTE.match(self.raw, pos)
            if a is None:
                break
            current += self.raw.count(b"\n", pos, a.start(1))
            out[name] = current
            current += self.raw.count(b"\n", a.start(1), a.end())
            pos = a.end()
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


def read_bounded(path: str) -> bytes:
    """The bytes of the file ``path``, at most :data:`MAX_FILE_BYTES` + 1 of them.

    A pipe is read too (``senmp validate <(...)``, ``/dev/stdin``). A missing or unreadable
    file, a directory, a device such as ``/dev/zero`` or a socket is a :class:`ConfigError`
    naming the path; nothing beyond the limit is read.
    """
    try:
        info = os.stat(path)
        if not (stat.S_ISREG(info.st_mode) or stat.S_ISFIFO(info.st_mode)):
            what = "a directory" if stat.S_ISDIR(info.st_mode) else "a device or socket"
            raise ConfigError(path, None, f"cannot read file: it is {what}, not a regular file")
        with open(path, "rb") as fh:
            raw = fh.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise ConfigError(path, None, f"cannot read file: {exc.strerror or exc}") from None
    return raw


def parse_xml(source: str | Path, raw: bytes | None = None) -> Node:
    """Parse an XML file (or ``raw`` bytes labelled ``source``) into a :class:`Node` tree."""
    path = str(source)
    raw = read_bounded(path) if raw is None else raw
    if len(raw) > MAX_FILE_BYTES:
        raise ConfigError(path, None, f"larger than {MAX_FILE_BYTES // 2**20} MiB, too large "
                          "for a configuration")
    builder = _Builder(raw)
    parser = DefusedXMLParser(target=builder, forbid_dtd=True)
    builder.parser = parser
    try:
        parser.feed(raw)
        root = parser.close()
    except ParseError as exc:
        line: int | None = exc.position[0] if exc.position else None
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
