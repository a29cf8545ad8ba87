"""Run hooks: what a run calls as it goes (neat-python's reporter pattern, EvoTorch's hooks).

:class:`Hook` has one no-op method per event, so a hook overrides only those it needs. The run
directory is itself a hook (:class:`Recorder`), which the run calls before every other, so a
hook sees a generation only once it is recorded and checkpointed. An object with some of the
methods but not derived from :class:`Hook` still works: :func:`as_hook` adapts it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from senmp import interrupts
from senmp.errors import RunError
from senmp.run.records import LOGS, RunDirectory
from senmp.tasks.base import Evaluation

if TYPE_CHECKING:
    from senmp.run.loop import Run


@dataclass
class GenerationResult:
    """What one evaluated generation gave, handed to :meth:`Hook.after_generation`."""

    generation: int                # 1 for the first generation of a run, resumed or not
    evaluations: int               # networks evaluated so far, this generation's included
    population: np.ndarray         # (N, n, 6), the ensemble evaluated
    evaluation: Evaluation         # fitness, solved and extras of each network
    diameters: np.ndarray          # (N,)
    row: dict[str, float]          # this generation's row of generations.csv
    solution_index: int | None     # the network at which the run counts solved, if any

    @property
    def scalars(self) -> dict[str, float]:
        """The generation's statistics by name, what a logger plots at step ``generation``:
        evaluations, best/mean/min fitness, mean diameter, non-finite count, task metrics."""
        return {k: v for k, v in self.row.items() if k != "generation"}


class Hook:
    """Callbacks of a run; each does nothing until overridden.

    A run calls :meth:`start_of_run` once ``run()`` begins (``run.generation`` is where it
    starts: 0, or the checkpoint's generation when ``run.resumed``), then per generation
    :meth:`before_generation` and :meth:`after_generation`, and at the end :meth:`end_of_run`
    (the summary written) or, if ``run()`` raises instead (Ctrl-C, a failed write, an error of
    the task or of a hook), :meth:`interrupted`. A generation is handed to ``after_generation``
    only once it is recorded and checkpointed, so after a resume no hook sees it again.
    """

    def start_of_run(self, run: Run) -> None:
        """``run()`` has begun: the directory is the run's, its first checkpoint written."""

    def before_generation(self, run: Run, generation: int) -> None:
        """Generation ``generation`` is about to be asked for and evaluated."""

    def after_generation(self, run: Run, result: GenerationResult) -> None:
        """Generation ``result.generation`` is evaluated, told, recorded and checkpointed."""

    def end_of_run(self, run: Run, summary: dict[str, Any]) -> None:
        """The run is over (solved or at its epochs) and ``summary`` written."""

    def interrupted(self, run: Run, error: BaseException) -> None:
        """``run()`` is raising ``error``; what was checkpointed can be resumed."""


EVENTS = ("start_of_run", "before_generation", "after_generation", "end_of_run", "interrupted")


class _Adapted(Hook):
    """An object with some of :class:`Hook`'s methods, not derived from it: those are called."""

    def __init__(self, hook: object, methods: dict[str, Any]) -> None:
        self.hook = hook
        for name, method in methods.items():
            setattr(self, name, method)

    def __repr__(self) -> str:
        return f"as_hook({self.hook!r})"


def as_hook(hook: object) -> Hook:
    """``hook`` as a :class:`Hook`: itself if it is one, otherwise its methods of
    :data:`EVENTS` (a :class:`RunError` if it has none: it would never be called)."""
    if isinstance(hook, Hook):
        return hook
    methods = {name: getattr(hook, name) for name in EVENTS
               if callable(getattr(hook, name, None))}
    if not methods:
        raise RunError(f"hook {hook!r} has none of the methods {', '.join(EVENTS)}; derive it "
                       f"from senmp.run.Hook")
    return _Adapted(hook, methods)


class Recorder(Hook):
    """The run directory as a hook: the first checkpoint when a run starts, every generation's
    records and then its checkpoint, the summary at the end (each write checked and one
    :class:`RunError` naming the file if it fails). :class:`Run` calls it first."""

    def __init__(self, directory: RunDirectory) -> None:
        self.directory = directory

    def start_of_run(self, run: Run) -> None:
        if run.generation == 0:  # resumable before the first generation ends
            with interrupts.deferred():
                self.checkpoint(run)

    def after_generation(self, run: Run, result: GenerationResult) -> None:
        """Append the generation's blocks and row, then replace the checkpoint."""
        ev = result.evaluation
        keys = (*LOGS, *run.task.recorded_extras)
        logs = {k: ev.extras[k] for k in keys if k in ev.extras}
        fitness = np.asarray(ev.fitness, dtype=np.float64)
        self.directory.append(result.row, result.population, fitness, logs)
        self.checkpoint(run)

    def end_of_run(self, run: Run, summary: dict[str, Any]) -> None:
        self.directory.write_summary(summary)

    def checkpoint(self, run: Run) -> None:
        """Replace the checkpoint with the run's search, run and task state as they are."""
        self.directory.write_checkpoint(run.search.state_dict(), run.state.to_header(),
                                        run.task.state_dict(), run.config_xml)
