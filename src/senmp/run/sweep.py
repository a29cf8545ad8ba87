"""Many seeded runs of one configuration, in parallel, with their statistics.

``senmp sweep FILE --seeds 1-100`` runs every seed in its own process (each run evaluates
serially), writes one CSV row and one JSON summary per run, and prints the mean, sd and median
of the generation and evaluations of first solution and of every milestone.

A sweep directory holds the swept ``config.xml`` (with ``--epochs`` applied: what ran) and one
run directory ``seed-S`` per seed. Sweeping into it again continues the sweep: finished runs
(``seed-S/summary.json``) are reused, interrupted ones resumed, missing ones started; a directory
that is not a sweep of the same configuration is refused, and so is a ``seed-S`` whose records
are not the run the sweep makes for that seed (:func:`check_run`).

``wall_seconds`` statistics leave out each worker process's first run, which includes compiling
the kernels; those runs are summarised apart as ``first_run_wall_seconds`` (the row key
``first_run`` says which runs they are).
"""

from __future__ import annotations

import contextlib
import csv
import io
import itertools
import json
import math
import os
import re
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

import numpy as np

from senmp._atomic import atomic_write_text
from senmp._procs import process_pool
from senmp.config import Config, config_to_xml, loads_config
from senmp.config.schema import comma_items, listing, quoted
from senmp.errors import ConfigError, RunError, SenmpError, advice
from senmp.run.lock import LOCK_FILE, DirectoryLock
from senmp.run.loggers import make_loggers

CONFIG = "config.xml"
SUMMARY = "summary.json"
TABLE = "sweep.json"


MAX_SEEDS = 100_000
"""The most seeds a sweep takes (and an analysis per value, a benchmark per method): far beyond
any study of the thesis, and checked before a list of seeds is made."""
_SEED_ITEM = re.compile(r"\s*([0-9]+)\s*(?:-\s*([0-9]+)\s*)?", re.ASCII)


def parse_seeds(text: str) -> list[int]:
    """``"1-100"``, ``"1,5,9"`` or ``"1-10,20"`` as a list of seeds: at most
    :data:`MAX_SEEDS` of them, each once (a seed given twice is refused: it would be one run
    counted twice)."""
    seeds: list[int] = []
    seen: set[int] = set()
    for part in text.split(","):
        match = _SEED_ITEM.fullmatch(part)
        if match is None or (match[2] is not None and int(match[2]) < int(match[1])):
            raise SenmpError(f"--seeds '{_cut(text)}': expected e.g. 1-100 or 1,5,9 (seeds "
                             f"are whole numbers >= 0)")
        a = int(match[1])
        b = a if match[2] is None else int(match[2])
        if len(seeds) + (b - a + 1) > MAX_SEEDS:
            raise SenmpError(f"--seeds '{_cut(text)}': more than {MAX_SEEDS:,} seeds (at most "
                             f"{MAX_SEEDS:,} runs a sweep)")
        twice = next((s for s in range(a, b + 1) if s in seen), None)
        if twice is not None:
            raise SenmpError(f"--seeds '{_cut(text)}': seed {twice} is given twice (each seed "
                             f"is one run)")
        seeds.extend(range(a, b + 1))
        seen.update(range(a, b + 1))
    return seeds


def _cut(text: str, limit: int = 60) -> str:
    return text if len(text) <= limit else text[:limit - 3] + "..."


