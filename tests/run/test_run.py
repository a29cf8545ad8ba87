"""Runs: same seed same run, records and checkpoints, resume equals an uninterrupted run."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

import senmp
from senmp.model import population_sha256
from senmp.run import Run, load_run
from senmp.run.records import RunDirectory
from stop_at import StopAt

REQUIRED = {"seed", "generations", "evaluations", "solved", "solved_generation",
            "solved_evaluations", "best_fitness", "wall_seconds", "final_population_sha256"}


@pytest.fixture
def xor(thesis_file):
    return senmp.load_config(thesis_file("xor")).with_epochs(40)


def _strip(summary):
    return {k: v for k, v in summary.items() if k != "wall_seconds"}



def test_same_seed_same_run_different_seed_different_run(xor, tmp_path):
    a = Run(xor, seed=7, out=tmp_path / "a").run()
    b = Run(xor, seed=7, out=tmp_path / "b").run()
    c = Run(xor, seed=8).run()
    assert _strip(a) == _strip(b)
    for name in ("ensembles.f64", "fitness.f64", "generations.csv"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()
    assert a["final_population_sha256"] != c["final_population_sha256"]


def test_run_directory_contents(xor, tmp_path):
    summary = Run(xor, seed=12, out=tmp_path / "r").run()  # solved in generation 25
    assert REQUIRED <= set(summary)
    on_disk = json.loads((tmp_path / "r/summary.json").read_text())
    assert on_disk == summary
    rec = load_run(tmp_path / "r")
    assert rec.config.senmp.seed == 12  # the config as run carries the seed
    assert rec.ensembles.shape == (40, 24, 5, 6) and rec.fitness.shape == (40, 24)
    assert rec.generations["generation"].tolist() == list(range(1, 41))
    assert rec.generations["evaluations"].tolist() == [24 * g for g in range(1, 41)]
    assert population_sha256(np.array(rec.ensembles[-1])) == summary["final_population_sha256"]
    np.testing.assert_allclose(rec.generations["best_fitness"], rec.fitness.max(axis=1))
    np.testing.assert_allclose(rec.generations["mean_fitness"], rec.fitness.mean(axis=1))
    assert summary["best_fitness"] == pytest.approx(float(rec.fitness.max()))
    assert summary["generations"] == 40 and summary["evaluations"] == 960
    # XOR's file has stopifoptimal='false': it runs on after the ensemble MSE criterion
    assert summary["solved"]
    g = summary["solved_generation"]
    assert 1 < g < 40 and summary["solved_evaluations"] == 24 * g
    mse = rec.generations["mean_mse"]
    assert mse[g - 1] <= 0.1 < mse[: g - 1].min()


def test_stop_if_optimal_counts_evaluations_to_the_solver(xor):
    config = xor.with_system(stopifoptimal=True, mseenabled=False).with_epochs(200)
    run = Run(config, seed=2)
    summary = run.run()
    assert summary["solved"]
    g = summary["solved_generation"]
    fit = senmp.evaluate(config, run.final_population)
    first = int(np.flatnonzero(fit == fit.max())[0])
    assert fit.max() == pytest.approx(1000.0)
    assert summary["evaluations"] == summary["solved_evaluations"] == (g - 1) * 24 + first + 1
    assert summary["generations"] == g


def test_resume_after_ctrl_c_equals_uninterrupted_run(xor, tmp_path):
    whole = Run(xor, seed=5, out=tmp_path / "whole").run()
    run = Run(xor, seed=5, out=tmp_path / "cut", hooks=[StopAt(17)])
    with pytest.raises(KeyboardInterrupt):
        run.run()
    assert not (tmp_path / "cut/summary.json").exists()
    resumed = Run.resume(tmp_path / "cut")
    assert resumed.generation == 17
    again = resumed.run()
    assert _strip(again) == _strip(whole)
    for name in ("ensembles.f64", "fitness.f64", "generations.csv"):
        assert (tmp_path / "cut" / name).read_bytes() == (tmp_path / "whole" / name).read_bytes()


def test_resume_after_crash_between_records_and_checkpoint(xor, tmp_path, monkeypatch):
    whole = Run(xor, seed=6).run()
    original = RunDirectory.write_checkpoint

    def crashing(self, search, run, *args, **kwargs):
        if run["generation"] == 23:
            raise RuntimeError("power cut")
        return original(self, search, run, *args, **kwargs)

    monkeypatch.setattr(RunDirectory, "write_checkpoint", crashing)
    with pytest.raises(RuntimeError):
        Run(xor, seed=6, out=tmp_path / "c").run()
    monkeypatch.setattr(RunDirectory, "write_checkpoint", original)
    # generation 23 was appended to the records but never checkpointed: readers leave it out
    assert RunDirectory(tmp_path / "c").recorded_generations() == 23
    record = load_run(tmp_path / "c")
    assert len(record.generations["generation"]) == len(record.ensembles) == 22
    assert record.notes == ["generation 23 recorded but not counted by checkpoint.npz (the run "
                            "stopped before its checkpoint; a resume cuts it off): left out"]
    resumed = Run.resume(tmp_path / "c")
    assert resumed.generation == 22
    assert len(load_run(tmp_path / "c").generations["generation"]) == 22
    assert _strip(resumed.run()) == _strip(whole)
    assert load_run(tmp_path / "c").ensembles.shape[0] == 40


def test_resume_of_a_finished_run_does_nothing(xor, tmp_path):
    summary = Run(xor, seed=1, out=tmp_path / "f").run()
    again = Run.resume(tmp_path / "f")
    assert again.finished
    assert _strip(again.run()) == _strip(summary)


def test_parallel_evaluation_equals_serial(xor):
    serial = Run(xor.with_epochs(15), seed=4, workers=1).run()
    parallel = Run(xor.with_epochs(15), seed=4, workers=2)
    from senmp.run.evaluators import ProcessPoolEvaluator, make_evaluator

    assert isinstance(make_evaluator(parallel.config, parallel.task, 2), ProcessPoolEvaluator)
    assert _strip(parallel.run()) == _strip(serial)


def test_existing_run_directory_is_not_overwritten(xor, tmp_path):
    Run(xor.with_epochs(2), seed=1, out=tmp_path / "x").run()
    with pytest.raises(senmp.errors.RunError, match="not empty"):
        Run(xor, seed=1, out=tmp_path / "x")


def test_cli_run_interrupt_and_resume(thesis_file, tmp_path):
    """The console script end to end: a run killed by SIGINT resumes to the same summary."""
    import signal
    import time

    out = tmp_path / "cli"
    cmd = [sys.executable, "-m", "senmp.cli", "run", str(thesis_file("xor")), "--seed", "9",
           "--out", str(out), "--quiet"]
    ref = subprocess.run([*cmd[:-3], "--out", str(tmp_path / "ref"), "--quiet"],
                         capture_output=True, text=True, check=True)
    assert ref.stdout == ""
    proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 60
    while time.time() < deadline:
        rows = out / "generations.csv"
        if rows.exists() and len(rows.read_text().splitlines()) > 30:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    if proc.returncode == 0:
        pytest.skip("the run finished before it could be interrupted")
    assert proc.returncode == 130 and "senmp resume" in err and "Traceback" not in err
    subprocess.run([sys.executable, "-m", "senmp.cli", "resume", str(out), "--quiet"],
                   check=True)
    a = json.loads((out / "summary.json").read_text())
    b = json.loads((tmp_path / "ref/summary.json").read_text())
    assert _strip(a) == _strip(b)


def test_sweep_statistics(xor, tmp_path):
    from senmp.run.sweep import parse_seeds, summarise, sweep

    assert parse_seeds("1-3,7") == [1, 2, 3, 7]
    with pytest.raises(senmp.errors.SenmpError):
        parse_seeds("5-1")
    result = sweep(xor.with_epochs(60), [1, 2, 3], tmp_path / "sw", workers=1)
    rows = result["runs"]
    assert [r["seed"] for r in rows] == [1, 2, 3]
    single = Run(xor.with_epochs(60), seed=2).run()
    row = {k: v for k, v in rows[1].items() if k not in ("first_run", "sweep_run")}
    assert _strip(row) == _strip(single)  # a sweep's run is the run of that seed
    gens = [r["solved_generation"] for r in rows if r["solved"]]
    stats = summarise(rows)
    assert stats["solved"] == len(gens)
    if len(gens) > 1:
        assert stats["solved_generation"]["mean"] == pytest.approx(np.mean(gens))
        assert stats["solved_generation"]["sd"] == pytest.approx(np.std(gens, ddof=1))
    assert (tmp_path / "sw/runs.csv").read_text().count("\n") == 4
    assert (tmp_path / "sw/seed-2/summary.json").exists()


@pytest.mark.parametrize("damage", [b"garbage\n", b"PK\x03\x04broken", b""])
def test_damaged_checkpoint_is_a_clear_error(xor, tmp_path, damage):
    Run(xor.with_epochs(3), seed=1, out=tmp_path / "d").run()
    (tmp_path / "d/checkpoint.npz").write_bytes(damage)
    with pytest.raises(senmp.errors.RunError, match="unreadable checkpoint"):
        Run.resume(tmp_path / "d")


def test_ray_backend_equals_serial(thesis_file):
    pytest.importorskip("ray")
    config = senmp.load_config(thesis_file("dpv")).with_epochs(4)
    serial = Run(config, seed=3, workers=1).run()
    on_ray = Run(config, seed=3, workers=2, backend="ray").run()
    assert _strip(on_ray) == _strip(serial)


def test_sweep_variants(xor):
    from senmp.run.sweep import variants

    cases = variants(xor, "configs=12,48")
    assert [label for label, _ in cases] == ["configs=12", "configs=48"]
    assert [c.senmp.configs for _, c in cases] == [12, 48]
    flags = variants(xor, "normalizefeedback=true,false")
    assert [c.senmp.normalizefeedback for _, c in flags] == [True, False]
    assert variants(xor, "mse=0.05")[0][1].system.mse == 0.05
    assert variants(xor, "lambda=0.02")[0][1].senmp.lambda_ == 0.02
    for bad, message in (("configs", "expected ATTR="), ("colour=1", "not an attribute"),
                         ("configs=1", "too small"), ("normalizephase=maybe", "not a boolean"),
                         ("seed=1,2", "not an attribute")):
        with pytest.raises(senmp.errors.SenmpError, match=message):
            variants(xor, bad)


def test_cli_sweep_with_variants(thesis_file, tmp_path):
    proc = subprocess.run([sys.executable, "-m", "senmp.cli", "sweep", str(thesis_file("xor")),
                           "--seeds", "1-2", "--epochs", "30", "--vary", "configs=12,24",
                           "--workers", "1", "--out", str(tmp_path), "--quiet"],
                          capture_output=True, text=True, check=True)
    assert "with configs=12:" in proc.stdout and "with configs=24:" in proc.stdout
    for n in (12, 24):
        rows = json.loads((tmp_path / f"configs={n}" / "sweep.json").read_text())["runs"]
        assert [r["population_size"] for r in rows] == [n, n]
