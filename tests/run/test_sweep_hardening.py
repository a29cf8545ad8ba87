"""`senmp sweep` and its analyses reuse only their own runs, check their arguments up front
(seeds, --vary, --workers) and their --out before any run."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import senmp
from senmp.analysis.runner import Case, plan
from senmp.cli import main
from senmp.config import config_to_xml
from senmp.errors import RunError, SenmpError
from senmp.run import Hook, Run
from senmp.run.evaluators import ProcessPoolEvaluator, default_workers, make_evaluator
from senmp.run.sweep import MAX_SEEDS, grid, parse_seeds, pool_size
from senmp.tasks import make_task

ROOT = Path(__file__).resolve().parents[2]
XOR = ROOT / "examples/thesis/xor.xml"
CLI = [sys.executable, "-m", "senmp.cli"]
SWEEP = ["sweep", str(XOR), "--seeds", "1-2", "--epochs", "3", "--workers", "1", "--quiet"]


def _env() -> dict[str, str]:
    return dict(os.environ, PYTHONPATH=str(Path(senmp.__file__).parents[1]))


class _Stop(Hook):
    def after_generation(self, run, result):
        if result.generation == 2:
            raise KeyboardInterrupt


def _foreign(d: Path, kind: str) -> str:
    """Put into ``d`` (the sweep's seed-2) a run that is not the sweep's; what the refusal
    must name."""
    xor = senmp.load_config(XOR).with_epochs(3)
    if kind == "configs":
        Run(xor.with_senmp(configs=12), seed=2, out=d).run()
        return "attribute 'configs' of <senmp> changed '24' -> '12'"
    if kind == "seed":
        Run(xor, seed=99, out=d).run()
        return "attribute 'seed' of <senmp> changed '2' -> '99'"
    if kind == "epochs":
        Run(xor.with_epochs(5), seed=2, out=d).run()
        return "attribute 'epochs' of <controller> changed '3' -> '5'"
    if kind == "bound":  # the sweep's config.xml, run to another bound
        Run(xor, seed=2, out=d).run(epochs=5)
        return "run to at most 5 generations, the sweep's runs to 3"
    if kind == "interrupted":  # not finished: would have been resumed as seed 2's run
        with pytest.raises(KeyboardInterrupt):
            Run(xor, seed=99, out=d, hooks=[_Stop()]).run()
        return "attribute 'seed' of <senmp> changed '2' -> '99'"
    assert kind == "checkpoint"  # the sweep's config.xml over another run's records
    Run(xor.with_senmp(configs=12), seed=2, out=d).run()
    (d / "config.xml").write_text(config_to_xml(xor.with_seed(2)))
    return "checkpoint.npz: started with another configuration"


@pytest.mark.parametrize("kind", ["configs", "seed", "epochs", "bound", "interrupted",
                                  "checkpoint"])
def test_a_run_directory_that_is_not_the_sweeps_run_is_refused(tmp_path, capsys, kind):
    out = tmp_path / "sw"
    assert main([*SWEEP, "--out", str(out)]) == 0
    table = (out / "sweep.json").read_text()
    seed2 = out / "seed-2"
    shutil.rmtree(seed2)
    says = _foreign(seed2, kind)
    before = sorted(p.name for p in seed2.iterdir())
    capsys.readouterr()
    assert main([*SWEEP, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"senmp: {seed2}: not the run this sweep "
                                               f"makes for seed 2"), err
    assert says in err[0] and f"remove {seed2}" in err[0]
    assert (out / "sweep.json").read_text() == table  # nothing counted
    assert sorted(p.name for p in seed2.iterdir()) == before  # nothing resumed or cut


def test_the_sweeps_own_runs_are_still_reused_and_resumed(tmp_path, capsys):
    out = tmp_path / "sw"
    assert main([*SWEEP, "--out", str(out)]) == 0
    xor = senmp.load_config(XOR).with_epochs(3)
    with pytest.raises(KeyboardInterrupt):
        Run(xor, seed=3, out=out / "seed-3", hooks=[_Stop()]).run()
    assert main([*SWEEP[:3], "1-3", *SWEEP[4:], "--out", str(out)]) == 0
    rows = {r["seed"]: r for r in json.loads((out / "sweep.json").read_text())["runs"]}
    assert [rows[s]["sweep_run"] for s in (1, 2, 3)] == ["reused", "reused", "resumed"]


def test_an_analysis_case_reuses_only_its_own_runs(tmp_path):
    xor = senmp.load_config(XOR).with_epochs(3)
    case = Case("r", "xor", "xor-r", xor)
    assert len(plan([case], [1, 2], tmp_path)[1]) == 2  # the case's directory, adopted
    seed1 = tmp_path / "runs/xor-r/seed-1"
    Run(xor.with_senmp(configs=12), seed=1, out=seed1).run()
    with pytest.raises(RunError, match="seed-1: not the run this sweep makes for seed 1 .*"
                                       "attribute 'configs'"):
        plan([case], [1, 2], tmp_path)
    shutil.rmtree(seed1)
    Run(xor, seed=1, out=seed1).run()
    done, jobs = plan([case], [1, 2], tmp_path)
    assert [r["seed"] for r in done["xor-r"]] == [1] and [j.seed for j in jobs] == [2]


# -- arguments checked up front ----------------------------------------------------------------


def test_seeds_are_bounded_once_each_and_plain_decimals():
    assert parse_seeds("1-3,7, 9 - 10") == [1, 2, 3, 7, 9, 10]
    assert len(parse_seeds(f"1-{MAX_SEEDS}")) == MAX_SEEDS
    for text, says in ((f"1-{MAX_SEEDS + 1}", "more than 100,000 seeds"),
                       ("1-99999999999", "more than 100,000 seeds"),
                       ("1,1,2", "seed 1 is given twice"), ("1-3,2-4", "seed 2 is given twice"),
                       ("5-3", "expected e.g."), ("1,,2", "expected e.g."),
                       ("1_0", "expected e.g."), ("١", "expected e.g."),
                       ("-1", "expected e.g.")):
        with pytest.raises(SenmpError, match=says):
            parse_seeds(text)


@pytest.mark.parametrize("seeds", ["1-99999999999", "1,1,2", "1-3,2-4"])
def test_bad_seeds_are_one_line_before_anything(tmp_path, seeds):
    out = tmp_path / "sw"
    proc = subprocess.run([*CLI, "sweep", str(XOR), "--seeds", seeds, "--out", str(out)],
                          capture_output=True, text=True, env=_env(), timeout=120)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr
    assert proc.stderr.startswith(f"senmp: --seeds '{seeds}': ") and not out.exists()


def test_vary_values_of_one_configuration_are_refused(tmp_path, capsys):
    config = senmp.load_config(XOR)
    for spec, says in (("lambda=0.01,1e-2", "'0.01' and '1e-2' are the same value"),
                       ("normalizephase=true,false,true", "'true' and 'true'"),
                       ("layer1.size=3,03", "'3' and '03' are the same value")):
        with pytest.raises(SenmpError, match=says):
            grid(config, [spec])
    assert len(grid(config, ["lambda=0.01,0.02", "configs=12,24"])) == 4
    assert main(["sweep", str(XOR), "--vary", "lambda=0.01,1e-2", "--out",
                 str(tmp_path / "v")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "same value" in err[0] and not (tmp_path / "v").exists()


def test_workers_are_capped_at_the_networks_and_cores(capsys):
    config = senmp.load_config(XOR).with_seed(1)  # 24 networks
    task = make_task(config)
    evaluator = make_evaluator(config, task, 1000)
    try:
        assert isinstance(evaluator, ProcessPoolEvaluator) or default_workers() == 1
        used = getattr(evaluator, "workers", 1)
        assert used == min(24, default_workers())
    finally:
        evaluator.close()
    err = capsys.readouterr().err.strip().splitlines()  # the API: workers=, not --workers
    assert err == [f"senmp: workers=1000: using {used} (this machine has "
                   f"{default_workers()} core{'s' if default_workers() != 1 else ''})"]
    small = config.with_senmp(configs=2)
    evaluator = make_evaluator(small, make_task(small), 1000, backend="local")
    evaluator.close()
    assert "using" in capsys.readouterr().err
    assert pool_size(200, 3) == min(3, default_workers()) and pool_size(None, 0) == 1
    assert pool_size(200, 3, backend="ray") == 3


def test_a_sweep_with_more_workers_than_seeds_says_so(tmp_path, capsys):
    assert main(["sweep", str(XOR), "--seeds", "4", "--epochs", "2", "--workers", "200",
                 "--out", str(tmp_path / "sw"), "--quiet"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["senmp: --workers 200: using 1 (1 seed, one run each)"]


# -- an --out that cannot be written: one line before any run ----------------------------------


def _limited(limit: int):
    def apply():
        import resource
        import signal

        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    return apply


@pytest.mark.parametrize("command", [
    ["sweep", str(XOR), "--seeds", "1-2", "--epochs", "2", "--workers", "1"],
    ["sweep", str(XOR), "--seeds", "1", "--epochs", "2", "--vary", "configs=12,24"],
    ["analysis", "sigma", "--systems", "dpv", "--values", "0.1", "--runs", "1", "--epochs",
     "1", "--workers", "1"],
])
def test_a_full_disk_at_the_start_is_one_line_before_any_run(tmp_path, command):
    """A file-size limit of 1 kB (writes fail as on a full disk): refused when the directory
    is made, before a run starts, not with an OSError after them."""
    out = tmp_path / "out"
    proc = subprocess.run([*CLI, *command, "--out", str(out)], capture_output=True, text=True,
                          env=_env(), timeout=300, preexec_fn=_limited(1024))
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count("\n") == 1 and "File too large" in proc.stderr, proc.stderr
    assert proc.stderr.startswith(f"senmp: {out}: cannot write into the directory")
    assert not list(out.rglob("seed-*")) and not list(out.rglob("config.xml"))


@pytest.mark.parametrize("forgery", [{"solved_generation": 99999, "solved": True},
                                     {"generations": 7}, "garbled"])
def test_a_summary_that_does_not_fit_its_run_is_never_counted(tmp_path, capsys, forgery):
    """A reused run's summary is checked against its records as every reader checks it: a
    forged 'solved' is one line naming the file, and nothing is counted."""
    out = tmp_path / "sw"
    assert main([*SWEEP, "--out", str(out)]) == 0
    table = (out / "sweep.json").read_text()
    summary = out / "seed-2" / "summary.json"
    if forgery == "garbled":
        summary.write_text("{\"seed\": 2,")
    else:
        summary.write_text(json.dumps({**json.loads(summary.read_text()), **forgery}))
    capsys.readouterr()
    assert main([*SWEEP, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"senmp: {summary}: "), err
    assert f"remove {out / 'seed-2'}" in err[0]
    assert (out / "sweep.json").read_text() == table


def test_resuming_a_finished_run_checks_its_summary(tmp_path, capsys):
    d = tmp_path / "r"
    Run(senmp.load_config(XOR).with_epochs(3), seed=1, out=d).run()
    (d / "summary.json").write_text("[1, 2")
    capsys.readouterr()
    assert main(["resume", str(d), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith(f"senmp: {d / 'summary.json'}: not valid JSON"), err
