"""`kill -9` of a process with workers (run, sweep, analysis, bench) takes its workers with it:
none is left behind holding the caller's stdout and stderr (a pipeline would never end)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
XOR = ROOT / "examples/thesis/xor.xml"  # stopifoptimal='false': runs until killed

pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").exists(),
                                reason="finds the workers in /proc")


def _env() -> dict[str, str]:
    import senmp

    return dict(os.environ, PYTHONPATH=str(Path(senmp.__file__).parents[1]))


def _ppid_and_state(pid: int) -> tuple[int, str] | None:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = stat.rpartition(")")[2].split()
    return int(fields[1]), fields[0]


def _alive(pid: int) -> bool:
    """The process exists and is not a zombie waiting for whoever adopted it."""
    info = _ppid_and_state(pid)
    return info is not None and info[1] != "Z"


def _descendants(pid: int) -> list[int]:
    """Every live process below ``pid``, by a scan of the parent ids in /proc."""
    parents: dict[int, int] = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            info = _ppid_and_state(int(d.name))
            if info is not None and info[1] != "Z":
                parents[int(d.name)] = info[0]
    found, frontier = [], [pid]
    while frontier:
        kids = [p for p, pp in parents.items() if pp in frontier]
        found += kids
        frontier = kids
    return found


def _kill_and_check(proc: subprocess.Popen[bytes], workers: int) -> None:
    """Wait for ``workers`` processes below ``proc``, SIGKILL ``proc`` alone, and require
    every one of them gone and ``proc``'s stdout and stderr at their end within seconds."""
    try:
        deadline = time.monotonic() + 60
        while len(found := _descendants(proc.pid)) < workers:
            assert proc.poll() is None, proc.communicate()[1].decode()[-2000:]
            assert time.monotonic() < deadline, f"only {found} started"
            time.sleep(0.1)
        time.sleep(0.5)  # the workers past their start
        found = _descendants(proc.pid)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(10)
        deadline = time.monotonic() + 5
        while (left := [p for p in found if _alive(p)]) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not left, f"workers {left} of the killed process {proc.pid} are still running"
        try:
            proc.communicate(timeout=5)  # EOF on both pipes: no process holds them
        except subprocess.TimeoutExpired:
            pytest.fail("the killed process's stdout/stderr are still held open")
    finally:
        try:
            os.killpg(proc.pid, signal.SIGKILL)  # whatever was left behind
        except ProcessLookupError:
            pass


COMMANDS = {
    "run": lambda tmp: ["run", str(XOR), "--workers", "2", "--epochs", "10000000",
                             "--seed", "1", "--out", str(tmp / "run")],
    "sweep": lambda tmp: ["sweep", str(XOR), "--seeds", "1-2", "--workers", "2",
                               "--epochs", "10000000", "--out", str(tmp / "sweep")],
    "analysis": lambda tmp: ["analysis", "population", "--runs", "1", "--values", "2,3",
                                  "--epochs", "10000000", "--workers", "2", "--out",
                                  str(tmp / "analysis")],
    "bench": lambda tmp: ["bench", "ablation", "--preset", "literature-dpnv", "--runs",
                               "2", "--epochs", "10000000", "--workers", "2", "--no-save"],
}


@pytest.mark.parametrize("command", list(COMMANDS))
def test_sigkill_takes_the_workers_with_it(tmp_path, command):
    argv = COMMANDS[command](tmp_path)
    proc = subprocess.Popen([sys.executable, "-m", "senmp.cli", *argv], env=_env(),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            start_new_session=True)
    _kill_and_check(proc, 2)


def test_a_pool_made_in_another_thread_outlives_that_thread_and_dies_with_the_process():
    """The parent-death signal follows the thread that forked: a pool made in a thread that
    has ended keeps working, and its workers still end with the process (the watchdog)."""
    code = textwrap.dedent("""
        import os, threading, time
        from senmp._procs import process_pool
        pools = []
        t = threading.Thread(target=lambda: pools.append(process_pool(2)))
        t.start(); t.join()
        time.sleep(0.5)  # the thread that made the pool has ended
        assert sorted(pools[0].map(abs, [-1, -2, -3])) == [1, 2, 3]
        print("ready", flush=True)
        time.sleep(600)
    """)
    proc = subprocess.Popen([sys.executable, "-c", code], env=_env(), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, start_new_session=True)
    assert proc.stdout is not None
    line = proc.stdout.readline()
    if line != b"ready\n":
        proc.kill()
        pytest.fail(proc.communicate()[1].decode()[-2000:])
    _kill_and_check(proc, 2)