def variants(config: Config, spec: str) -> list[tuple[str, Config]]:
    """``"ATTR=V1,V2,..."`` as one configuration per value, for an attribute of ``<senmp>`` or of
    the system element (XML names, values checked as in a file), or ``layerID.size`` for the
    size of the network's layer ``ID`` (``layer1.size=5,10,15``)."""
    from senmp.config.loader import senmp_attrs
    from senmp.config.systems import system_spec

    name, sep, values = spec.partition("=")
    name = name.strip()
    if not sep or not values.strip():
        raise SenmpError(f"--vary '{spec}': expected ATTR=V1,V2,... (e.g. configs=12,24,48)")
    if name.startswith("layer") and name.endswith(".size"):
        return _layer_sizes(config, name, values)
    system_attrs = system_spec(config.system.tag).attrs
    where = {a.name: ("senmp", a) for a in senmp_attrs(config.senmp.method) if a.name != "seed"}
    where.update({a.name: ("system", a) for a in system_attrs})
    if name not in where:
        known = ", ".join(sorted(where))
        raise SenmpError(f"--vary: '{name}' is not an attribute of <senmp> or "
                         f"<{config.system.tag}> (known: {known})")
    element, attr = where[name]
    out = []
    for text in comma_items(values, f"--vary {name}"):
        try:
            value = attr.parse(text)
        except ValueError as exc:
            raise SenmpError(f"--vary {name}: {exc} ({attr.allowed()})") from None
        changed = (config.with_senmp(**{attr.py: value}) if element == "senmp"
                   else config.with_system(**{attr.py: value}))
        out.append((f"{name}={text.strip()}", changed))
    return _distinct(name, values, out)


def _distinct(name: str, values: str, out: list[tuple[str, Config]]
              ) -> list[tuple[str, Config]]:
    """Refuse two ``values`` of one ``--vary`` that are the same configuration (``0.01`` and
    ``1e-2``): it would be one sweep run twice, into two directories."""
    seen: dict[str, str] = {}
    for text, (_, changed) in zip(values.split(","), out, strict=True):
        xml = config_to_xml(changed)
        if xml in seen:
            raise SenmpError(f"--vary {name}: '{seen[xml]}' and '{text.strip()}' are the same "
                             f"value (give each value once)")
        seen[xml] = text.strip()
    return out


def _layer_sizes(config: Config, name: str, values: str) -> list[tuple[str, Config]]:
    """``layerID.size=V1,V2,...``: the network with layer ``ID`` of each size, every variant
    checked as a file is (an input or output layer must keep the system's size)."""
    from dataclasses import replace

    layer_id = name[len("layer"):-len(".size")]
    ids = [layer.id for layer in config.network.layers]
    if layer_id not in ids:
        raise SenmpError(f"--vary {name}: the network has no layer id {quoted(layer_id)} "
                         f"(layers: {listing([quoted(i) for i in ids])})")
    out = []
    for text in comma_items(values, f"--vary {name}"):
        try:
            size = int(text)
            if size < 1:
                raise ValueError
        except ValueError:
            raise SenmpError(f"--vary {name}: '{text.strip()}' is not a layer size "
                             f"(an integer >= 1)") from None
        layers = tuple(replace(layer, size=size) if layer.id == layer_id else layer
                       for layer in config.network.layers)
        changed = config.with_senmp(network=replace(config.network, layers=layers))
        try:
            loads_config(config_to_xml(changed), f"--vary {name}={size}")
        except ConfigError as exc:  # without the generated file's line
            raise SenmpError(f"--vary {name}={size}: {exc.detail}") from None
        out.append((f"{name}={size}", changed))
    return _distinct(name, values, out)


def grid(config: Config, specs: list[str]) -> list[tuple[str, Config]]:
    """The cross product of several ``--vary`` specs, labelled ``ATTR1=V1,ATTR2=V2``."""
    names = [spec.partition("=")[0].strip() for spec in specs]
    for name in names:
        if names.count(name) > 1:
            raise SenmpError(f"--vary: '{name}' is varied twice (give all its values in one "
                             f"--vary {name}=V1,V2,...)")
    cases: list[tuple[str, Config]] = [("", config)]
    for spec in specs:
        variants(config, spec)  # refuse a bad spec once, before the product
        cases = [(f"{label},{more}" if label else more, changed)
                 for label, case in cases for more, changed in variants(case, spec)]
    return cases


_RUNS_IN_PROCESS = itertools.count()


