"""Runs: the training loop, its hooks and state, its records and checkpoints, the evaluators."""

from senmp.run.evaluators import (
    Evaluator,
    LocalEvaluator,
    ProcessPoolEvaluator,
    RayEvaluator,
    make_evaluator,
)
from senmp.run.hooks import GenerationResult, Hook
from senmp.run.loop import Run, run
from senmp.run.records import RunDirectory, RunRecord, load_run
from senmp.run.state import RunState

__all__ = [
    "Evaluator", "GenerationResult", "Hook", "LocalEvaluator", "ProcessPoolEvaluator",
    "RayEvaluator", "Run", "RunDirectory", "RunRecord", "RunState", "load_run", "make_evaluator",
    "run",
]
