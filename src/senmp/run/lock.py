"""One process owns a directory: an exclusive ``fcntl`` lock on ``DIR/.lock``.

The lock is held on an open file descriptor, so the kernel releases it when the process exits,
however it exits (a crash or ``kill -9`` included); the pid written into the file names the
holder in the error that a second process gets.

The file is opened close-on-exec, and a forked child (a pool worker of the run) closes its
inherited copy at once: the lock belongs to the open file, which a child's copy would keep
alive after the owner released it (or after a ``kill -9`` of the owner, had the child
lingered). Closing, never unlocking, in the child leaves the owner's lock in place.
"""

from __future__ import annotations

import fcntl
import os
from pathlib import Path
from types import TracebackType

from senmp.errors import RunError

LOCK_FILE = ".lock"


class DirectoryLock:
    """Exclusive ownership of ``directory`` by this process (re-entrant within the process)."""

    _held: dict[Path, tuple[int, int]] = {}  # resolved directory -> (fd, depth)

    def __init__(self, directory: str | Path) -> None:
        self.directory = Path(directory)
        self._key: Path | None = None

    def acquire(self) -> DirectoryLock:
        """Take the lock, or raise :class:`RunError` naming the process that holds it."""
        key = self.directory.resolve()
        held = self._held.get(key)
        if held is not None:
            self._held[key] = (held[0], held[1] + 1)
            self._key = key
            return self
        path = self.directory / LOCK_FILE
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
        except OSError as exc:
            raise RunError(f"{self.directory}: cannot create the lock file {LOCK_FILE} "
                           f"({exc.strerror})") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _read_pid(fd)
            os.close(fd)
            who = f"process {holder}" if holder else "another process"
            raise RunError(f"{self.directory}: in use by {who} (one process owns a run "
                           f"directory; wait for it to finish or stop it)") from None
        except OSError as exc:
            os.close(fd)
            raise RunError(f"{self.directory}: cannot lock {LOCK_FILE} ({exc.strerror})") from None
        try:
            os.ftruncate(fd, 0)
            os.write(fd, f"{os.getpid()}\n".encode())
        except OSError:  # a full disk must not stop us owning the directory
            pass
        self._held[key] = (fd, 1)
        self._key = key
        return self

    def release(self) -> None:
        """Give the lock up (the last release of this process closes the file)."""
        key, self._key = self._key, None
        if key is None or key not in self._held:
            return
        fd, depth = self._held[key]
        if depth > 1:
            self._held[key] = (fd, depth - 1)
            return
        del self._held[key]
        os.close(fd)

    @property
    def held(self) -> bool:
        return self._key is not None

    def __enter__(self) -> DirectoryLock:
        return self.acquire()

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.release()


def _forget_in_child() -> None:
    """In a forked child: close the inherited lock files (the parent keeps its locks)."""
    for fd, _ in DirectoryLock._held.values():
        try:
            os.close(fd)
        except OSError:
            pass
    DirectoryLock._held.clear()


os.register_at_fork(after_in_child=_forget_in_child)


def _read_pid(fd: int) -> int | None:
    try:
        text = os.pread(fd, 32, 0).decode("ascii", "replace").strip()
    except OSError:
        return None
    return int(text) if text.isdigit() else None