def _one(xml: str, seed: int, out: str | None, resume: bool,
         source: tuple[str, int] | None = None, loggers: tuple[str, ...] = ()
         ) -> dict[str, Any]:
    """One run in a worker process (new, or resumed from ``out``). With ``source`` (a run
    directory and one of its generations) a new run starts from that generation's evaluated
    ensemble and the task state the source left, as ``senmp run --from`` does; a directory
    of such a run that stopped before its first checkpoint is started again from the source.
    ``loggers`` are ``KIND:TARGET`` texts (:mod:`senmp.run.loggers`), each run logged apart."""
    import shutil

    from senmp.run.loop import Run
    from senmp.run.records import CHECKPOINT, RunDirectory, load_run

    first = next(_RUNS_IN_PROCESS) == 0
    if resume and source is not None and not (Path(str(out)) / CHECKPOINT).exists():
        shutil.rmtree(str(out))
        resume = False
    if resume:
        assert out is not None
        summary = Run.resume(out, workers=1, loggers=loggers, quiet=True).run()
        return {**summary, "first_run": first, "sweep_run": "resumed"}
    config = loads_config(xml, "<sweep config>")
    if source is None:
        summary = Run(config, seed=seed, out=out, workers=1, loggers=loggers,
                      quiet=True).run()
        return {**summary, "first_run": first, "sweep_run": "new"}
    where, generation = source
    record = load_run(where)
    if len(record.ensembles) < generation:
        raise SenmpError(f"{where}: the run has {len(record.ensembles)} evaluated generations, "
                         f"not {generation}")
    run = Run(config, seed=seed, out=out, workers=1, loggers=loggers, quiet=True,
              initial_population=np.array(record.ensembles[generation - 1]))
    if hasattr(run.task, "continue_from"):
        run.task.continue_from(RunDirectory(where).read_checkpoint()[2])
    return {**run.run(), "first_run": first, "sweep_run": "new"}


def describe(values: Iterable[float | None]) -> dict[str, float | int | None]:
    """Count, mean, sd (n−1), median, min and max of the values that are not ``None``."""
    vals = np.array([v for v in values if v is not None], dtype=float)
    if vals.size == 0:
        return {"n": 0, "mean": None, "sd": None, "median": None, "min": None, "max": None}
    return {
        "n": int(vals.size), "mean": float(vals.mean()),
        "sd": float(vals.std(ddof=1)) if vals.size > 1 else 0.0,
        "median": float(np.median(vals)), "min": float(vals.min()), "max": float(vals.max()),
    }


def summarise(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Statistics over the summaries of a sweep's runs."""
    solved = [r for r in rows if r["solved"]]
    stats: dict[str, Any] = {
        "runs": len(rows),
        "solved": len(solved),
        "success_rate": len(solved) / len(rows) if rows else math.nan,
        "solved_generation": describe(r["solved_generation"] for r in rows),
        "solved_evaluations": describe(r["solved_evaluations"] for r in rows),
        "wall_seconds": describe(r["wall_seconds"] for r in rows if not r.get("first_run")),
        "first_run_wall_seconds": describe(r["wall_seconds"] for r in rows
                                           if r.get("first_run")),
    }
    names = sorted({k for r in rows for k in (r.get("milestones") or {})})
    for name in names:
        stats[f"first_{name}"] = describe((r.get("milestones") or {}).get(name) for r in rows)
    return stats


def sweep(config: Config, seeds: list[int], out: str | Path | None = None, *,
          workers: int | None = 1, epochs: int | None = None,
          progress: Callable[[dict[str, Any]], None] | None = None,
          loggers: Sequence[str] = ()) -> dict[str, Any]:
    """Run ``config`` (with ``epochs``, if given) once per seed, ``workers`` runs at once
    (``None``: all cores; never more than the runs to do or the cores); with ``out``, each run
    in ``out/seed-S`` and the table in ``out/runs.csv`` and ``out/sweep.json``, continuing a
    sweep found there; ``loggers`` (``KIND:TARGET`` texts) log each run. Returns the
    statistics and the per-run rows."""
    make_loggers(loggers)  # a bad --log is refused before anything is written
    if epochs is not None:
        config = config.with_epochs(epochs)
    if len(set(seeds)) != len(seeds):
        twice = next(s for s in seeds if seeds.count(s) > 1)
        raise SenmpError(f"seed {twice} is given twice (each seed is one run)")
    xml = config_to_xml(config)
    base = Path(out) if out is not None else None
    if base is None:
        return _sweep(xml, seeds, None, workers, progress, tuple(loggers))
    with owned_directory(base):
        _adopt(base, xml)
        result = _sweep(xml, seeds, base, workers, progress, tuple(loggers))
        _write_table(base / "runs.csv", result["runs"])
        atomic_write_text(base / TABLE, json.dumps(result, indent=2) + "\n")
    return result


def _another_out() -> str:
    return advice("choose another --out", "choose another out=")


def make_directory(path: Path) -> None:
    """Create ``path`` (and its parents) or say in one line why not."""
    if path.exists() and not path.is_dir():
        raise RunError(f"{path}: exists and is not a directory ({advice('--out', 'out=')} "
                       f"names a directory)")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise RunError(f"{path}: cannot create the directory ({exc.strerror})") from None


@contextlib.contextmanager
def owned_directory(path: Path) -> Iterator[None]:
    """``path`` created, owned by this process (:class:`DirectoryLock`) and checked writable
    (:func:`check_writable`): one line before anything is computed, not after the first run.
    The check runs under the lock, so that no other process sees its file."""
    make_directory(path)
    with DirectoryLock(path):
        check_writable(path)
        yield


PROBE_BYTES = 64 * 1024
"""What :func:`check_writable` writes: a disk with less room than this is full for a run."""


def check_writable(path: Path) -> None:
    """Write (and remove) a small file in the directory ``path`` (which this process owns): a
    read-only directory, a full disk or a file-size limit is one :class:`RunError` line naming
    it."""
    from senmp.run.loop import _file_size_limit_as_error

    probe = path / f".senmp-write-test-{os.getpid()}"
    try:
        with _file_size_limit_as_error():  # EFBIG, not death by SIGXFSZ, under ulimit -f
            fd = os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_CLOEXEC, 0o600)
            try:
                data = b"\0" * PROBE_BYTES
                while data:
                    data = data[os.write(fd, data):]
                os.fsync(fd)
            finally:
                os.close(fd)
    except OSError as exc:
        raise RunError(f"{path}: cannot write into the directory "
                       f"({exc.strerror or type(exc).__name__})") from None
    finally:
        try:
            probe.unlink()
        except OSError:
            pass


