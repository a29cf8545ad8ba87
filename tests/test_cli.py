"""The command line's contract: exit codes, one `senmp:` line per error, usage of the
subcommand, loud extension imports, progress display and the summary table."""

from __future__ import annotations

import io
import json
import os
import re
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest

import senmp
from senmp import cli, progress
from senmp.cli import main
from senmp.run import RunState

ROOT = Path(__file__).resolve().parents[1]
XOR = ROOT / "examples/thesis/xor.xml"


def _env() -> dict[str, str]:
    return dict(os.environ, PYTHONPATH=str(ROOT / "src"))


# -- exit codes and messages ---------------------------------------------------------------
@pytest.mark.parametrize("argv, usage", [
    (["run", "--bogus"], "usage: senmp run"),
    (["run", str(XOR), "--bogus"], "usage: senmp run"),
    (["sweep", str(XOR), "--epochs", "0"], "usage: senmp sweep"),
    (["bench", "double-pole", "--bogus"], "usage: senmp bench double-pole"),
])
def test_bad_arguments_exit_2_with_the_subcommands_usage(capsys, argv, usage):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith(usage)


@pytest.mark.parametrize("argv", [
    ["run", "/nonexistent/x.xml"],  # a missing input file (a ConfigError)
    ["validate", "/nonexistent/x.xml"],
    ["resume", "/nonexistent/run"],  # a run directory
    ["sweep", str(XOR), "--seeds", "5-1"],
    ["bench", "double-pole", "--preset", "nope"],
])
def test_bad_input_is_one_senmp_line_and_exit_2(capsys, argv):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("senmp: ")


