"""One analysis from its design to its directory: runs, table and figures.

``DIR`` holds ``analysis.json`` (what was run), ``table.csv`` and ``table.md``, the figures as
PNG and SVG and ``runs/<case>/seed-S`` for every run. Running the same analysis into ``DIR``
again continues it: finished runs are reused, interrupted ones resumed
(:mod:`senmp.analysis.runner`); the table and figures are redrawn from all runs.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from senmp.analysis.adaptation import PlasticityDesign, PlasticityTables
from senmp.analysis.chapter8 import Design
from senmp.analysis.runner import RUNS, AnalysisProgress, run_cases
from senmp.analysis.tables import Table
from senmp.errors import RunError
from senmp.run.lock import LOCK_FILE
from senmp.run.sweep import owned_directory

MANIFEST = "analysis.json"


@dataclass
class AnalysisResult:
    """What an analysis wrote."""

    directory: Path
    table: Table | PlasticityTables
    rows: dict[str, list[dict[str, Any]]]
    figures: list[Path] = field(default_factory=list)


def _adopt(base: Path, design: Design | PlasticityDesign) -> None:
    """``base`` is empty or an earlier directory of the same analysis."""
    manifest = base / MANIFEST
    entries = [p for p in base.iterdir() if p.name != LOCK_FILE]
    if manifest.exists():
        try:
            name = json.loads(manifest.read_text())["analysis"]
        except (ValueError, KeyError, TypeError):
            raise RunError(f"{manifest}: unreadable (not an analysis directory?)") from None
        if name != design.name:
            raise RunError(f"{base}: holds the {name} analysis, not {design.name}; choose "
                           f"another --out")
    elif entries:
        raise RunError(f"{base}: the directory is not empty and is not an analysis (no "
                       f"{MANIFEST}); choose another --out")


def _manifest(design: Design, figures: list[tuple[str, str]], finished: bool) -> str:
    return json.dumps({
        "analysis": design.name, "table": design.table, "epochs": design.epochs,
        "seeds": design.seeds, "systems": design.systems, "rows": design.rows,
        "cases": [{"row": c.row, "system": c.system, "directory": f"{RUNS}/{c.label}"}
                  for c in design.cases],
        "figures": [{"stem": s, "caption": c} for s, c in figures],
        "finished": finished,
    }, indent=2, ensure_ascii=False) + "\n"


Saved = list[tuple[str, str, list[Path]]]
"""Figures drawn and saved: (stem, caption, the files written; none when nothing was drawn)."""

Drawer = Callable[[Any, Path, Any], Saved]
"""What draws and saves an analysis's figures from its design, directory and table (the
command layer's: this package draws nothing)."""


def run_analysis(design: Design, out: str | Path, *, workers: int = 1, backend: str = "local",
                 quiet: bool = False, rich: bool | None = None,
                 figures: Drawer | None = None, loggers: Sequence[str] = ()) -> AnalysisResult:
    """Run (or continue) ``design`` in ``out`` and write its table and, with ``figures``, its
    figures."""
    from senmp._atomic import atomic_write_text

    base = Path(out)
    with owned_directory(base):
        _adopt(base, design)
        atomic_write_text(base / MANIFEST, _manifest(design, [], False))
        progress = None if quiet else AnalysisProgress(
            f"{design.name} ({design.table})", design.cases, len(design.seeds), rich=rich)
        try:
            rows = run_cases(design.cases, design.seeds, base, workers=workers,
                             backend=backend, progress=progress, loggers=loggers)
        finally:
            if progress is not None:
                progress.stop()
        result = _write(design, base, rows, figures)
    return result


def _write(design: Design, base: Path, rows: dict[str, list[dict[str, Any]]],
           figures: Drawer | None) -> AnalysisResult:
    """The table and figures of the registered analysis ``design.name``, then the manifest."""
    from senmp._atomic import atomic_write_text
    from senmp.analysis.base import ANALYSES

    analysis = ANALYSES.get(design.name)
    if analysis.build_table is None:
        raise RunError(f"the {design.name} analysis has no table builder (it has a writer of "
                       f"its own)")
    table = analysis.build_table(design, base, rows)
    atomic_write_text(base / "table.csv", table.csv())
    atomic_write_text(base / "table.md", table.markdown())
    written, kept = _kept(figures(design, base, table) if figures else [])
    atomic_write_text(base / MANIFEST, _manifest(design, kept, True))
    return AnalysisResult(base, table, rows, written)


def _kept(saved: Saved) -> tuple[list[Path], list[tuple[str, str]]]:
    """The files written and the (stem, caption) of each figure kept, for the manifest."""
    written: list[Path] = []
    kept = []
    for stem, caption, paths in saved:
        if paths:
            written += paths
            kept.append((stem, caption))
    return written, kept


def run_plasticity_analysis(design: PlasticityDesign, out: str | Path, *, workers: int = 1,
                            backend: str = "local", quiet: bool = False,
                            loggers: Sequence[str] = (),
                            rich: bool | None = None,
                            figures: Drawer | None = None) -> AnalysisResult:
    """Run (or continue) the plasticity study (:mod:`senmp.analysis.adaptation`) in ``out``:
    the source runs, the experiments, the recordings, Tables 9–11 and the figures."""
    from senmp._atomic import atomic_write_text
    from senmp.analysis import adaptation as ad

    base = Path(out)
    with owned_directory(base):
        _adopt(base, design)
        ad.check_manifest(base, design)
        atomic_write_text(base / MANIFEST, ad.manifest(design, [], False))
        cases = [*design.sources.values(), *(design.cases[e] for e in design.experiments)]
        progress = None if quiet else AnalysisProgress(
            "plasticity (Tables 9-11)", cases, 1, rich=rich)
        try:
            rows = ad.run_plasticity(design, base, workers=workers, backend=backend,
                                     loggers=loggers,
                                     progress=progress)
        finally:
            if progress is not None:
                progress.stop()
        experiments = [ad.experiment_rows(design, base, e) for e in design.experiments]
        text, tables = ad.tables_markdown(design, experiments)
        result = ad.PlasticityTables(text, ad.tables_csv(design, experiments, tables), tables,
                                     tuple(experiments))
        atomic_write_text(base / "table.md", result.text)
        atomic_write_text(base / "table.csv", result.csv_text)
        written, kept = _kept(figures(design, base, result) if figures else [])
        atomic_write_text(base / MANIFEST, ad.manifest(design, kept, True))
    return AnalysisResult(base, result, rows, written)
