"""Process pools whose workers die with the process that made them.

A worker of a plain ``ProcessPoolExecutor`` outlives a parent killed with SIGKILL: forked
workers hold each other's ends of the pool's pipes, so none of them reads an end of file, and
they keep the caller's stdout and stderr open (a pipeline or a CI step then waits forever).
Every pool of senmp (run, sweep, analysis, bench) is made by :func:`process_pool`: on Linux each
worker asks the kernel to SIGKILL it when its parent dies (``prctl(PR_SET_PDEATHSIG)``);
elsewhere, or where that is not available, a daemon thread in the worker ends it within
:data:`WATCH_SECONDS` of its parent's death.
"""

from __future__ import annotations

import ctypes
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from typing import Any

PR_SET_PDEATHSIG = 1
"""``prctl`` option of Linux: the signal the calling process gets when its parent dies."""
WATCH_SECONDS = 0.5
"""How often the portable watchdog looks for its parent."""


def start_method() -> str:
    """``fork`` on Linux (fast, works from a notebook), ``spawn`` elsewhere."""
    return "fork" if sys.platform.startswith("linux") else "spawn"


def process_pool(workers: int, initializer: Callable[..., object] | None = None,
                 initargs: tuple[Any, ...] = ()) -> ProcessPoolExecutor:
    """A pool of ``workers`` processes, each tied to this process's life, then running
    ``initializer(*initargs)`` as ``ProcessPoolExecutor`` would.

    The kernel's parent-death signal is sent when the *thread* that forked a worker ends, so
    it is used only for a pool made in the main thread, and a forked pool's workers are all
    started here, in the thread that makes it (a later ``submit`` from another thread forks
    nothing); a pool made in another thread relies on the watchdog.
    """
    ctx = multiprocessing.get_context(start_method())
    tied = threading.current_thread() is threading.main_thread()
    pool = ProcessPoolExecutor(max_workers=max(1, workers), mp_context=ctx,
                               initializer=_start_worker,
                               initargs=(os.getpid(), tied, initializer, tuple(initargs)))
    if ctx.get_start_method() == "fork":
        pool.submit(_nothing)  # forks every worker now, from this thread
    return pool


def _nothing() -> None:
    pass


def _start_worker(parent: int, tied: bool, initializer: Callable[..., object] | None,
                  initargs: tuple[Any, ...]) -> None:
    """In a new worker: die with ``parent``, then run the pool's own initializer."""
    if not (tied and _kill_on_parent_death()):
        threading.Thread(target=_watch, args=(parent,), name="senmp-parent-watch",
                         daemon=True).start()
    if _parent_gone(parent):  # it died before the guard was in place
        os._exit(1)
    if initializer is not None:
        initializer(*initargs)


def _kill_on_parent_death() -> bool:
    """Ask Linux for SIGKILL when the parent dies; False where that cannot be had."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return int(libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)) == 0
    except (OSError, AttributeError):  # pragma: no cover - a libc without prctl
        return False


def _parent_gone(parent: int) -> bool:
    """Whether ``parent`` has died: on POSIX an orphan is re-parented, on Windows the parent's
    process handle is signalled."""
    if os.name == "posix":
        return os.getppid() != parent
    process = multiprocessing.parent_process()  # pragma: no cover - Windows
    return process is not None and not process.is_alive()  # pragma: no cover


def _watch(parent: int) -> None:
    """End this worker at once when ``parent`` is gone (the portable fallback)."""
    while not _parent_gone(parent):
        time.sleep(WATCH_SECONDS)
    os._exit(1)


def aside(func: Callable[..., object], *args: Any) -> Callable[[], bool]:
    """Start ``func(*args)`` in a forked child process and return ``wait()``, which waits for
    it and says whether it succeeded.

    For work whose only product is on disk and which the caller would otherwise do itself (the
    parallel compilation of kernels into Numba's cache): the child is silent (its standard
    streams go to ``/dev/null``), ignores Ctrl-C (the caller takes it), dies with its parent
    (Linux) and leaves by ``os._exit``, never running the caller's exit handlers. Where
    ``fork`` is not the start method (:func:`start_method`), or the fork fails, nothing is
    started and ``wait()`` returns False at once: the caller then does the work itself.
    """
    if start_method() != "fork" or threading.current_thread() is not threading.main_thread():
        return lambda: False
    try:
        pid = os.fork()
    except OSError:
        return lambda: False
    if pid == 0:  # pragma: no cover - the child: its coverage is not collected
        code = 1
        try:
            signal.signal(signal.SIGINT, signal.SIG_IGN)
            _kill_on_parent_death()
            null = os.open(os.devnull, os.O_RDWR)
            for fd in (0, 1, 2):
                os.dup2(null, fd)
            sys.stdout = sys.stderr = open(os.devnull, "w")  # noqa: SIM115 - until os._exit
            func(*args)
            code = 0
        finally:
            os._exit(code)

    def wait() -> bool:
        try:
            _, status = os.waitpid(pid, 0)
        except ChildProcessError:
            return False
        return os.waitstatus_to_exitcode(status) == 0

    return wait
