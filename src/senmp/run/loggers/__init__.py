"""Loggers: a run's figures written where researchers look (TensorBoard, MLflow, …).

A logger is a run :class:`~senmp.run.hooks.Hook` made from a text ``KIND:TARGET`` (the command
line's ``--log``, ``Run(..., loggers=[...])``): :data:`LOGGERS` maps ``KIND`` to a factory
``factory(target) -> Logger``. The built-ins are ``tensorboard:DIR`` and ``mlflow:URI``; another
package adds one with ``LOGGERS.register(kind, factory)`` or under the entry-point group
``senmp.loggers`` — one module and one registration line.

:class:`Logger` does what every logger shares, so that a kind implements only how it writes:
each generation's scalars at step = generation, once (:attr:`GenerationResult.scalars
<senmp.run.hooks.GenerationResult.scalars>`), the configuration as parameters when a run
starts, the summary and the run's files at its end. A resumed run continues the logger's own
run (found by the run directory's path) from the last step it holds: the generations recorded
and checkpointed since — the one a crash caught between its checkpoint and its logging — are
logged from ``generations.csv`` first, and none twice.
"""

from __future__ import annotations

import csv
import dataclasses
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from senmp.errors import RunError, SenmpError
from senmp.registry import Registry, failure
from senmp.run.hooks import GenerationResult, Hook

if TYPE_CHECKING:
    from senmp.run.loop import Run

ENTRY_POINT_GROUP = "senmp.loggers"
"""The entry-point group third-party packages declare their loggers in."""


class Logger(Hook):
    """A hook that writes a run's scalars, parameters, summary and files somewhere.

    A subclass implements :meth:`open` (start or continue the run's own record; the last step
    it holds, 0 for a new one), :meth:`scalars`, :meth:`params`, :meth:`summary`,
    :meth:`files` and :meth:`close`. ``target`` is the text after ``KIND:``.
    """

    kind = "logger"

    def __init__(self, target: str) -> None:
        self.target = target
        self.last = 0
        self.opened = False

    # -- what a kind implements -----------------------------------------------------------------

    def open(self, run: Run, name: str) -> int:
        """Start, or continue, the record of ``run`` named ``name``; the last step it holds."""
        raise NotImplementedError

    def scalars(self, step: int, values: dict[str, float]) -> None:
        raise NotImplementedError

    def params(self, values: dict[str, str]) -> None:
        """The run's configuration, once, when its record is new."""

    def summary(self, summary: dict[str, Any]) -> None:
        """The run's summary, when it ends."""

    def files(self, paths: list[Path]) -> None:
        """The run directory's files worth keeping beside the figures (config, summary)."""

    def close(self, status: str) -> None:
        """The run is over: ``finished``, ``interrupted`` or ``failed``."""

    # -- the hook ---------------------------------------------------------------------------------

    def start_of_run(self, run: Run) -> None:
        self.last = self.open(run, run_name(run))
        self.opened = True
        if self.last == 0:
            self.params(config_params(run))
        if run.directory is not None and run.generation > self.last:
            for step, values in recorded_rows(run.directory.path, self.last, run.generation):
                self.scalars(step, values)
                self.last = step

    def after_generation(self, run: Run, result: GenerationResult) -> None:
        if result.generation > self.last:
            self.scalars(result.generation, result.scalars)
            self.last = result.generation

    def end_of_run(self, run: Run, summary: dict[str, Any]) -> None:
        self.summary(summary)
        if run.directory is not None:
            self.files([p for p in (run.directory.path / "config.xml",
                                    run.directory.path / "summary.json",
                                    run.directory.path / "generations.csv") if p.is_file()])
        self.close("finished")
        self.opened = False

    def interrupted(self, run: Run, error: BaseException) -> None:
        if self.opened:
            self.opened = False
            self.close("interrupted" if isinstance(error, KeyboardInterrupt) else "failed")


