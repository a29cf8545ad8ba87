"""The training loop: evaluate, record, checkpoint, migrate — until solved or out of epochs."""

from __future__ import annotations

import contextlib
import math
import signal
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from senmp import __version__, interrupts
from senmp.config import Config, config_to_xml
from senmp.errors import RunError
from senmp.model.genome import diameters, gene_problem, population_sha256
from senmp.model.network import NetworkSpec
from senmp.run.evaluators import Evaluator, check_backend, make_evaluator
from senmp.run.records import CHECKPOINT, CONFIG, LOGS, SUMMARY, RunDirectory, first_change
from senmp.search.base import Search, make_search, restore_search
from senmp.search.streams import evaluation_generator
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


EXIST_OK = ("error", "resume")
"""What ``Run(out=D)`` does when ``D`` already holds a run: refuse it, or continue it."""


def fresh_seed() -> int:
    """A seed from fresh OS entropy (recorded in the run so that it can be repeated)."""
    entropy = np.random.SeedSequence().entropy  # an int when drawn from the OS
    assert isinstance(entropy, int)
    return entropy % (2**63)


class Run:
    """One SENMP run of a configuration, optionally recorded in a run directory.

    ``run()`` evaluates generation after generation; with a directory, every evaluated
    generation is appended to the records and checkpointed, and :meth:`resume` continues from
    the last checkpoint exactly as if the run had never stopped. A run with a directory owns
    it (:class:`~senmp.run.lock.DirectoryLock`) from construction until ``run()`` returns or
    raises, or until :meth:`close` (also a context manager).

    ``exist_ok`` says what a run with ``out`` does when ``out`` already holds a run:
    ``'error'`` (the default) refuses it, ``'resume'`` continues it (:meth:`resume`) when it
    is the run of this configuration and seed, so that a script can simply be run again.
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
        exist_ok: str = "error",
        _directory: RunDirectory | None = None,
    ) -> None:
        check_backend(backend)  # before anything is built or written
        if exist_ok not in EXIST_OK:
            raise ValueError(f"exist_ok={exist_ok!r}: one of {', '.join(map(repr, EXIST_OK))}")
        if exist_ok == "resume" and out is not None and _directory is None and (
                Path(out) / CONFIG).is_file():
            self._continue_existing(config, seed, out, workers=workers, backend=backend,
                                    hooks=hooks, task=task, fitness=fitness)
            return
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
            problem = gene_problem(initial_population)
            if problem is not None:
                raise RunError(f"the initial ensemble: {problem}; a run starts only from an "
                               f"ensemble that a search could have made")
        self.search: Search = make_search(self.config, self.spec, seed, initial_population)
        self.config_xml = config_to_xml(self.config)
        self.directory = _directory
        if out is not None and _directory is None:
            self.directory = RunDirectory.create(out, self.config)
        self.state: dict[str, Any] = {
            "seed": seed, "generation": 0, "evaluations": 0, "best_fitness": None,
            "solved": False, "solved_generation": None, "solved_evaluations": None,
            "milestones": {}, "wall_seconds": 0.0, "finished": False, "epochs": None,
        }
        self.final_population: np.ndarray | None = None

    def _continue_existing(self, config: Config, seed: int | None, out: str | Path,
                           **given: Any) -> None:
        """Become the run recorded in ``out`` (``exist_ok='resume'``), if it is this one."""
        recorded = Run.resume(out, **given)
        want = config if seed is None else config.with_seed(seed)
        if want.senmp.seed is None:  # no seed asked for: the recorded run's
            want = want.with_seed(recorded.seed)
        if config_to_xml(want) != recorded.config_xml:
            recorded.close()
            change = first_change(recorded.config_xml, config_to_xml(want),
                                  Path(out) / CONFIG)
            raise RunError(f"{change} (the run there is not this one, so exist_ok='resume' "
                           f"cannot continue it); choose another out=")
        self.__dict__.update(recorded.__dict__)

    # -- resuming ------------------------------------------------------------------------------
    @classmethod
    def resume(cls, path: str | Path, *, workers: int | None = 1, backend: str = "local",
               hooks: tuple[Hook, ...] | list[Hook] = (), task: Task | None = None,
               fitness: Fitness | None = None) -> Run:
        """The run recorded in ``path``, positioned after its last checkpointed generation
        (a run of a task or fitness function given in Python needs it again).

        Takes the directory's lock before reading or cutting anything; a directory whose run
        stopped before its first checkpoint starts again from generation 1 with its seed.
        """
        check_backend(backend)  # before the directory is locked or cut
        directory = RunDirectory.open(path)
        given = {"task": task, "fitness": fitness}
        try:
            if not directory.has_checkpoint():
                return cls._restart(directory, workers, backend, hooks, given)
            return cls._continue(directory, workers, backend, hooks, given)
        except BaseException:
            directory.close()
            raise

    @classmethod
    def _restart(cls, directory: RunDirectory, workers: int | None, backend: str,
                 hooks: tuple[Hook, ...] | list[Hook], given: dict[str, Any]) -> Run:
        """A directory with ``config.xml`` but no checkpoint: the run from its beginning."""
        if directory.recorded_generations() > 1:  # records a checkpoint should have covered
            raise RunError(f"{directory.path}: records of several generations but no "
                           f"{CHECKPOINT}; the run cannot be resumed")
        config = directory.config()
        if config.senmp.seed is None:
            raise RunError(f"{directory.path / 'config.xml'}: no seed recorded and no "
                           f"{CHECKPOINT}; the run cannot be resumed")
        directory.truncate(0)
        return cls(config, seed=config.senmp.seed, workers=workers, backend=backend,
                   hooks=hooks, _directory=directory, **given)

    @classmethod
    def _continue(cls, directory: RunDirectory, workers: int | None, backend: str,
                  hooks: tuple[Hook, ...] | list[Hook], given: dict[str, Any]) -> Run:
        search_state, run_state, task_state, stored = directory.read_checkpoint()
        config = directory.check_config(stored) if stored is not None else directory.config()
        where = directory.path / CHECKPOINT
        _check_run_state(where, run_state, config, directory.recorded_generations())
        run = cls(config, seed=run_state["seed"], workers=workers, backend=backend,
                  hooks=hooks, _directory=directory, **given)
        run.search = _search_from_state(where, search_state, run)
        run.state = {"epochs": None, **run_state}
        try:
            run.task.load_state_dict(task_state)
        except Exception as exc:
            raise RunError(f"{where}: task state does not fit this configuration "
                           f"({type(exc).__name__}: {exc}); the run cannot be resumed "
                           f"from it") from None
        if run_state["finished"]:
            run.final_population = run.search.ask()  # the last ensemble, evaluated, not told
        directory.truncate(run_state["generation"])
        if run.finished and not (directory.path / SUMMARY).exists():
            directory.write_summary(run.summary())  # a write that failed at the end
        return run

    # -- ownership -----------------------------------------------------------------------------
    def close(self) -> None:
        """Give up the run directory (``run()`` does so when it returns or raises)."""
        if self.directory is not None:
            self.directory.close()

    def __enter__(self) -> Run:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- the loop ------------------------------------------------------------------------------
    @property
    def generation(self) -> int:
        return int(self.state["generation"])

    @property
    def finished(self) -> bool:
        return bool(self.state["finished"])

    def run(self, epochs: int | None = None) -> dict[str, Any]:
        """Run until solved (with ``stopifoptimal``) or ``epochs`` generations; the summary.

        ``epochs`` defaults to the bound of the run so far (the configuration's for a new
        run); the bound used is recorded in the state and the summary.
        """
        epochs = int(epochs or self.state.get("epochs") or self.config.epochs)
        self.state["epochs"] = epochs
        try:
            with _file_size_limit_as_error():
                if self.directory is not None:
                    self.directory.acquire()
                    if self.generation == 0:  # resumable before the first generation ends
                        with interrupts.deferred():
                            self._checkpoint(self.search.state_dict())
                self._loop(epochs)
                if not self.finished:  # epochs lowered below the configured ones on a resume
                    self.state["finished"] = True
                summary = self.summary()
                if self.directory is not None:
                    self.directory.write_summary(summary)
        finally:
            self.close()
        for hook in self.hooks:
            if hasattr(hook, "end_of_run"):
                hook.end_of_run(self, summary)
        return summary

    def _loop(self, epochs: int) -> None:
        self.task.prepare()
        evaluator = make_evaluator(self.config, self.task, self.workers, self.backend,
                                   rebuildable=not self.task_given)
        wall0, started = self.state["wall_seconds"], time.perf_counter()
        try:
            while not self.finished and self.generation < epochs:
                self._generation(evaluator, epochs, wall0, started)
        finally:
            evaluator.close()

    def _checkpoint(self, search_state: dict[str, Any]) -> None:
        assert self.directory is not None
        self.directory.write_checkpoint(search_state, self.state, self.task.state_dict(),
                                        self.config_xml)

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
        # under the command line's signal handling a Ctrl-C waits until the generation is
        # recorded, checkpointed and reported (library use: no handler, nothing changes)
        with interrupts.deferred():
            if self.directory is not None:
                keys = (*LOGS, *self.task.recorded_extras)
                logs = {k: ev.extras[k] for k in keys if k in ev.extras}
                self.directory.append(row, population, fitness, logs)
                self._checkpoint(self.search.state_dict())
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
            "epochs": st.get("epochs") or self.config.epochs,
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


@contextlib.contextmanager
def _file_size_limit_as_error() -> Iterator[None]:
    """A write beyond ``ulimit -f`` fails with EFBIG (a :class:`RunError` saying how to resume)
    instead of SIGXFSZ killing the process (main thread only: signals live there)."""
    if not hasattr(signal, "SIGXFSZ") or threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGXFSZ, previous if previous is not None else signal.SIG_DFL)


def _bad_checkpoint(where: Path, what: str) -> RunError:
    return RunError(f"{where}: {what}; the run cannot be resumed from it")


def _check_run_state(where: Path, st: dict[str, Any], config: Config, recorded: int) -> None:
    """Refuse a run state that a checkpoint written by :class:`Run` cannot hold."""
    def count(key: str) -> int:
        v = st.get(key)
        if not isinstance(v, int) or isinstance(v, bool) or v < 0:
            raise _bad_checkpoint(where, f"'{key}' is {v!r}, not a count")
        return v

    for key in ("seed", "generation", "evaluations"):
        count(key)
    for key in ("finished", "solved"):
        if not isinstance(st.get(key), bool):
            raise _bad_checkpoint(where, f"'{key}' is {st.get(key)!r}, not true or false")
    if not isinstance(st.get("milestones"), dict):
        raise _bad_checkpoint(where, "'milestones' is missing")
    for key in ("best_fitness", "wall_seconds"):
        v = st.get(key)
        if v is not None and (not isinstance(v, (int, float)) or not math.isfinite(v)):
            raise _bad_checkpoint(where, f"'{key}' is {v!r}, not a finite number")
    if config.senmp.seed is not None and st["seed"] != config.senmp.seed:
        raise _bad_checkpoint(where, f"seed {st['seed']} but config.xml says "
                                     f"{config.senmp.seed}")
    if st["generation"] > recorded:
        raise _bad_checkpoint(where, f"generation {st['generation']} but the records hold "
                                     f"only {recorded}")


def _search_from_state(where: Path, state: dict[str, Any], run: Run) -> Search:
    """The search of a checkpoint, if its ensemble and parameters fit the run's configuration."""
    for key, value in state.items():
        if isinstance(value, np.ndarray) and value.dtype.kind == "f" and value.dtype != np.float64:
            raise _bad_checkpoint(where, f"search state {key!r} of dtype {value.dtype}, "
                                         f"not float64")
    search = restore_search(state, str(where), run.config.senmp.method)
    pop = search.ask()
    expected = (run.config.senmp.configs, run.spec.n, 6)
    if pop.dtype != np.float64 or pop.shape != expected:
        raise _bad_checkpoint(where, f"ensemble of shape {pop.shape} and dtype {pop.dtype}, "
                                     f"this configuration needs {expected} float64")
    problem = gene_problem(pop)
    if problem is not None:
        raise _bad_checkpoint(where, f"the ensemble holds an invalid gene ({problem})")
    problem = search.state_problem(run.config)
    if problem is not None:
        raise _bad_checkpoint(where, problem)
    return search
