"""Evaluating an ensemble in this process, in a local process pool, or on a Ray cluster.

Every evaluator splits nothing but the work: each network's result depends only on its genome
and its draws, so one process and many give identical results.
"""

from __future__ import annotations

import os
import sys
from typing import Protocol

import numpy as np

from senmp._optional import require
from senmp._procs import process_pool
from senmp.config import Config, config_to_xml, loads_config
from senmp.errors import advice
from senmp.tasks.base import Evaluation, Task, make_task


class Evaluator(Protocol):
    """What the run loop needs: evaluate an ensemble given its draws; release resources."""

    def evaluate(self, population: np.ndarray, draws: np.ndarray | None) -> Evaluation: ...

    def close(self) -> None: ...


class LocalEvaluator:
    """Evaluate in this process with the run's own task."""

    def __init__(self, task: Task) -> None:
        self.task = task

    def evaluate(self, population: np.ndarray, draws: np.ndarray | None) -> Evaluation:
        return self.task.evaluate(population, draws)

    def close(self) -> None:
        pass


_WORKER_TASK: Task | None = None


def _init_worker(xml: str) -> None:
    global _WORKER_TASK
    _WORKER_TASK = make_task(loads_config(xml, "<run config>"))


def _evaluate_chunk(population: np.ndarray, draws: np.ndarray | None) -> Evaluation:
    assert _WORKER_TASK is not None
    return _WORKER_TASK.evaluate(population, draws)


def chunk_bounds(size: int, parts: int) -> list[tuple[int, int]]:
    """Contiguous, nearly equal ``(start, stop)`` chunks of ``range(size)``."""
    parts = max(1, min(parts, size))
    edges = np.linspace(0, size, parts + 1).round().astype(int)
    return [(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:], strict=True) if b > a]


class ProcessPoolEvaluator:
    """Evaluate contiguous chunks of the ensemble in ``workers`` local processes.

    Each worker builds its own task from the configuration once; works from a script or a
    notebook (processes are forked on Linux, spawned elsewhere) and dies with this process
    (:func:`senmp._procs.process_pool`).
    """

    def __init__(self, config: Config, workers: int) -> None:
        self.workers = workers
        self.pool = process_pool(workers, _init_worker, (config_to_xml(config),))

    def evaluate(self, population: np.ndarray, draws: np.ndarray | None) -> Evaluation:
        bounds = chunk_bounds(population.shape[0], self.workers)
        futures = [
            self.pool.submit(_evaluate_chunk, population[a:b],
                             None if draws is None else draws[a:b])
            for a, b in bounds
        ]
        return Evaluation.concat([f.result() for f in futures])

    def close(self) -> None:
        self.pool.shutdown(cancel_futures=True)


class RayEvaluator:
    """Evaluate chunks on Ray actors, each holding its own task (``pip install senmp[ray]``).

    ``address`` is passed to ``ray.init`` (``None``: the cluster named by ``RAY_ADDRESS``, else
    a local instance).
    """

    def __init__(self, config: Config, workers: int, address: str | None = None) -> None:
        ray = require("ray", "the Ray backend")
        self.ray = ray
        if not ray.is_initialized():
            ray.init(address=address, include_dashboard=False, log_to_driver=False)
        xml = config_to_xml(config)

        @ray.remote
        class _Worker:
            def __init__(self, xml: str) -> None:
                _init_worker(xml)

            def evaluate(self, population, draws):  # type: ignore[no-untyped-def]
                return _evaluate_chunk(population, draws)

        self.actors = [_Worker.remote(xml) for _ in range(workers)]  # type: ignore[attr-defined]

    def evaluate(self, population: np.ndarray, draws: np.ndarray | None) -> Evaluation:
        bounds = chunk_bounds(population.shape[0], len(self.actors))
        refs = [actor.evaluate.remote(population[a:b], None if draws is None else draws[a:b])
                for actor, (a, b) in zip(self.actors, bounds, strict=False)]
        return Evaluation.concat(self.ray.get(refs))

    def close(self) -> None:
        for actor in self.actors:
            self.ray.kill(actor)


def default_workers() -> int:
    """All cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def usable_workers(asked: int | None, work: int, what: str, backend: str = "local") -> int:
    """Processes worth starting for ``work`` independent pieces (networks of an ensemble, runs):
    at most ``work`` and, on this machine, its cores; ``asked`` ``None``: as many as that.
    Asking for more is answered by one line on stderr saying how many are used and why (a
    forked pool starts every worker at once, whether or not there is work for it)."""
    cores = default_workers() if backend == "local" else None
    usable = max(1, min(work, cores) if cores is not None else work)
    if asked is None or asked <= usable:
        return usable if asked is None else asked
    why = (f"{what}" if cores is None or work <= cores
           else f"this machine has {cores} core{'s' if cores != 1 else ''}")
    asked_for = advice(f"--workers {asked}", f"workers={asked}")
    print(f"senmp: {asked_for}: using {usable} ({why})", file=sys.stderr, flush=True)
    return usable


BACKENDS = ("local", "ray")


def check_backend(backend: str) -> None:
    """``backend`` known and its package installed (one line naming the extra otherwise):
    a run checks this before it creates anything in its directory."""
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r} (known: 'local', 'ray')")
    if backend == "ray":
        require("ray", "the Ray backend")


def make_evaluator(config: Config, task: Task, workers: int | None,
                   backend: str = "local", rebuildable: bool = True) -> Evaluator:
    """The evaluator for ``workers`` processes (``None``: all cores where the task gains), at
    most one per network of the ensemble and, locally, per core (:func:`usable_workers`).

    Workers build their task from the configuration, through the system's registration; a task
    object given to the run (``rebuildable=False``) is evaluated in this process only.
    """
    check_backend(backend)
    size = config.senmp.configs
    if workers is None:
        worthwhile = rebuildable and getattr(task, "parallel_worthwhile", False)
        workers = min(default_workers(), size) if worthwhile else 1
    elif workers < 1:
        raise ValueError("workers must be at least 1")
    else:
        workers = usable_workers(workers, size, f"the ensemble has {size} networks", backend)
    if workers == 1 or not task.parallel_safe:
        return LocalEvaluator(task)
    if not rebuildable:
        from senmp.errors import RunError

        raise RunError(f"a task given as a Python object ({type(task).__name__}) is evaluated in "
                       f"this process only: use workers=1, or register its system (a "
                       f"SystemSpec, docs/architecture.md 'Adding a task') for {workers} workers")
    if backend == "ray":
        return RayEvaluator(config, workers)
    return ProcessPoolEvaluator(config, workers)
