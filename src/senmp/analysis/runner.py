"""The runs of an analysis: every (case, seed) run at once, on a local pool or a Ray cluster.

An analysis (``senmp analysis NAME``) is a set of *cases* — one configuration per table row and
system — each run with the same seeds. Each case is a sweep directory of ``senmp.run.sweep``
(``DIR/runs/<case>/``: the case's ``config.xml``, one ``seed-S`` run directory per seed,
``runs.csv`` and ``sweep.json``), so a rerun with the same ``--out`` reuses finished runs,
resumes interrupted ones and starts missing ones, and ``senmp sweep`` or ``senmp plot`` work on
any of them. Unlike one ``senmp sweep`` per case, all runs of the analysis share one pool (or
one set of Ray tasks) and one progress display.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Future, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

from senmp._optional import require
from senmp._procs import process_pool
from senmp.config import Config, config_to_xml
from senmp.errors import SenmpError
from senmp.run.sweep import (
    TABLE,
    _adopt,
    _one,
    _plan,
    _stop,
    _write_table,
    check_writable,
    make_directory,
    pool_size,
    summarise,
)

RUNS = "runs"


@dataclass(frozen=True)
class Case:
    """One configuration of an analysis: the table row ``row`` (its printed key) of
    ``system`` (``dpv``, ``dpnv``, ``navigation``); ``label`` names its directory."""

    row: str
    system: str
    label: str
    config: Config


@dataclass(frozen=True)
class Job:
    """One run of a case: new, or resumed from its directory. ``source`` (a run directory and
    one of its generations) starts a new run from that generation's evaluated ensemble and the
    neuron state the source run left (``senmp run --from``)."""

    case: Case
    seed: int
    out: Path
    resume: bool
    source: tuple[str, int] | None = None


Progress = Callable[[Case, dict[str, Any]], None]


def case_directory(base: Path, case: Case) -> Path:
    return base / RUNS / case.label


Seeds = Sequence[int] | Mapping[str, Sequence[int]]
"""The seeds of every case, or each case's own (by label)."""


def plan(cases: Sequence[Case], seeds: Seeds, base: Path,
         sources: Mapping[str, tuple[str, int]] | None = None
         ) -> tuple[dict[str, list[dict[str, Any]]], list[Job]]:
    """Each case's finished rows and the runs still to do; creates the case directories and
    refuses one that holds another configuration. ``sources`` gives a case (by label) the
    ensemble its new runs start from."""
    done: dict[str, list[dict[str, Any]]] = {}
    jobs: list[Job] = []
    for case in cases:
        d = case_directory(base, case)
        make_directory(d)
        check_writable(d)
        xml = config_to_xml(case.config)
        _adopt(d, xml)
        own = seeds[case.label] if isinstance(seeds, Mapping) else seeds
        finished, resume, start = _plan(d, list(own), xml)
        done[case.label] = list(finished.values())
        source = (sources or {}).get(case.label)
        jobs += [Job(case, s, d / f"seed-{s}", s in resume, source) for s in [*resume, *start]]
    return done, jobs


def run_cases(cases: Sequence[Case], seeds: Seeds, base: Path, *, workers: int,
              backend: str = "local", progress: Progress | None = None,
              sources: Mapping[str, tuple[str, int]] | None = None,
              loggers: Sequence[str] = ()) -> dict[str, list[dict[str, Any]]]:
    """Run every case with every seed (or its own seeds) into ``base`` (continuing what is
    there) and return each case's run rows by label, sorted by seed; ``loggers``
    (``KIND:TARGET`` texts, :mod:`senmp.run.loggers`) log each run. The caller holds
    ``base``'s lock."""
    if backend not in ("local", "ray"):
        raise SenmpError(f"unknown backend '{backend}' (known: local, ray)")
    done, jobs = plan(cases, seeds, base, sources)
    by_label = {case.label: case for case in cases}
    if progress is not None:
        for label, rows in done.items():
            for row in rows:
                progress(by_label[label], row)

    def finished(job: Job, row: dict[str, Any]) -> None:
        done[job.case.label].append(row)
        if progress is not None:
            progress(job.case, row)

    execute = _run_ray if backend == "ray" else _run_local
    try:
        execute(jobs, max(1, workers), finished, tuple(loggers))
    finally:
        for case in cases:  # what has finished is on disk even after Ctrl-C
            _write_case_tables(case_directory(base, case), done[case.label])
    for rows in done.values():
        rows.sort(key=lambda r: r["seed"])
    return done


def _write_case_tables(d: Path, rows: list[dict[str, Any]]) -> None:
    """The case's ``runs.csv`` and ``sweep.json``, as ``senmp sweep`` writes them."""
    import json

    from senmp._atomic import atomic_write_text

    rows = sorted(rows, key=lambda r: r["seed"])
    _write_table(d / "runs.csv", rows)
    atomic_write_text(d / TABLE, json.dumps({"statistics": summarise(rows), "runs": rows},
                                            indent=2) + "\n")


def _xml(job: Job) -> str:
    return config_to_xml(job.case.config)