def _adopt(base: Path, xml: str) -> None:
    """Make ``base`` this configuration's sweep directory, or refuse one of another sweep."""
    entries = [p for p in base.iterdir() if p.name != LOCK_FILE]
    recorded = base / CONFIG
    if entries and not recorded.exists():
        raise RunError(f"{base}: the directory is not empty and is not a sweep (no {CONFIG}); "
                       f"{_another_out()}")
    if recorded.exists() and not _same_config(recorded, xml):
        raise RunError(f"{base}: a sweep of another configuration ({base / CONFIG} differs); "
                       f"{_another_out()}")
    if not recorded.exists():
        atomic_write_text(recorded, xml)


def _same_config(recorded: Path, xml: str) -> bool:
    """Whether the recorded ``config.xml`` is this configuration: the same text, or the same
    configuration written by an earlier version (which left out attributes added since, at
    their defaults)."""
    text = recorded.read_text()
    if text == xml:
        return True
    try:
        return loads_config(text, str(recorded)) == loads_config(xml, "<sweep config>")
    except SenmpError:
        return False


def _plan(base: Path | None, seeds: list[int], xml: str
          ) -> tuple[dict[int, dict[str, Any]], list[int], list[int]]:
    """Finished runs (their rows), runs to resume and runs to start, by seed; every run
    directory found must be the run of ``xml`` (the sweep's configuration) with its seed
    (:func:`check_run`)."""
    if base is None:
        return {}, [], list(seeds)
    config = loads_config(xml, "<sweep config>")
    previous = {}
    if (base / TABLE).exists():
        try:
            previous = {r["seed"]: r for r in json.loads((base / TABLE).read_text())["runs"]}
        except (ValueError, KeyError, TypeError):
            previous = {}
    done: dict[int, dict[str, Any]] = {}
    resume, start = [], []
    for s in seeds:
        d = base / f"seed-{s}"
        if d.exists() and any(p.name != LOCK_FILE for p in d.iterdir()):
            check_run(d, config.with_seed(s))
        if (d / SUMMARY).exists():
            row = _summary(d)
            old = previous.get(s, {})
            done[s] = {**row, "first_run": old.get("first_run", True), "sweep_run": "reused"}
        elif d.exists() and any(p.name != LOCK_FILE for p in d.iterdir()):
            resume.append(s)
        else:
            if d.exists():  # stopped while creating it: nothing was run
                (d / LOCK_FILE).unlink(missing_ok=True)
                d.rmdir()
            start.append(s)
    return done, resume, start


