"""Serial and parallel evaluation give identical double pole runs."""

from __future__ import annotations

from pathlib import Path

import pytest

from senmp.config import load_config
from senmp.run import Hook, Run
from senmp.run.evaluators import LocalEvaluator, ProcessPoolEvaluator

ROOT = Path(__file__).resolve().parents[2]


def _run(config, workers, seed):
    run = Run(config, seed=seed, workers=workers)
    rows = []

    class Keep(Hook):
        def after_generation(self, run, result):
            rows.append((result.row["best_fitness"], result.row["mean_fitness"],
                         result.evaluation.fitness.tolist()))

    run.hooks.append(Keep())
    return run.run(), rows


@pytest.mark.parametrize(
    ("name", "changes", "epochs"),
    [("dpnv.xml", {}, 12), ("dpv.xml", {"protocol": "gruau"}, 4)],
)
def test_serial_and_parallel_runs_are_identical(name, changes, epochs):
    config = load_config(ROOT / "examples/thesis" / name).with_epochs(epochs)
    if changes:
        config = config.with_system(**changes)
    serial, serial_rows = _run(config, 1, 5)
    parallel, parallel_rows = _run(config, 2, 5)
    assert serial_rows == parallel_rows and len(serial_rows) >= 1
    for key in ("generations", "evaluations", "solved", "solved_evaluations", "best_fitness",
                "final_population_sha256", "milestones"):
        assert serial[key] == parallel[key], key


def test_default_workers_use_processes_for_double_pole():
    from senmp.run.evaluators import make_evaluator
    from senmp.tasks import make_task

    config = load_config(ROOT / "examples/thesis/dpv.xml")
    task = make_task(config)
    ev = make_evaluator(config, task, None)
    try:
        import os

        cores = len(os.sched_getaffinity(0))
        assert isinstance(ev, ProcessPoolEvaluator if cores > 1 else LocalEvaluator)
    finally:
        ev.close()
    nonreset = config.with_senmp(resetactionpotential=False)
    assert isinstance(make_evaluator(nonreset, make_task(nonreset), 2), LocalEvaluator)
