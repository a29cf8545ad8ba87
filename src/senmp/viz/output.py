"""Where the figures, animations and reports go: checked before anything is drawn, written
whole or not at all (``senmp._atomic``), and every failure to write said in one line naming
the path (never a traceback).

A missing parent directory is created, as ``senmp run --out`` creates its run directory.
"""

from __future__ import annotations

import os
from pathlib import Path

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