def check_run(d: Path, expected: Config) -> None:
    """Refuse the run directory ``d`` unless it holds the run of ``expected`` (the sweep's
    configuration with the directory's seed): the same resolved configuration in its
    ``config.xml`` and its checkpoint, the same seed and the same bound on the generations in
    its checkpoint and ``summary.json``. The one-line error names ``d`` and the first
    difference."""
    from senmp.run.records import CHECKPOINT, RunDirectory, first_change

    seed = expected.senmp.seed
    refuse = f"{d}: not the run this sweep makes for seed {seed}"
    remedy = f"remove {d} to rerun that seed, or {_another_out()}"
    want = config_to_xml(expected)
    if not (d / CONFIG).is_file():
        raise RunError(f"{refuse} (no {CONFIG}); {remedy}")
    try:
        found = config_to_xml(loads_config((d / CONFIG).read_bytes().decode("utf-8"),
                                           str(d / CONFIG)))
    except (OSError, UnicodeDecodeError) as exc:
        raise RunError(f"{d / CONFIG}: cannot read ({getattr(exc, 'strerror', None) or exc}); "
                       f"{remedy}") from None
    except ConfigError as exc:
        raise RunError(f"{refuse} ({exc}); {remedy}") from None
    if found != want:
        raise RunError(f"{refuse} ({first_change(want, found, d / CONFIG)}, the sweep's value "
                       f"first); {remedy}")
    bounds: list[tuple[str, Any]] = []
    if (d / CHECKPOINT).exists():
        _, state, _, stored = RunDirectory(d).read_checkpoint()
        if stored is not None and stored != want:
            try:
                stored = config_to_xml(loads_config(stored, str(d / CHECKPOINT)))
            except ConfigError as exc:
                raise RunError(f"{refuse} ({d / CHECKPOINT}: damaged stored configuration: "
                               f"{exc.detail}); {remedy}") from None
            if stored != want:
                raise RunError(f"{refuse} ({d / CHECKPOINT}: started with another "
                               f"configuration: {first_change(want, stored, d / CONFIG)}); "
                               f"{remedy}")
        bounds.append((str(d / CHECKPOINT), state))
    if (d / SUMMARY).exists():
        bounds.append((str(d / SUMMARY), _summary(d)))
    for where, record in bounds:
        if record.get("seed", seed) != seed:
            raise RunError(f"{refuse} ({where}: seed {record['seed']!r}); {remedy}")
        if record.get("epochs") not in (None, expected.epochs):
            raise RunError(f"{refuse} ({where}: run to at most {record['epochs']!r} "
                           f"generations, the sweep's runs to {expected.epochs}); {remedy}")


def _summary(d: Path) -> dict[str, Any]:
    """The ``summary.json`` of the finished run in ``d``, checked against the run's records as
    every reader checks it (:func:`~senmp.run.records.load_run`): a summary that does not
    describe its records is never counted."""
    from senmp.run.records import load_run

    try:
        row = dict(load_run(d).summary)
    except RunError as exc:
        raise RunError(f"{exc} (or remove {d} to rerun that seed)") from None
    if not row:
        raise RunError(f"{d / SUMMARY}: unreadable summary (remove {d} to rerun that seed)")
    return row


def _sweep(xml: str, seeds: list[int], base: Path | None, workers: int | None,
           progress: Callable[[dict[str, Any]], None] | None, loggers: tuple[str, ...] = ()
           ) -> dict[str, Any]:
    done, resume, start = _plan(base, seeds, xml)
    rows = list(done.values())
    if progress is not None:
        for row in rows:
            progress(row)
    pool = process_pool(pool_size(workers, len(resume) + len(start)))
    try:
        futures: dict[Future[dict[str, Any]], int] = {}
        for s in [*resume, *start]:
            out = str(base / f"seed-{s}") if base else None
            futures[pool.submit(_one, xml, s, out, s in resume, None, loggers)] = s
        for fut in as_completed(futures):
            row = fut.result()
            rows.append(row)
            if progress is not None:
                progress(row)
    except BaseException:
        _stop(pool)
        raise
    pool.shutdown()
    rows.sort(key=lambda r: r["seed"])
    return {"statistics": summarise(rows), "runs": rows}


