"""`senmp bench`: its --out owned by one benchmark and checked writable before any run, rows
written as runs finish, and its counts checked up front (--runs, --seed0, --workers, levers)."""

from __future__ import annotations

import csv
import os
import subprocess
import sys
from pathlib import Path

import pytest

import senmp
from senmp.bench import ablation
from senmp.bench import double_pole as bench
from senmp.bench.ablation import ablation_variants
from senmp.cli import main
from senmp.errors import SenmpError, command_line
from senmp.run.evaluators import default_workers

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples" / "thesis"
CLI = [sys.executable, "-m", "senmp.cli"]
ABLATION = ["bench", "ablation", "--preset", "literature-dpv", "--runs", "1", "--epochs", "1"]
DOUBLE_POLE = ["bench", "double-pole", "--preset", "dpv", "--runs", "1", "--epochs", "1"]
GYMNASIUM = ["bench", "gymnasium", "--env", "CartPole-v1", "--runs", "1", "--epochs", "1",
             "--peers", ""]


def _env() -> dict[str, str]:
    return dict(os.environ, PYTHONPATH=str(Path(senmp.__file__).parents[1]))


@pytest.mark.parametrize("command, name", [(ABLATION, "literature-dpv"), (DOUBLE_POLE, "dpv"),
                                           (GYMNASIUM, "CartPole-v1")])
def test_a_second_benchmark_into_one_out_is_refused_naming_the_first(tmp_path, capsys,
                                                                     command, name):
    held = tmp_path / name
    held.mkdir()
    (held / "runs.csv").write_text("the first benchmark's rows\n")
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys, time\nfrom senmp.run.lock import DirectoryLock\n"
         f"DirectoryLock({str(held)!r}).acquire()\nprint('held', flush=True)\ntime.sleep(60)"],
        env=_env(), stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        assert main([*command, "--out", str(tmp_path)]) == 2
        captured = capsys.readouterr()
        err = captured.err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith(f"senmp: {held}: in use by process "
                                                   f"{holder.pid}"), err
        assert "seed" not in captured.out  # no run was made
        assert (held / "runs.csv").read_text() == "the first benchmark's rows\n"
    finally:
        holder.kill()
        holder.wait()


def _limited(limit: int):
    def apply():
        import resource
        import signal

        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    return apply


@pytest.mark.parametrize("command, name", [(ABLATION, "literature-dpv"), (DOUBLE_POLE, "dpv")])
def test_a_full_disk_is_one_line_before_any_run(tmp_path, command, name):
    """A file-size limit of 1 kB (writes fail as on a full disk): refused before the runs, not
    with an OSError after computing them all."""
    proc = subprocess.run([*CLI, *command, "--out", str(tmp_path)], capture_output=True,
                          text=True, env=_env(), timeout=300, preexec_fn=_limited(1024))
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count("\n") == 1 and "File too large" in proc.stderr, proc.stderr
    assert proc.stderr.startswith(f"senmp: {tmp_path / name}: cannot write into the directory")
    assert "seed" not in proc.stdout  # no run was made


def fake_run(xml: str, seed: int) -> dict:
    """A run of the ablation's pool: the second seed stops the benchmark."""
    if seed == 102:
        raise SenmpError("stopped in the second run")
    return {"generalisation": None, "solved": False, "evaluations": 7, "generations": 1,
            "wall_seconds": 0.0, "population_size": 48, "best_fitness": 1.0, "network": ""}


def test_ablation_rows_are_written_as_the_runs_finish(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(ablation, "_one", fake_run)
    assert main(["bench", "ablation", "--preset", "literature-dpv", "--runs", "2", "--seed0",
                 "101", "--workers", "1", "--out", str(tmp_path), "--quiet"]) == 2
    assert "stopped in the second run" in capsys.readouterr().err
    with open(tmp_path / "literature-dpv/runs.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert [(r["method"], r["seed"], r["evaluations"]) for r in rows] == [("preset", "101", "7")]


def test_counts_are_checked_before_any_run(tmp_path, capsys):
    for argv in ([*ABLATION, "--seed0", "-1"], [*DOUBLE_POLE, "--seed0", "-1"],
                 [*ABLATION[:4], "--runs", "99999999999"],
                 [*DOUBLE_POLE[:4], "--runs", "99999999999"],
                 [*DOUBLE_POLE, "--peer-runs", "99999999999"],
                 ["bench", "gymnasium", "--env", "CartPole-v1", "--runs", "99999999999"],
                 ["bench", "gymnasium", "--env", "CartPole-v1", "--seed0", "-1"]):
        with pytest.raises(SystemExit) as exit_info:
            main([*argv, "--out", str(tmp_path)])
        assert exit_info.value.code == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert err[-1].startswith("senmp bench") and "allowed:" in err[-1], err
    assert not list(tmp_path.iterdir())


def test_a_lever_that_repeats_a_variant_is_refused(tmp_path, capsys):
    preset = bench.PRESETS["literature-dpv"]
    configs = preset.config(EXAMPLES).senmp.configs
    for levers, says in (([f"configs={configs}"], "the same configuration as the preset"),
                         (["beta=2", "beta=2.0"], "the same configuration as --lever beta=2"),
                         (["beta=2/configs=12", "configs=12/beta=2"], "--lever beta=2/configs")):
        with pytest.raises(SenmpError, match=says):
            ablation_variants(preset, levers, examples=EXAMPLES)
    assert len(ablation_variants(preset, ["beta=2", "beta=3"], examples=EXAMPLES)) == 3
    assert main([*ABLATION, "--lever", "beta=2", "--lever", "beta=2", "--out",
                 str(tmp_path)]) == 2
    assert "same configuration" in capsys.readouterr().err and not list(tmp_path.iterdir())


def test_workers_beyond_the_runs_or_networks_are_capped_with_one_line(tmp_path, monkeypatch,
                                                                     capsys):
    monkeypatch.setattr(ablation, "_one", fake_run)
    assert main([*ABLATION, "--workers", "200", "--no-save", "--quiet"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    used = min(1, default_workers())
    assert err == [f"senmp: --workers 200: using {used} (the ablation has 1 run)"]
    with command_line():  # as `senmp bench` calls it: the remedy in the command's terms
        assert bench.senmp_workers(1000, bench.PRESETS["dpv"].config(EXAMPLES)) == min(
            48, default_workers())
    assert capsys.readouterr().err.count("senmp: --workers 1000: using") == 1
    bench.senmp_workers(1000, bench.PRESETS["dpv"].config(EXAMPLES))  # from Python
    assert capsys.readouterr().err.count("senmp: workers=1000: using") == 1
    assert bench.senmp_workers(None, bench.PRESETS["dpv"].config(EXAMPLES)) is None
