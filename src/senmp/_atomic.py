"""Output files written whole or not at all.

Every figure, animation, report, table and summary senmp writes goes to a temporary file in
the target's directory and is renamed over the target once it is complete (and flushed to
disk), so a failed write — a full disk, a file-size limit, an exception, Ctrl-C — leaves the
previous file as it was and never an empty or cut one; the temporary file is removed.
"""

from __future__ import annotations

import os
import secrets
import stat
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from senmp.errors import RunError

__all__ = ["atomic_path", "atomic_write_bytes", "atomic_write_text", "temp_name"]


def temp_name(path: Path) -> Path:
    """A fresh hidden name beside ``path`` that keeps its suffix (``.fig.png.<hex>.tmp.png``),
    so a writer that picks its format by suffix (Pillow, ffmpeg) picks the target's."""
    return path.parent / f".{path.name}.{secrets.token_hex(6)}.tmp{path.suffix}"


def _create_temp(target: Path) -> Path:
    """A new, empty, exclusive file beside ``target``, mode 0o666 less the umask."""
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_CLOEXEC
    while True:
        tmp = temp_name(target)
        try:
            os.close(os.open(tmp, flags, 0o666))
            return tmp
        except FileExistsError:  # pragma: no cover - 48 random bits
            continue


def _fsync(path: Path, flags: int) -> None:
    fd = os.open(path, flags)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _commit(tmp: Path, target: Path, fsync: bool) -> None:
    """Give ``tmp`` the permissions of the file it replaces, flush it and rename it over
    ``target`` (then flush the directory entry). A symbolic link at ``target`` is replaced,
    never written through: an output path inside a directory someone else made cannot lead
    the write out of it."""
    try:
        old = os.lstat(target)
    except FileNotFoundError:
        pass
    else:
        if stat.S_ISREG(old.st_mode):
            os.chmod(tmp, stat.S_IMODE(old.st_mode))
    if fsync:
        _fsync(tmp, os.O_RDONLY)
    os.replace(tmp, target)
    if fsync:
        try:
            _fsync(target.parent, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
        except OSError:  # pragma: no cover - a file system without directory fsync
            pass


@contextmanager
def atomic_path(path: str | Path, *, fsync: bool = True) -> Iterator[Path]:
    """A temporary path beside ``path`` for a writer that opens a file by name (Matplotlib,
    Pillow, imageio): renamed onto ``path`` when the block ends, removed if it raises.

    A failed write (an ``OSError`` in the block or in the rename) is a one-line
    :class:`~senmp.errors.RunError` naming ``path``: ``PATH: cannot write (reason)``.
    """
    target = Path(path)
    try:
        tmp = _create_temp(target)
    except OSError as exc:
        raise _failed(path, exc) from None
    try:
        yield tmp
        _commit(tmp, target, fsync)
    except BaseException as exc:
        try:
            tmp.unlink(missing_ok=True)
        except OSError:  # pragma: no cover - the directory itself went away
            pass
        if isinstance(exc, OSError):
            raise _failed(path, exc) from None
        raise


def _failed(path: str | Path, exc: OSError) -> RunError:
    return RunError(f"{path}: cannot write ({exc.strerror or exc})")


def atomic_write_bytes(path: str | Path, data: bytes, *, fsync: bool = True) -> None:
    """Write ``data`` to ``path``: readers see the old file or the new one, never a part
    (a failed write as in :func:`atomic_path`)."""
    with atomic_path(path, fsync=fsync) as tmp, open(tmp, "wb") as fh:
        fh.write(data)


def atomic_write_text(path: str | Path, text: str, *, fsync: bool = True) -> None:
    """Write ``text`` to ``path`` as UTF-8 (``\\n`` line ends kept), like
    :func:`atomic_write_bytes`."""
    atomic_write_bytes(path, text.encode("utf-8"), fsync=fsync)
