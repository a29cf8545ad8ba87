"""Ctrl-C and SIGTERM for the command line: raised only where stopping is safe.

A ``KeyboardInterrupt`` raised while Numba compiles lands inside LLVM's ctypes callbacks, where
it is swallowed ("Exception ignored on calling ctypes callback", the run goes on to rc 0) or
leaves LLVM half-updated (a segmentation fault). So the handler installed by :func:`handling`
raises at once only when no Numba or llvmlite frame is on the stack and no :func:`deferred`
section is open; otherwise it records the signal and polls every 50 ms (``SIGALRM``) until the
compiler has returned or the section ends, and raises there. SIGTERM raises :class:`Terminated`,
a ``KeyboardInterrupt``, so cleanup runs the same way for both. Forked worker processes ignore
SIGINT (a Ctrl-C at the terminal reaches the whole process group; the parent stops them).
In the ``senmp`` command, ``import senmp`` holds a Ctrl-C from its first line until ``main``
answers it (:func:`hold_if_command`); in any other program importing senmp changes nothing.
"""

from __future__ import annotations

import os
import signal
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from types import FrameType

RETRY_SECONDS = 0.05
_COMPILER_MODULES = ("numba", "llvmlite")


class Terminated(KeyboardInterrupt):
    """SIGTERM, delivered like Ctrl-C so that the same cleanup runs."""


_installed = False
_held = False
_pending: int | None = None
_depth = 0


_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGALRM)
_registered = False


def is_command() -> bool:
    """Whether this process is the ``senmp`` command (its script or ``python -m senmp...``)."""
    argv = getattr(sys, "orig_argv", sys.argv)
    if Path(sys.argv[0]).name == "senmp":
        return True
    for flag, module in zip(argv, argv[1:], strict=False):
        if flag == "-m":
            return module in ("senmp", "senmp.cli")
    return False


def hold_if_command() -> None:
    """For the ``senmp`` command, defer Ctrl-C from its first import until :func:`handling`
    (called first thing by ``import senmp``; does nothing in any other program)."""
    global _held
    if _held or _installed or not is_command():  # a second import of the command module
        return
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        signal.signal(signal.SIGINT, _on_signal)
    _held = True


def release() -> None:
    """End :func:`hold_if_command`; a Ctrl-C that came meanwhile waits for :func:`check`."""
    global _held
    _held = False
    signal.setitimer(signal.ITIMER_REAL, 0)


def check() -> None:
    """Raise a signal that is waiting (outside deferred sections)."""
    if _pending is not None and _depth == 0:
        signal.setitimer(signal.ITIMER_REAL, 0)
        _raise()


@contextmanager
def handling() -> Iterator[None]:
    """Handle SIGINT and SIGTERM as described above while the block runs (also when SIGINT
    was inherited ignored, as in a background job of a script), then restore the handlers."""
    global _installed, _registered, _pending
    previous = [signal.getsignal(s) for s in _SIGNALS]
    signal.signal(signal.SIGINT, _on_signal)
    signal.signal(signal.SIGTERM, _on_signal)
    signal.signal(signal.SIGALRM, _on_retry)
    if not _registered:
        os.register_at_fork(after_in_child=_in_child)
        _registered = True
    _installed = True
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        _installed, _pending = False, None
        for s, handler in zip(_SIGNALS, previous, strict=True):
            signal.signal(s, handler if handler is not None else signal.SIG_DFL)


def exit_code(exc: KeyboardInterrupt) -> int:
    """128 + the signal number: 130 for Ctrl-C, 143 for SIGTERM."""
    return 128 + (signal.SIGTERM if isinstance(exc, Terminated) else signal.SIGINT)


@contextmanager
def deferred() -> Iterator[None]:
    """A section that a signal does not cut: it is raised when the section ends."""
    global _depth
    _depth += 1
    try:
        yield
    finally:
        _depth -= 1
    if _depth == 0 and _pending is not None:
        signal.setitimer(signal.ITIMER_REAL, 0)
        _raise()


def _in_compiler(frame: FrameType | None) -> bool:
    while frame is not None:
        name = frame.f_globals.get("__name__", "")
        if isinstance(name, str) and name.split(".")[0] in _COMPILER_MODULES:
            return True
        frame = frame.f_back
    return False


def _must_wait(frame: FrameType | None) -> bool:
    return _held or _depth > 0 or _in_compiler(frame)


def _on_signal(signum: int, frame: FrameType | None) -> None:
    global _pending
    if _pending is None or signum == signal.SIGTERM:
        _pending = signum
    if _must_wait(frame):
        if signal.getsignal(signal.SIGALRM) is _on_retry:
            signal.setitimer(signal.ITIMER_REAL, RETRY_SECONDS)
        return
    _raise()


def _on_retry(signum: int, frame: FrameType | None) -> None:
    if _pending is None:
        return
    if _must_wait(frame):
        signal.setitimer(signal.ITIMER_REAL, RETRY_SECONDS)
        return
    _raise()


def _raise() -> None:
    global _pending
    signum, _pending = _pending, None
    raise Terminated() if signum == signal.SIGTERM else KeyboardInterrupt()


def _in_child() -> None:
    if _installed:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        signal.signal(signal.SIGALRM, signal.SIG_DFL)
