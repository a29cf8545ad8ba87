"""``senmp._procs.aside``: work done in a second process whose product is on disk."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

from senmp import _procs

linux = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="fork: Linux only")


def _write(path: str, text: str) -> None:
    print("noise on stdout")
    print("noise on stderr", file=sys.stderr)
    Path(path).write_text(f"{text} {os.getpid()}")


def _fail() -> None:
    raise RuntimeError("this fails")


@linux
def test_the_work_is_done_in_another_process_and_wait_says_it_succeeded(tmp_path, capfd):
    out = tmp_path / "out"
    wait = _procs.aside(_write, str(out), "done")
    assert wait() is True
    text, pid = out.read_text().split()
    assert text == "done" and int(pid) != os.getpid()
    captured = capfd.readouterr()
    assert "noise" not in captured.out + captured.err  # the child is silent


@linux
def test_a_failing_child_is_reported_by_wait_and_prints_nothing(capfd):
    assert _procs.aside(_fail)() is False
    captured = capfd.readouterr()
    assert "Traceback" not in captured.err and "this fails" not in captured.err


def test_without_fork_nothing_is_started(monkeypatch, tmp_path):
    monkeypatch.setattr(_procs, "start_method", lambda: "spawn")
    out = tmp_path / "out"
    assert _procs.aside(_write, str(out), "done")() is False
    assert not out.exists()  # the caller does the work itself
