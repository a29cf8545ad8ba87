"""Where Numba keeps senmp's compiled kernels: a cache directory that is writable.

The kernels are compiled with ``cache=True``. Numba caches next to the source file, else in
``~/.cache``; when the installed tree is read-only and ``HOME`` is not writable (a system-wide
install, a container running as another user) it finds no place and refuses to import the
module. Unless ``NUMBA_CACHE_DIR`` is set, senmp therefore points Numba at the first usable of
``$XDG_CACHE_HOME/senmp/numba`` (default ``~/.cache/senmp/numba``) and
``<tempdir>/senmp-<uid>/numba``. This runs before senmp imports Numba; when Numba was imported
already, its configuration is updated too.
"""

from __future__ import annotations

import os
import stat
import sys
import tempfile
from pathlib import Path


def _user_cache() -> Path | None:
    base = os.environ.get("XDG_CACHE_HOME", "")
    if base and os.path.isabs(base):
        return Path(base) / "senmp" / "numba"
    home = os.path.expanduser("~")
    return None if home == "~" else Path(home) / ".cache" / "senmp" / "numba"


def _temp_cache() -> Path | None:
    uid = os.getuid() if hasattr(os, "getuid") else os.environ.get("USERNAME", "user")
    try:
        return Path(tempfile.gettempdir()) / f"senmp-{uid}" / "numba"
    except OSError:
        return None


def _private(path: Path) -> bool:
    """``path`` is ours alone: owned by this user and writable by no one else (a directory in a
    shared temporary directory that someone else made could feed us compiled code)."""
    if not hasattr(os, "getuid"):
        return True
    st = path.stat()
    return st.st_uid == os.getuid() and not st.st_mode & (stat.S_IWGRP | stat.S_IWOTH)


def _usable(path: Path, *, shared_parent: bool) -> bool:
    """Make ``path`` if needed and say whether files can be written in it."""
    try:
        if shared_parent:
            path.parent.mkdir(mode=0o700, exist_ok=True)
            if not _private(path.parent):
                return False
        path.mkdir(mode=0o700, parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=path):
            pass
    except OSError:
        return False
    return True


def choose_cache_dir() -> str | None:
    """The cache directory senmp gives Numba, or None to leave Numba's own choice."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return None
    user, temp = _user_cache(), _temp_cache()
    if user is not None and _usable(user, shared_parent=False):
        return str(user)
    if temp is not None and _usable(temp, shared_parent=True):
        return str(temp)
    return None


def configure() -> None:
    """Set ``NUMBA_CACHE_DIR`` (and Numba's loaded configuration) when it is unset."""
    path = choose_cache_dir()
    if path is None:
        return
    os.environ["NUMBA_CACHE_DIR"] = path
    config = sys.modules.get("numba.core.config")
    if config is not None:
        config.CACHE_DIR = path  # type: ignore[attr-defined]