def test_an_internal_error_exits_1_and_asks_for_a_bug_report(capsys, monkeypatch):
    def broken(*_args, **_kwargs):
        raise ValueError("boom")

    monkeypatch.setattr(senmp.config, "load_config", broken)
    monkeypatch.delenv(cli.DEBUG_ENV, raising=False)
    assert main(["validate", str(XOR)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err[0] == "senmp: internal error: ValueError: boom"
    assert len(err) == 2 and err[1].startswith("senmp: this is a bug") and "report" in err[1]
    saved = Path(re.search(r"traceback in (\S+)", err[1]).group(1))
    assert "ValueError: boom" in saved.read_text() and "Traceback" in saved.read_text()
    saved.unlink()
    monkeypatch.setenv(cli.DEBUG_ENV, "1")
    assert main(["validate", str(XOR)]) == 1
    assert "Traceback (most recent call last)" in capsys.readouterr().err


def test_an_extension_that_fails_to_import_is_an_internal_error(capsys, monkeypatch):
    monkeypatch.setattr(cli, "EXTENSIONS", (*cli.EXTENSIONS, "senmp.no_such_extension"))
    assert main(["validate", str(XOR)]) == 1
    assert "internal error: ModuleNotFoundError" in capsys.readouterr().err


def test_every_listed_extension_exists():
    for name in cli.EXTENSIONS:
        assert __import__(name, fromlist=["_"])


def test_help_states_the_exit_codes():
    text = cli.build_parser().format_help()
    for code in ("0 ", "1 ", "2 ", "130", "143"):
        assert f"\n  {code}" in text
    assert cli.DEBUG_ENV in text
    assert "SENMP_DEBUG" in (ROOT / "README.md").read_text()


# -- progress --------------------------------------------------------------------------------
def _result(generation: int, solved: bool = False) -> SimpleNamespace:
    row = {"best_fitness": 1.99612345, "mean_fitness": 1.4321, "mean_diameter": 0.123456}
    return SimpleNamespace(generation=generation, evaluations=generation * 24, row=row,
                           solution_index=3 if solved else None)


RUN = SimpleNamespace(finished=False, state=RunState(seed=1))


@pytest.mark.parametrize("width", [80, 60, 140])
def test_the_bar_keeps_generation_elapsed_and_eta_visible(width):
    from rich.console import Console

    console = Console(width=width, file=io.StringIO(), force_terminal=False)
    p = progress.RichProgress(1000, "double pole", console=console)
    try:
        out = Console(width=width, file=io.StringIO(), force_terminal=False)
        out.print(p.bar.make_tasks_table(p.bar.tasks))
        assert progress.COMPILING in out.file.getvalue()  # before the first generation
        p.after_generation(RUN, _result(1))
        p.after_generation(RUN, _result(120, solved=True))
        out = Console(width=width, file=io.StringIO(), force_terminal=False)
        out.print(p.bar.make_tasks_table(p.bar.tasks))
        text = out.file.getvalue()
    finally:
        p.stop()
    lines = text.rstrip("\n").splitlines()
    assert len(lines) == 1 and len(lines[0]) <= width, text
    assert "120/1000" in text and re.search(r"\d:\d\d:\d\d", text) and "eta" in text
    assert progress.COMPILING not in text
    assert ("best 1.996" in text) == (width >= 80)


def test_a_non_terminal_gets_plain_lines_every_few_generations():
    stream = io.StringIO()
    p = progress.PlainProgress(100, "xor", stream=stream)
    for g in range(1, 101):
        p.after_generation(SimpleNamespace(finished=g == 100, state=RunState(seed=1)),
                           _result(g))
    lines = stream.getvalue().splitlines()
    assert lines[0].startswith("senmp: xor") and progress.COMPILING in lines[0]
    assert 5 <= len(lines) <= 25
    assert lines[-1].startswith("senmp: xor generation 100/100  best 1.996  mean 1.432")
    assert "elapsed" in lines[-1] and "eta" in lines[-2]
    assert "eta" not in lines[-1]  # the run is over: nothing left to estimate


def test_an_early_solved_runs_last_plain_line_has_no_eta():
    stream = io.StringIO()
    p = progress.PlainProgress(1000, "xor", stream=stream)
    for g in range(1, 24):
        p.after_generation(SimpleNamespace(finished=g == 23, state=RunState(1, solved=g == 23)),
                           _result(g, solved=g == 23))
    last = stream.getvalue().splitlines()[-1]
    assert last.startswith("senmp: xor generation 23/1000") and last.endswith("  solved")
    assert "eta" not in last and "elapsed" in last


def test_the_bar_counts_generations_of_the_total_while_preparing():
    from rich.console import Console

    for start in (0, 500):
        console = Console(width=100, file=io.StringIO(), force_terminal=False)
        p = progress.RichProgress(1000, "xor", start=start, console=console)
        try:
            out = Console(width=100, file=io.StringIO(), force_terminal=False)
            out.print(p.bar.make_tasks_table(p.bar.tasks))
        finally:
            p.stop()
        text = out.file.getvalue()
        assert progress.COMPILING in text and f" {start}/1000 " in text and "?" not in text


def test_the_bar_does_not_flip_between_statistics_from_one_update_to_the_next():
    """At 80 columns the mean's width varies (917 / 917.3) and a run with
    stopifoptimal='false' solves in some generations only: the statistics shown must not
    alternate with them. A statistic that gave way stays away, and "solved" stays once the
    run is solved."""
    from rich.console import Console

    console = Console(width=80, file=io.StringIO(), force_terminal=False)
    p = progress.RichProgress(1000, "xor", console=console)
    shown = []
    try:
        for g in range(1, 41):
            row = {"best_fitness": 1000.0, "mean_fitness": 917.0 if g % 2 else 917.25,
                   "mean_diameter": 0.5}
            solved = g >= 10 and g % 3 == 0
            run = SimpleNamespace(finished=False, state=RunState(1, solved=g >= 10 and g >= 12))
            p.after_generation(run, SimpleNamespace(generation=g, evaluations=24 * g, row=row,
                                                    solution_index=0 if solved else None))
            out = Console(width=80, file=io.StringIO(), force_terminal=False)
            out.print(p.bar.make_tasks_table(p.bar.tasks))
            words = out.file.getvalue().split()
            shown.append(tuple(w for w in ("best", "solved", "mean", "diameter", "evaluations")
                               if w in words))
    finally:
        p.stop()
    changes = [i for i in range(1, len(shown)) if shown[i] != shown[i - 1]]
    assert len(changes) <= 2, shown
    assert shown[-1][:2] == ("best", "solved") and all("solved" in s for s in shown[11:])


def test_the_summary_says_which_best_and_prints_no_none():
    summary = {"system": "xorsystem", "seed": 3, "generations": 40, "evaluations": 960,
               "solved": False, "solved_generation": None, "solved_evaluations": None,
               "best_fitness": 1.99, "milestones": {"perfect_network": 7, "ensemble_mse": None},
               "wall_seconds": 1.5}
    rows = dict(progress.summary_rows(summary, "xor", None))
    assert rows["best fitness (run)"] == "1.99"
    assert rows["first perfect network"] == "generation 7"
    assert rows["first ensemble mse"] == "not reached" and rows["solved"] == "not reached"
    assert not any("None" in v for v in rows.values())


def test_a_seed_is_printed_plain_and_counts_with_separators():
    rows = dict(progress.summary_rows({"seed": 4922682171146237731, "evaluations": 1234567,
                                       "generations": 1000}, "xor", None))
    assert rows["seed"] == "4922682171146237731"
    assert (rows["evaluations"], rows["generations run"]) == ("1,234,567", "1,000")
    assert progress.summary_rows({}, "xor", None)[1] == ("seed", "—")


def test_the_printed_seed_of_a_run_without_one_can_be_pasted_back(tmp_path, capsys):
    """A fresh seed is a 63-bit integer; the summary must print it as ``--seed`` reads it."""
    assert main(["run", str(XOR), "--epochs", "1", "--out", str(tmp_path / "r")]) == 0
    printed = re.search(r"^seed\s+(\S+)\s*$", capsys.readouterr().out, re.M).group(1)
    args = cli.build_parser().parse_args(["run", str(XOR), "--seed", printed])
    assert args.seed == int(printed) > 10**6  # fresh entropy: large enough for separators
    assert json.loads((tmp_path / "r" / "summary.json").read_text())["seed"] == args.seed


def test_a_run_from_config_xml_is_labelled_by_its_system(tmp_path):
    """Run a run's own config.xml without a terminal: plain progress lines, and the run is
    called 'xor' (its system), not 'config' (the file) or the directory's name."""
    first = tmp_path / "first"
    assert main(["run", str(XOR), "--epochs", "2", "--seed", "1", "--out", str(first),
                 "--quiet"]) == 0
    proc = subprocess.run([sys.executable, "-m", "senmp.cli", "run", str(first / "config.xml"),
                           "--out", str(tmp_path / "again")], env=_env(), capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "senmp: xor generation 2/2" in proc.stderr
    assert "config" not in proc.stderr.split("generation")[0]
    assert re.search(r"system\s+xor", proc.stdout) and "None" not in proc.stdout


@pytest.mark.parametrize("argv", [
    ["run", "X.xml", "--epochs", "1_000"], ["run", "X.xml", "--epochs", "١٠"],
    ["run", "X.xml", "--workers", "0"], ["sweep", "X.xml", "--epochs", "1e3"],
    ["analysis", "population", "--runs", "٣"], ["bench", "double-pole", "--runs", "1_0"],
    ["animate", "D", "--fps", "nan"], ["animate", "D", "--fps", "inf"],
])
def test_number_arguments_follow_the_rules_of_the_files(argv, capsys):
    """Plain ASCII decimals within range, as in the XML (item 13's class on the command line)."""
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith(f"senmp {argv[0]}") and "allowed:" in err[-1], err
