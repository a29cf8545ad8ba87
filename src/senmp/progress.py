"""What a run shows while it runs, and the summary it prints at the end.

On a terminal: a Rich bar that keeps the generation count, elapsed time and ETA at any width
(the fitness statistics go first, and one that gave way stays away, so the line does not flip
from one update to the next) and says "preparing kernels…" until the first generation of this
process is evaluated. Elsewhere (CI logs, ``nohup``, SLURM: stderr is not a
terminal): one plain ``senmp:`` line every few generations or seconds.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any, TextIO

from senmp.run.hooks import GenerationResult, Hook

COMPILING = "preparing kernels…"  # loaded from the cache, or compiled once per machine
NOT_REACHED = "not reached"
PLAIN_SECONDS = 10.0  # a plain line at least this often ...
PLAIN_LINES = 20  # ... and about this many over the whole run


def system_name(config: Any) -> str:
    """The run's label: its system's registered name ("xor", "double pole", "navigation")."""
    from senmp.config.systems import find_system

    tag = config.system.tag
    spec = find_system(tag)
    return spec.title.lower() if spec is not None else tag


def clock(seconds: float | None) -> str:
    """``1.2s``, ``3m05s`` or ``2h03m``; ``—`` when unknown."""
    if seconds is None:
        return "—"
    s = max(0.0, seconds)
    if s < 60:
        return f"{s:.1f}s"
    if s < 3600:
        return f"{int(s // 60)}m{int(s % 60):02d}s"
    return f"{int(s // 3600)}h{int(s % 3600 // 60):02d}m"


class _Rate:
    """Generations per second since the first generation of this process (kernels compiled)."""

    def __init__(self, total: int) -> None:
        self.total = total
        self.start = time.perf_counter()
        self.first: tuple[int, float] | None = None

    def seen(self, generation: int) -> None:
        if self.first is None:
            self.first = (generation, time.perf_counter())

    def elapsed(self) -> float:
        return time.perf_counter() - self.start

    def eta(self, generation: int) -> float | None:
        if self.first is None or generation <= self.first[0]:
            return None
        g0, t0 = self.first
        per = (time.perf_counter() - t0) / (generation - g0)
        return per * max(0, self.total - generation)


def stats_parts(row: dict[str, Any], evaluations: int, solved: bool = False) -> list[str]:
    """The generation's statistics in the order they give way when room is short: the best
    fitness, then whether the run is solved, then the mean, diameter and evaluations."""
    return [f"best {row['best_fitness']:.4g}", *(["solved"] if solved else []),
            f"mean {row['mean_fitness']:.4g}", f"diameter {row['mean_diameter']:.3g}",
            f"evaluations {evaluations:,}"]


def fitting(parts: list[str], width: int) -> int:
    """How many of ``parts``, joined by two spaces, fit in ``width`` characters."""
    used = -2
    for n, part in enumerate(parts):
        used += 2 + len(part)
        if used > width:
            return n
    return len(parts)


def stats_text(row: dict[str, Any], evaluations: int, width: int) -> str:
    """The generation's statistics, as many as fit in ``width`` characters."""
    parts = stats_parts(row, evaluations)
    return "  ".join(parts[:fitting(parts, width)])


def run_solved(run: Any, result: Any) -> bool:
    """Whether the run has been solved by this generation (it stays so: a run with
    ``stopifoptimal='false'`` goes on, and its later generations need not solve again)."""
    return run.state.solved or result.solution_index is not None


class Recorded(Hook):
    """The last generation recorded in the run directory, which an interruption's message
    names (its ``after_generation`` comes after the run's records and checkpoint)."""

    def __init__(self, generation: int) -> None:
        self.generation = generation

    def after_generation(self, run: Any, result: GenerationResult) -> None:
        self.generation = result.generation


