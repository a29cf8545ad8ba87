"""One process owns a directory: exclusive ``flock`` locks on the directory and on ``DIR/.lock``.

The locks are held on open file descriptors, so the kernel releases them when the process
exits, however it exits (a crash or ``kill -9`` included); the pid written into ``.lock`` names
the holder in the error that a second process gets. The lock on the directory itself is what
keeps a second owner out even when ``.lock`` is deleted under a running owner (``rm D/.lock``
cannot remove it); the lock on ``.lock`` keeps filesystems that cannot lock a directory (NFS)
covered. :meth:`DirectoryLock.verify` tells an owner whether the directory and ``.lock`` at
its path are still the ones it locked: an owner never re-creates a lock file it lost.

Readers ask :func:`owner_alive`, which probes with a shared lock given back at once (``flock``
locks belong to an open file, not to a process, so the probe never touches an owner's lock,
not even the owner's own in the same process); an owner taking a lock while a probe holds it
retries for a moment.

The files are opened close-on-exec, and a forked child (a pool worker of the run) closes its
inherited copies at once: the lock belongs to the open file, which a child's copy would keep
alive after the owner released it (or after a ``kill -9`` of the owner, had the child
lingered). Closing, never unlocking, in the child leaves the owner's lock in place.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import time
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType

from senmp.errors import RunError

LOCK_FILE = ".lock"
_PROBE_GRACE = 0.25  # seconds an owner retries a lock that a reader's probe may hold


@dataclass
class _Held:
    lock_fd: int
    dir_fd: int
    depth: int


class DirectoryLock:
    """Exclusive ownership of ``directory`` by this process (re-entrant within the process)."""

    _held: dict[Path, _Held] = {}  # resolved directory -> its open, locked files

    def __init__(self, directory: str | Path) -> None:
        self.directory = Path(directory)
        self._key: Path | None = None

    def acquire(self) -> DirectoryLock:
        """Take the lock, or raise :class:`RunError` naming the process that holds it."""
        key = self.directory.resolve()
        held = self._held.get(key)
        if held is not None:
            held.depth += 1
            self._key = key
            return self
        try:
            dir_fd = os.open(key, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
        except OSError as exc:
            raise RunError(f"{self.directory}: cannot open the directory "
                           f"({exc.strerror})") from None
        try:
            lock_fd = self._lock(dir_fd)
        except BaseException:
            os.close(dir_fd)
            raise
        self._held[key] = _Held(lock_fd, dir_fd, 1)
        self._key = key
        return self

    def _lock(self, dir_fd: int) -> int:
        """Lock the directory, then ``.lock`` (created if missing): the open ``.lock``."""
        try:
            locked = _flock_or_busy(dir_fd)
        except OSError:  # a filesystem that cannot lock a directory: .lock alone
            locked = True
        if not locked:
            raise self._in_use(_pid_in(self.directory / LOCK_FILE))
        path = self.directory / LOCK_FILE
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
        except OSError as exc:
            raise RunError(f"{self.directory}: cannot create the lock file {LOCK_FILE} "
                           f"({exc.strerror})") from None
        try:
            if not _flock_or_busy(fd):
                raise self._in_use(_read_pid(fd))
        except OSError as exc:
            os.close(fd)
            raise RunError(f"{self.directory}: cannot lock {LOCK_FILE} ({exc.strerror})") from None
        except BaseException:
            os.close(fd)
            raise
        try:
            os.ftruncate(fd, 0)
            os.write(fd, f"{os.getpid()}\n".encode())
        except OSError:  # a full disk must not stop us owning the directory
            pass
        return fd

    def _in_use(self, holder: int | None) -> RunError:
        who = f"process {holder}" if holder else "another process"
        return RunError(f"{self.directory}: in use by {who} (one process owns a run "
                        f"directory; wait for it to finish or stop it)")

    def verify(self) -> None:
        """Raise :class:`RunError` unless the directory and its ``.lock`` are still the ones
        this process locked (not removed, moved or replaced); a few ``stat`` calls."""
        key = self._key
        if key is None or key not in self._held:
            raise RunError(f"{self.directory}: not owned by this process")
        held = self._held[key]
        if not _same_file(held.dir_fd, key):
            raise RunError(f"{self.directory}: the directory was moved or removed while this "
                           f"process owned it")
        if not _same_file(held.lock_fd, key / LOCK_FILE):
            raise RunError(f"{self.directory / LOCK_FILE}: the lock file was removed or "
                           f"replaced while this process owned the directory (it is never "
                           f"re-created under a running owner)")

    def release(self) -> None:
        """Give the lock up (the last release of this process closes the files)."""
        key, self._key = self._key, None
        if key is None or key not in self._held:
            return
        held = self._held[key]
        if held.depth > 1:
            held.depth -= 1
            return
        del self._held[key]
        os.close(held.lock_fd)
        os.close(held.dir_fd)

    @property
    def held(self) -> bool:
        return self._key is not None

    def __enter__(self) -> DirectoryLock:
        return self.acquire()

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.release()


def owner_alive(directory: str | Path) -> bool:
    """Whether a process (this one included) owns ``directory`` now.

    The probe takes a shared lock on the directory and on ``.lock`` without waiting and gives
    each back at once; it creates nothing. A directory that cannot be probed (permissions)
    counts as not owned.
    """
    path = Path(directory)
    with contextlib.suppress(OSError):
        if path.resolve() in DirectoryLock._held:
            return True
    for target, flags in ((path, os.O_RDONLY | os.O_DIRECTORY), (path / LOCK_FILE, os.O_RDONLY)):
        try:
            fd = os.open(target, flags | os.O_CLOEXEC)
        except OSError:
            continue
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            return True
        except OSError:
            pass
        finally:
            os.close(fd)  # gives back the shared lock, if taken
    return False


def _flock_or_busy(fd: int) -> bool:
    """Lock ``fd`` exclusively: False if another holds it (after the grace a probe may need)."""
    deadline = time.monotonic() + _PROBE_GRACE
    while True:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return True
        except BlockingIOError:
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.01)


def _same_file(fd: int, path: Path) -> bool:
    """Whether ``path`` still names the file open as ``fd``."""
    try:
        st = os.stat(path)
    except OSError:
        return False
    own = os.fstat(fd)
    return (st.st_dev, st.st_ino) == (own.st_dev, own.st_ino)


def _forget_in_child() -> None:
    """In a forked child: close the inherited lock files (the parent keeps its locks)."""
    for held in DirectoryLock._held.values():
        for fd in (held.lock_fd, held.dir_fd):
            try:
                os.close(fd)
            except OSError:
                pass
    DirectoryLock._held.clear()


os.register_at_fork(after_in_child=_forget_in_child)


def _pid_in(path: Path) -> int | None:
    """The pid written in the lock file at ``path`` (None if none can be read)."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_CLOEXEC)
    except OSError:
        return None
    try:
        return _read_pid(fd)
    finally:
        os.close(fd)


def _read_pid(fd: int) -> int | None:
    try:
        text = os.pread(fd, 32, 0).decode("ascii", "replace").strip()
    except OSError:
        return None
    return int(text) if text.isdigit() else None
