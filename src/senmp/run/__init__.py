"""Runs: the training loop, its records and checkpoints, and the evaluators."""

from senmp.run.evaluators import (
    Evaluator,
    LocalEvaluator,
    ProcessPoolEvaluator,
    RayEvaluator,
    make_evaluator,
)
from senmp.run.loop import GenerationResult, Hook, Run, run
from senmp.run.records import RunDirectory, RunRecord, load_run

__all__ = [
    "Evaluator", "GenerationResult", "Hook", "LocalEvaluator", "ProcessPoolEvaluator",
    "RayEvaluator", "Run", "RunDirectory", "RunRecord", "load_run", "make_evaluator", "run",
]