class RichProgress(Hook):
    """The live bar on a terminal."""

    FIXED = 58  # title, bar, M/N, elapsed and ETA columns at their widest, with gaps

    def __init__(self, total: int, title: str, start: int = 0, console: Any = None) -> None:
        from rich.console import Console
        from rich.progress import BarColumn, TextColumn, TimeElapsedColumn
        from rich.progress import Progress as Bar

        self.console = console or Console(stderr=True)
        self.rate = _Rate(total)
        self.total = total
        self.dropped: tuple[int, set[str]] = (-1, set())  # (room, statistics given way)
        self.bar = Bar(
            TextColumn("[bold]{task.description}"), BarColumn(bar_width=16),
            TextColumn("{task.completed:.0f}/{task.fields[of]}"),  # never "0/?" while preparing
            TimeElapsedColumn(), TextColumn("eta {task.fields[eta]}"),
            TextColumn("{task.fields[stats]}"), console=self.console, transient=False,
        )
        self.task_id = self.bar.add_task(title, total=None, completed=start, eta="—",
                                         stats=COMPILING, of=total)
        self.bar.start()

    def after_generation(self, run: Any, result: Any) -> None:
        self.rate.seen(result.generation)
        room = max(0, self.console.width - self.FIXED - len(self.bar.tasks[0].description))
        if self.dropped[0] != room:
            self.dropped = (room, set())
        gone = self.dropped[1]  # a statistic that once gave way stays away: no flicker
        parts = [p for p in stats_parts(result.row, result.evaluations, run_solved(run, result))
                 if p.split()[0] not in gone]
        n = fitting(parts, room)
        gone.update(p.split()[0] for p in parts[n:])
        stats = "  ".join("[green]solved[/green]" if p == "solved" else p for p in parts[:n])
        self.bar.update(self.task_id, total=self.total, completed=result.generation,
                        eta=clock(self.rate.eta(result.generation)), stats=stats)

    def end_of_run(self, run: Any, summary: dict[str, Any]) -> None:
        self.bar.update(self.task_id, total=summary["generations"],
                        completed=summary["generations"], eta=clock(0),
                        of=summary["generations"])
        self.bar.stop()

    def interrupted(self, run: Any, error: BaseException) -> None:
        self.stop()

    def stop(self) -> None:
        self.bar.stop()


class PlainProgress(Hook):
    """One log line every few generations or seconds, for a stderr that is not a terminal."""

    def __init__(self, total: int, title: str, start: int = 0, stream: TextIO | None = None,
                 ) -> None:
        self.stream = stream or sys.stderr
        self.title = title
        self.total = total
        self.rate = _Rate(total)
        self.every = max(1, total // PLAIN_LINES)
        self.last = (start, time.perf_counter())
        self._line(f"{title} from generation {start}/{total}: {COMPILING}")

    def _line(self, text: str) -> None:
        print(f"senmp: {text}", file=self.stream, flush=True)

    def after_generation(self, run: Any, result: Any) -> None:
        g = result.generation
        first = self.rate.first is None
        self.rate.seen(g)
        due = (g - self.last[0] >= self.every
               or time.perf_counter() - self.last[1] >= PLAIN_SECONDS)
        if not (first or due or run.finished):
            return
        self.last = (g, time.perf_counter())
        solved = "  solved" if run_solved(run, result) else ""
        eta = "" if run.finished else f" eta {clock(self.rate.eta(g))}"  # none at the end
        self._line(f"{self.title} generation {g}/{self.total}  "
                   f"{stats_text(result.row, result.evaluations, 200)}  "
                   f"elapsed {clock(self.rate.elapsed())}{eta}{solved}")



def make_progress(total: int, title: str, start: int = 0) -> RichProgress | PlainProgress:
    """The Rich bar when stderr is a terminal, plain log lines otherwise."""
    if sys.stderr.isatty():
        return RichProgress(total, title, start)
    return PlainProgress(total, title, start)


def _or_not_reached(value: Any, unit: str = "generation") -> str:
    return NOT_REACHED if value is None else f"{unit} {value}"


def summary_rows(summary: dict[str, Any], title: str, out: Path | None) -> list[tuple[str, str]]:
    """The end-of-run table as (label, value) rows; no ``None`` ever printed."""
    def num(v: Any) -> str:
        if v is None:
            return "—"
        return f"{v:.6g}" if isinstance(v, float) else f"{v:,}" if isinstance(v, int) else str(v)

    seed = summary.get("seed")  # plain, so that it can be pasted back into --seed
    rows = [("system", title), ("seed", "—" if seed is None else str(seed)),
            ("generations run", num(summary.get("generations"))),
            ("evaluations", num(summary.get("evaluations")))]
    if summary.get("solved"):
        rows.append(("solved", f"generation {summary.get('solved_generation')} "
                               f"(after {num(summary.get('solved_evaluations'))} evaluations)"))
    else:
        rows.append(("solved", NOT_REACHED))
    rows.append(("best fitness (run)", num(summary.get("best_fitness"))))
    for name, g in (summary.get("milestones") or {}).items():
        rows.append((f"first {name.replace('_', ' ')}", _or_not_reached(g)))
    rows.append(("wall time", clock(summary.get("wall_seconds"))))
    if out is not None:
        rows.append(("run directory", str(out)))
    return rows


def print_summary(summary: dict[str, Any], title: str, out: Path | None,
                  console: Any = None) -> None:
    """Print the end-of-run table (to stdout)."""
    from rich.console import Console
    from rich.table import Table

    table = Table(show_header=False, box=None, pad_edge=False)
    for label, value in summary_rows(summary, title, out):
        table.add_row(label, value)
    (console or Console()).print(table)