def _run_local(jobs: list[Job], workers: int, finished: Callable[[Job, dict[str, Any]], None],
               loggers: tuple[str, ...] = ()) -> None:
    """The runs in a local process pool (forked on Linux), one run per process at a time."""
    if not jobs:
        return
    pool = process_pool(pool_size(workers, len(jobs)))
    try:
        futures: dict[Future[dict[str, Any]], Job] = {
            pool.submit(_one, _xml(j), j.seed, str(j.out), j.resume, j.source, loggers): j
            for j in jobs}
        for fut in as_completed(futures):
            finished(futures[fut], fut.result())
    except BaseException:
        _stop(pool)
        raise
    pool.shutdown()


def _run_ray(jobs: list[Job], workers: int, finished: Callable[[Job, dict[str, Any]], None],
             loggers: tuple[str, ...] = ()) -> None:
    """The runs as Ray tasks (one CPU each), at most ``workers`` at once. The cluster is the
    one ``RAY_ADDRESS`` names, else a local instance; every node must see ``--out`` (a shared
    file system) and have senmp installed."""
    ray = require("ray", "the Ray backend")
    if not jobs:
        return
    if not ray.is_initialized():
        ray.init(include_dashboard=False, log_to_driver=False)
    remote = ray.remote(num_cpus=1, max_retries=0)(_one)
    waiting = list(jobs)
    running: dict[Any, Job] = {}
    try:
        while waiting or running:
            while waiting and len(running) < workers:
                j = waiting.pop(0)
                running[remote.remote(_xml(j), j.seed, str(j.out), j.resume, j.source,
                                      loggers)] = j
            ready, _ = ray.wait(list(running), num_returns=1)
            for ref in ready:
                finished(running.pop(ref), ray.get(ref))
    except BaseException:
        for ref in running:
            ray.cancel(ref, force=True)
        raise


# -- progress --------------------------------------------------------------------------------


class AnalysisProgress:
    """One display for the whole analysis: runs done of all, and per row ``done/runs``
    (solved). A Rich bar on a terminal, else one plain ``senmp:`` line per finished run.
    ``runs_per_case`` is one count for every case or each case's own (by label)."""

    def __init__(self, title: str, cases: Sequence[Case], runs_per_case: int | Mapping[str, int],
                 stream: TextIO | None = None, rich: bool | None = None) -> None:
        self.title = title
        self.runs = {c.label: runs_per_case[c.label] if isinstance(runs_per_case, Mapping)
                     else runs_per_case for c in cases}
        self.per_case = max(self.runs.values(), default=0)
        self.total = sum(self.runs.values())
        self.done = 0
        self.counts = {c.label: [0, 0] for c in cases}  # finished, solved
        self.names = {c.label: _short(c) for c in cases}
        self.stream = stream or sys.stderr
        self.start = time.perf_counter()
        self.bar: Any = None
        if rich if rich is not None else self.stream.isatty():
            self._start_rich()

    def _start_rich(self) -> None:
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeElapsedColumn
        from rich.progress import Progress as Bar

        console = Console(file=self.stream)
        self.bar = Bar(TextColumn("[bold]{task.description}"), BarColumn(bar_width=16),
                       MofNCompleteColumn(), TimeElapsedColumn(),
                       TextColumn("{task.fields[counts]}"), console=console)
        self.task = self.bar.add_task(self.title, total=self.total, counts=self.count_text())
        self.bar.start()

    def count_text(self) -> str:
        """``row done/runs (solved)`` for every case, e.g. ``dpnv 0.1 3/20 (3)`` (one run a
        case, as the plasticity study's: only the runs done and solved)."""
        if self.per_case == 1:
            solved = sum(s for _, s in self.counts.values())
            return f"{self.done} of {self.total} runs" + (f", {solved} solved" if solved else "")
        return "  ".join(f"{self.names[k]} {n}/{self.runs[k]} ({s})"
                         for k, (n, s) in self.counts.items())

    def __call__(self, case: Case, row: dict[str, Any]) -> None:
        self.done += 1
        count = self.counts[case.label]
        count[0] += 1
        count[1] += bool(row.get("solved"))
        if self.bar is not None:
            self.bar.update(self.task, completed=self.done, counts=self.count_text())
            return
        how = {"reused": " (finished earlier)", "resumed": " (resumed)"}.get(
            row.get("sweep_run", ""), "")
        if row.get("solved"):
            result = f"solved in generation {row['solved_generation']}"
        elif case.system == "navigation":  # no solution criterion: how far it got
            best = row.get("best_fitness")
            result = (f"{row['generations']} generations, best fitness "
                      f"{best if best is None else f'{best:.3g}'}")
        else:
            result = f"not solved in {row['generations']} generations"
        solved = "" if case.system == "navigation" else f", {count[1]} solved"
        print(f"senmp: {self.title} [{self.done}/{self.total}] {self.names[case.label]} "
              f"seed {row['seed']}: {result}{how}; this row {count[0]}/{self.runs[case.label]} "
              f"done{solved}", file=self.stream, flush=True)

    def stop(self) -> None:
        if self.bar is not None:
            self.bar.stop()
            self.bar = None


def _short(case: Case) -> str:
    return f"{case.system} {case.row}"

