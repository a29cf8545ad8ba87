"""``Run(quiet=...)``: progress where someone watches (a notebook, a terminal), none in a
script whose stderr is a file, and the command line's own display never doubled."""

from __future__ import annotations

import sys
import types

import pytest

import senmp
from senmp.progress import PlainProgress, RichProgress
from senmp.run import Run
from senmp.run.loop import progress_display


@pytest.fixture
def xor(thesis_file):
    return senmp.load_config(thesis_file("xor")).with_epochs(3)


def test_a_script_whose_stderr_is_a_file_shows_nothing_by_default(xor, capsys):
    Run(xor, seed=1).run()
    captured = capsys.readouterr()
    assert captured.err == "" and captured.out == ""


def test_quiet_false_shows_plain_lines_and_quiet_true_nothing(xor, capsys):
    Run(xor, seed=1, quiet=False).run()
    err = capsys.readouterr().err
    assert err.startswith("senmp: xor from generation 0/3") and "generation 3/3" in err
    Run(xor, seed=1, quiet=True).run()
    assert capsys.readouterr().err == ""


def test_in_a_notebook_the_bar_is_rich_in_the_cell(xor, monkeypatch, capsys):
    class ZMQInteractiveShell:  # the class name Jupyter's kernel shell has
        pass

    fake = types.ModuleType("IPython")
    fake.get_ipython = lambda: ZMQInteractiveShell()  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "IPython", fake)
    run = Run(xor, seed=1)
    shown = progress_display(run)
    assert isinstance(shown, RichProgress) and not shown.console.stderr  # the cell's output
    shown.stop()
    Run(xor, seed=1).run()  # quiet=None: shown, since a notebook is watched
    assert "xor" in capsys.readouterr().out


def test_the_command_line_shows_one_display(thesis_file, tmp_path, capsys):
    from senmp.cli import main

    assert main(["run", str(thesis_file("xor")), "--seed", "1", "--epochs", "2",
                 "--out", str(tmp_path / "r")]) == 0
    err = capsys.readouterr().err
    assert err.count("from generation 0/2") == 1  # the command's, not the Run's as well


def test_a_terminal_gets_the_rich_bar(xor, monkeypatch):
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True, raising=False)
    shown = progress_display(Run(xor, seed=1))
    try:
        assert isinstance(shown, RichProgress)
    finally:
        shown.stop()
    monkeypatch.setattr(sys.stderr, "isatty", lambda: False, raising=False)
    assert isinstance(progress_display(Run(xor, seed=1)), PlainProgress)
