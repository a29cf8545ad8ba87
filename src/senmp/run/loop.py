"""The training loop: evaluate, record, checkpoint, migrate — until solved or out of epochs."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from senmp import __version__
from senmp.config import Config
from senmp.errors import RunError
from senmp.model.genome import diameters, population_sha256
from senmp.model.network import NetworkSpec
from senmp.run.evaluators import Evaluator, make_evaluator
from senmp.run.records import LOGS, RunDirectory
from senmp.search.base import Search, make_search, restore_search
from senmp.search.senmp import evaluation_generator
from senmp.tasks.base import Evaluation, Task, make_task

if TYPE_CHECKING:
    from senmp.tasks.function import Fitness


@dataclass
class GenerationResult:
    """What one evaluated generation gave, handed to ``after_generation`` hooks."""

    generation: int
    evaluations: int
    population: np.ndarray
    evaluation: Evaluation
    diameters: np.ndarray
    row: dict[str, float]
    solution_index: int | None


class Hook(Protocol):
    """Callbacks around each generation; implement any subset."""

    def before_generation(self, run: Run, generation: int) -> None: ...

    def after_generation(self, run: Run, result: GenerationResult) -> None: ...

    def end_of_run(self, run: Run, summary: dict[str, Any]) -> None: ...


def _task_of(config: Config, spec: NetworkSpec, task: Task | None,
             fitness: Fitness | None) -> Task:
    """The given task, a :class:`FunctionTask` of ``fitness``, or the registered system's."""
    if task is not None and fitness is not None:
        raise RunError("give a task or a fitness function, not both")
    if fitness is not None:
        from senmp.tasks.function import FunctionTask

        return FunctionTask(fitness, config, spec)
    return task if task is not None else make_task(config, spec)


def fresh_seed() -> int:
    """A seed from fresh OS entropy (recorded in the run so that it can be repeated)."""
    return int(np.random.SeedSequence().entropy % (2**63))