def pool_size(workers: int | None, runs: int, backend: str = "local") -> int:
    """Processes for ``runs`` runs: ``workers`` (``None``: all cores), but never more than the
    runs or, locally, the cores (a forked pool starts all its processes at once)."""
    from senmp.run.evaluators import default_workers

    cores = default_workers()
    asked = cores if workers is None else workers
    return max(1, min(asked, runs, cores) if backend == "local" else min(asked, runs))


def _stop(pool: ProcessPoolExecutor) -> None:
    """End the runs at once (each run directory stays resumable, as after ``kill -9``)."""
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        process.terminate()
    for process in processes:
        process.join(5)


VARY_FILES = ("vary.md", "vary.csv", "vary.json")
"""The combined table of a ``--vary`` sweep, at its top level: one row per value."""

WALL_NOTE = ("wall_seconds: the runs after each worker's first, which compiles the kernels; "
             "first_run_wall_seconds: those first runs")


def vary_rows(cases: Sequence[tuple[str, dict[str, Any]]]) -> list[dict[str, Any]]:
    """One row per ``--vary`` value (its label, its sweep's statistics): runs, solved and the
    solution generation and evaluations of the solved runs (mean, sd, median, n)."""
    rows = []
    for label, stats in cases:
        row: dict[str, Any] = {"value": label, "runs": stats["runs"], "solved": stats["solved"]}
        for key, name in (("solved_generation", "generations"),
                          ("solved_evaluations", "evaluations")):
            d = stats[key]
            row.update({f"{name}_{k}": d[k] for k in ("mean", "sd", "median", "n")})
        rows.append(row)
    return rows


def write_vary_summary(base: Path, cases: Sequence[tuple[str, dict[str, Any]]]) -> list[Path]:
    """``vary.md``, ``vary.csv`` and ``vary.json`` in ``base``, across every ``--vary`` value
    (each file replaced whole); the paths."""
    rows = vary_rows(cases)

    def num(v: float | None, spec: str) -> str:
        return "–" if v is None else format(v, spec)

    def spread(r: dict[str, Any], name: str, spec: str) -> str:
        mean = r[f"{name}_mean"]
        return "–" if mean is None else f"{num(mean, spec)} ± {num(r[f'{name}_sd'], spec)}"

    lines = ["| value | solved | generations mean ± sd | median | evaluations mean ± sd "
             "| median |", "| --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        lines.append(f"| {r['value']} | {r['solved']}/{r['runs']} "
                     f"| {spread(r, 'generations', ',.1f')} "
                     f"| {num(r['generations_median'], ',.1f')} "
                     f"| {spread(r, 'evaluations', ',.0f')} "
                     f"| {num(r['evaluations_median'], ',.0f')} |")
    lines += ["", "Generations and evaluations to the solution, over the solved runs."]
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(list(rows[0]) if rows else ["value"])
    for r in rows:
        w.writerow(list(r.values()))
    md, table, summary = (base / name for name in VARY_FILES)
    atomic_write_text(md, "\n".join(lines) + "\n")
    atomic_write_text(table, buf.getvalue())
    atomic_write_text(summary, json.dumps({"values": rows, "statistics": dict(cases)},
                                          indent=2) + "\n")
    return [md, table, summary]


def _write_table(path: Path, rows: list[dict[str, Any]]) -> None:
    milestones = sorted({k for r in rows for k in (r.get("milestones") or {})})
    cols = ["seed", "solved", "solved_generation", "solved_evaluations", "generations",
            "evaluations", "best_fitness", "wall_seconds", "first_run"]
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(cols + [f"first_{m}" for m in milestones])
    for r in rows:
        w.writerow([r.get(c) for c in cols] + [(r.get("milestones") or {}).get(m)
                                           for m in milestones])
    atomic_write_text(path, buf.getvalue())
