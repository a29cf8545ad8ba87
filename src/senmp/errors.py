"""Errors that the command line reports as one line and a non-zero exit code."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator


class SenmpError(Exception):
    """Base of every error meant for the user: the message is the whole story."""

    exit_code = 2  # bad input; internal errors are any other exception (exit 1)


class ConfigError(SenmpError):
    """A configuration file that cannot be run: names the file, line, element and attribute.

    Formats as ``FILE:LINE: attribute 'X' of <element>: what is wrong (what is allowed)``.
    """

    exit_code = 2

    def __init__(
        self,
        path: str,
        line: int | None,
        message: str,
        *,
        element: str | None = None,
        attribute: str | None = None,
        allowed: str | None = None,
    ) -> None:
        self.path = path
        self.line = line
        self.element = element
        self.attribute = attribute
        self.allowed = allowed
        self.message = message
        where = f"{path}:{line}" if line is not None else path
        subject = ""
        if attribute is not None and element is not None:
            subject = f"attribute '{attribute}' of <{element}>: "
        elif element is not None:
            subject = f"<{element}>: "
        tail = f" ({allowed})" if allowed else ""
        self.detail = f"{subject}{message}{tail}"
        """What is wrong, without the file and line (for a configuration made in memory)."""
        super().__init__(f"{where}: {self.detail}")


class RunError(SenmpError):
    """A run directory that cannot be resumed, read or written."""

    exit_code = 2


_COMMAND_LINE = [False]  # a list, so that forked pool workers inherit the caller's voice


@contextlib.contextmanager
def command_line() -> Iterator[None]:
    """Inside, errors give their remedies as command lines (``senmp resume D``); outside, as
    Python (``Run.resume('D')``): the ``senmp`` command enters this, the Python API does not."""
    before = _COMMAND_LINE[0]
    _COMMAND_LINE[0] = True
    try:
        yield
    finally:
        _COMMAND_LINE[0] = before


def advice(command: str, python: str) -> str:
    """A remedy in the caller's terms: ``command`` under :func:`command_line`, else ``python``."""
    return command if _COMMAND_LINE[0] else python
