"""One analysis from its design to its directory: runs, table and figures.

``DIR`` holds ``analysis.json`` (what was run), ``table.csv`` and ``table.md``, the figures as
PNG and SVG and ``runs/<case>/seed-S`` for every run. Running the same analysis into ``DIR``
again continues it: finished runs are reused, interrupted ones resumed
(:mod:`senmp.analysis.runner`); the table and figures are redrawn from all runs.
"""

from __future__ import annotations

import json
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


def run_analysis(design: Design, out: str | Path, *, workers: int = 1, backend: str = "local",
                 quiet: bool = False, rich: bool | None = None) -> AnalysisResult:
    """Run (or continue) ``design`` in ``out`` and write its table and figures."""
    from senmp._atomic import atomic_write_text

    base = Path(out)
    with owned_directory(base):
        _adopt(base, design)
        atomic_write_text(base / MANIFEST, _manifest(design, [], False))
        progress = None if quiet else AnalysisProgress(
            f"{design.name} ({design.table})", design.cases, len(design.seeds), rich=rich)
        try:
            rows = run_cases(design.cases, design.seeds, base, workers=workers,
                             backend=backend, progress=progress)
        finally:
            if progress is not None:
                progress.stop()
        result = _write(design, base, rows)
    return result


def _write(design: Design, base: Path, rows: dict[str, list[dict[str, Any]]]
           ) -> AnalysisResult:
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
    written, kept = _save_figures(analysis.figures(design, base, table), base)
    atomic_write_text(base / MANIFEST, _manifest(design, kept, True))
    return AnalysisResult(base, table, rows, written)


def _save_figures(drawn: list[tuple[str, str, Any]], base: Path
                  ) -> tuple[list[Path], list[tuple[str, str]]]:
    """Save each drawn figure (``None``: nothing to draw) as PNG and SVG into ``base``; the
    files written and the (stem, caption) of each figure kept, for the manifest."""
    from senmp.viz._mpl import save_figure

    written: list[Path] = []
    kept = []
    for stem, caption, fig in drawn:
        if fig is not None:
            written += save_figure(fig, base, stem)
            kept.append((stem, caption))
    return written, kept


def run_plasticity_analysis(design: PlasticityDesign, out: str | Path, *, workers: int = 1,
                            backend: str = "local", quiet: bool = False,
                            rich: bool | None = None) -> AnalysisResult:
    """Run (or continue) the plasticity study (:mod:`senmp.analysis.adaptation`) in ``out``:
    the source runs, the experiments, the recordings, Tables 9–11 and the figures."""
    from senmp._atomic import atomic_write_text
    from senmp.analysis import adaptation as ad
    from senmp.analysis.thesis_tables import PLASTICITY_TABLES
    from senmp.run.records import load_run
    from senmp.viz import chapter8 as f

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
        sources = {k: load_run(ad.source_dir(base, design, k)) for k in design.sources}
        order = list(sources)
        drawn = [
            ("fig-adaptation", "Mean fitness of the source ensembles in corridor-turns "
                               "(Fig. 32) and of each experiment in its new world",
             f.adaptation_fitness(
                 [(f"source {k} ({ad.SOURCE_FILES[k]})", r) for k, r in sources.items()],
                 [(str(e), order.index(ad.source_of(e)),
                   load_run(ad.experiment_dir(base, design, e))) for e in design.experiments])),
            ("fig-plasticity", "pp and nn of every experiment, ours (o) and the thesis's (x), "
                               "with our mean and the Hebbian boundary 0.5",
             f.plasticity_figure(
                 design.experiments,
                 {t: [(x.rows[t].pp, x.rows[t].nn) for x in experiments] for t in tables},
                 {t: [(PLASTICITY_TABLES[t][0][e - 1].pp, PLASTICITY_TABLES[t][0][e - 1].nn)
                      for e in design.experiments] for t in tables})),
        ]
        written, kept = _save_figures(drawn, base)
        atomic_write_text(base / MANIFEST, ad.manifest(design, kept, True))
    return AnalysisResult(base, result, rows, written)
