"""Where the figures, animations and reports go: checked before anything is drawn, written
whole or not at all (``senmp._atomic``), and every failure to write said in one line naming
the path (never a traceback).

A missing parent directory is created, as ``senmp run --out`` creates its run directory.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from senmp._atomic import atomic_path
from senmp.errors import RunError


def _reason(exc: OSError) -> str:
    return exc.strerror or str(exc)


def output_dir(path: str | Path) -> Path:
    """``path`` as a writable directory, created with its parents if missing."""
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise RunError(f"{out}: is a file, where an output directory is expected")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise RunError(f"{out}: cannot create the output directory ({_reason(exc)})") from None
    if not os.access(out, os.W_OK | os.X_OK):
        raise RunError(f"{out}: the output directory is not writable")
    return out


def output_file(path: str | Path) -> Path:
    """``path`` as a file that can be written: not a directory, its directory made ready."""
    out = Path(path)
    if out.is_dir():
        raise RunError(f"{out}: is a directory, where an output file is expected")
    if out.exists() and not os.access(out, os.W_OK):
        raise RunError(f"{out}: the output file is not writable")
    output_dir(out.parent)
    return out


@contextmanager
def writing(path: str | Path) -> Iterator[None]:
    """Say a failed write (disk full, file too large, permission) in one line."""
    try:
        yield
    except OSError as exc:
        raise RunError(f"{exc.filename or path}: cannot write ({_reason(exc)})") from None


@contextmanager
def written(path: str | Path) -> Iterator[Path]:
    """A temporary path to write ``path``'s new content to, renamed onto ``path`` when the
    block ends; a failed write is one line naming ``path`` and leaves the old file as it was."""
    with writing(path), atomic_path(path) as tmp:
        yield tmp