def run_name(run: Run) -> str:
    """How a logger names a run: its directory (``SWEEP/seed-4`` for a seed of a sweep or an
    analysis case), or ``seed-S`` for a run without one."""
    if run.directory is None:
        return f"seed-{run.seed}"
    path = run.directory.path.resolve()
    return f"{path.parent.name}/{path.name}" if path.name.startswith("seed-") else path.name


def run_identity(run: Run) -> str:
    """What tells one run from another for a logger resuming it: its directory's absolute path
    (or, without one, the seed)."""
    return str(run.directory.path.resolve()) if run.directory is not None else f"seed-{run.seed}"


def config_params(run: Run) -> dict[str, str]:
    """The run's configuration as flat ``name: text`` parameters: the seed, the system, every
    ``<senmp>`` attribute (``senmp.NAME``) and every attribute of the system element
    (``TAG.NAME``)."""
    out = {"seed": str(run.seed), "system": run.config.system.tag,
           "method": str(run.config.senmp.method)}
    for prefix, obj in (("senmp", run.config.senmp), (run.config.system.tag, run.config.system)):
        if dataclasses.is_dataclass(obj):
            for f in dataclasses.fields(obj):
                value = getattr(obj, f.name)
                if value is None or isinstance(value, (str, int, float, bool)):
                    out[f"{prefix}.{f.name}"] = str(value)
    return out


def recorded_rows(directory: Path, after: int, upto: int) -> Iterable[tuple[int, dict[str, float]]]:
    """The rows of ``directory/generations.csv`` for generations ``after < g <= upto``, as
    ``(g, scalars)`` (a partial last line is not a row)."""
    path = directory / "generations.csv"
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise RunError(f"{path}: cannot read ({exc.strerror or exc})") from None
    lines = text.split("\n")[:-1]  # complete lines only
    for row in csv.DictReader(lines):
        try:
            g = int(row["generation"])
        except (KeyError, TypeError, ValueError):
            raise RunError(f"{path}: a row without a generation number") from None
        if after < g <= upto:
            yield g, {k: float(v) for k, v in row.items() if k != "generation" and v != ""}


def _logger_factory(name: str, obj: Any) -> Any:
    if not callable(obj):
        raise TypeError(f"gives {type(obj).__name__}, not a logger factory (target -> Logger)")
    return obj


LOGGERS: Registry[Any] = Registry("logger", ENTRY_POINT_GROUP, {
    "tensorboard": "senmp.run.loggers.tensorboard:TensorBoardLogger",
    "mlflow": "senmp.run.loggers.mlflow:MlflowLogger",
}, check=_logger_factory)
"""Logger factories by kind: ``LOGGERS.get(kind)(target)`` is a :class:`Logger`."""


def make_logger(text: str) -> Hook:
    """The logger of ``KIND:TARGET`` (one :class:`SenmpError` line for an unknown kind, an
    empty target or a logger whose package is not installed)."""
    kind, colon, target = text.partition(":")
    if not colon or not kind or not target:
        raise SenmpError(f"--log {text!r}: expected KIND:TARGET (e.g. tensorboard:runs/tb, "
                         f"mlflow:http://localhost:5000)")
    factory = LOGGERS.find(kind)
    if factory is None:
        raise SenmpError(f"--log {text!r}: unknown logger {kind!r} (known: "
                         f"{', '.join(LOGGERS.names())})")
    try:
        logger = factory(target)
    except SenmpError:
        raise
    except Exception as exc:
        raise SenmpError(f"--log {text!r}: {failure(exc)}") from None
    if not isinstance(logger, Hook):
        raise SenmpError(f"--log {text!r}: the {kind} logger gives {type(logger).__name__}, "
                         f"not a senmp.run.Hook")
    return logger


def make_loggers(loggers: Sequence[str | Hook]) -> list[Hook]:
    """Each of ``loggers`` as a hook: a ``KIND:TARGET`` text made by :func:`make_logger`, a
    hook as it is."""
    return [make_logger(x) if isinstance(x, str) else x for x in loggers]