class Run:
    """One SENMP run of a configuration, optionally recorded in a run directory.

    ``run()`` evaluates generation after generation; with a directory, every evaluated
    generation is appended to the records and checkpointed, and :meth:`resume` continues from
    the last checkpoint exactly as if the run had never stopped.
    """

    def __init__(
        self,
        config: Config,
        *,
        seed: int | None = None,
        out: str | Path | None = None,
        workers: int | None = 1,
        backend: str = "local",
        hooks: tuple[Hook, ...] | list[Hook] = (),
        initial_population: np.ndarray | None = None,
        task: Task | None = None,
        fitness: Fitness | None = None,
        _directory: RunDirectory | None = None,
    ) -> None:
        if seed is None:
            seed = config.senmp.seed if config.senmp.seed is not None else fresh_seed()
        self.config = config.with_seed(seed)
        self.seed = seed
        self.spec = NetworkSpec.from_config(self.config.network)
        self.task = _task_of(self.config, self.spec, task, fitness)
        self.task_given = task is not None or fitness is not None  # not rebuilt in workers
        self.workers = workers
        self.backend = backend
        self.hooks = list(hooks)
        if initial_population is not None:
            expected = (self.config.senmp.configs, self.spec.n, 6)
            if initial_population.shape != expected:
                raise RunError(f"the initial ensemble has shape {initial_population.shape}, "
                               f"this configuration needs {expected}")
        self.search: Search = make_search(self.config, self.spec, seed, initial_population)
        self.directory = _directory
        if out is not None and _directory is None:
            self.directory = RunDirectory.create(out, self.config)
        self.state: dict[str, Any] = {
            "seed": seed, "generation": 0, "evaluations": 0, "best_fitness": None,
            "solved": False, "solved_generation": None, "solved_evaluations": None,
            "milestones": {}, "wall_seconds": 0.0, "finished": False,
        }
        self.final_population: np.ndarray | None = None

    # -- resuming ------------------------------------------------------------------------------
    @classmethod
    def resume(cls, path: str | Path, *, workers: int | None = 1, backend: str = "local",
               hooks: tuple[Hook, ...] | list[Hook] = (), task: Task | None = None,
               fitness: Fitness | None = None) -> Run:
        """The run recorded in ``path``, positioned after its last checkpointed generation
        (a run of a task or fitness function given in Python needs it again)."""
        directory = RunDirectory(path)
        search_state, run_state, task_state = directory.read_checkpoint()
        config = directory.config()
        run = cls(config, seed=run_state["seed"], workers=workers, backend=backend,
                  hooks=hooks, task=task, fitness=fitness, _directory=directory)
        run.search = restore_search(search_state, str(directory.path / "checkpoint.npz"),
                                    config.senmp.method)
        run.state = run_state
        run.task.load_state_dict(task_state)
        if run_state["finished"]:
            run.final_population = run.search.ask()  # the last ensemble, evaluated, not told
        directory.truncate(run_state["generation"])
        return run

    # -- the loop ------------------------------------------------------------------------------
    @property
    def generation(self) -> int:
        return int(self.state["generation"])

    @property
    def finished(self) -> bool:
        return bool(self.state["finished"])

    def run(self, epochs: int | None = None) -> dict[str, Any]:
        """Run until solved (with ``stopifoptimal``) or ``epochs`` generations; the summary."""
        epochs = epochs or self.config.epochs
        evaluator = make_evaluator(self.config, self.task, self.workers, self.backend,
                                   rebuildable=not self.task_given)
        wall0, started = self.state["wall_seconds"], time.perf_counter()
        try:
            while not self.finished and self.generation < epochs:
                self._generation(evaluator, epochs, wall0, started)
        finally:
            evaluator.close()
        if not self.finished:  # epochs lowered below the configured ones on a resume
            self.state["finished"] = True
        summary = self.summary()
        if self.directory is not None:
            self.directory.write_summary(summary)
        for hook in self.hooks:
            if hasattr(hook, "end_of_run"):
                hook.end_of_run(self, summary)
        return summary

    def _generation(self, evaluator: Evaluator, epochs: int, wall0: float,
                    started: float) -> None:
        g = self.generation + 1
        for hook in self.hooks:
            if hasattr(hook, "before_generation"):
                hook.before_generation(self, g)
        population = self.search.ask()
        size = population.shape[0]
        draws = self.task.draw(size, evaluation_generator(self.seed, g))
        ev = evaluator.evaluate(population, draws).sanitised()  # NaN/inf: fitness 0, unsolved
        fitness = np.asarray(ev.fitness, dtype=np.float64)
        st = self.state
        before = st["evaluations"]
        index = self.task.solution_index(ev)
        evaluations = before + size
        if index is not None and not st["solved"]:
            st.update(solved=True, solved_generation=g, solved_evaluations=before + index + 1)
        stop = index is not None and self.task.stop_if_optimal
        if stop:
            evaluations = before + index + 1
        for name, hit in self.task.milestones(ev).items():
            if hit and st["milestones"].get(name) is None:
                st["milestones"][name] = g
            st["milestones"].setdefault(name, None)
        best = float(fitness.max())
        st["best_fitness"] = best if st["best_fitness"] is None else max(st["best_fitness"], best)
        diam = diameters(population)
        row: dict[str, float] = {
            "generation": g, "evaluations": evaluations, "best_fitness": best,
            "mean_fitness": float(fitness.mean()), "min_fitness": float(fitness.min()),
            "mean_diameter": float(diam.mean()),
            "nonfinite": int(np.count_nonzero(ev.extras["nonfinite"])),
        }
        row.update(self.task.metrics(ev))
        st["generation"], st["evaluations"] = g, evaluations
        self.final_population = population
        if stop or g >= epochs:
            st["finished"] = True
        else:
            self.search.tell(fitness)
        st["wall_seconds"] = wall0 + time.perf_counter() - started
        if self.directory is not None:
            keys = (*LOGS, *self.task.recorded_extras)
            logs = {k: ev.extras[k] for k in keys if k in ev.extras}
            self.directory.append(row, population, fitness, logs)
            self.directory.write_checkpoint(self.search.state_dict(), st, self.task.state_dict())
        result = GenerationResult(g, evaluations, population, ev, diam, row, index)
        for hook in self.hooks:
            if hasattr(hook, "after_generation"):
                hook.after_generation(self, result)

    def summary(self) -> dict[str, Any]:
        st = self.state
        pop = self.final_population
        return {
            "senmp_version": __version__,
            "system": self.config.system.tag,
            "method": self.config.senmp.method,
            "seed": st["seed"],
            "epochs": self.config.epochs,
            "population_size": self.config.senmp.configs,
            "generations": st["generation"],
            "evaluations": st["evaluations"],
            "solved": st["solved"],
            "solved_generation": st["solved_generation"],
            "solved_evaluations": st["solved_evaluations"],
            "best_fitness": st["best_fitness"],
            "milestones": st["milestones"],
            "wall_seconds": round(float(st["wall_seconds"]), 3),
            "final_population_sha256": population_sha256(pop) if pop is not None else None,
        }


def run(config: Config, **kwargs: Any) -> dict[str, Any]:
    """Run ``config`` to the end and return its summary (see :class:`Run` for the options)."""
    epochs = kwargs.pop("epochs", None)
    return Run(config, **kwargs).run(epochs)
