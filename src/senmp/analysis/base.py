"""What an analysis is, and the registry ``senmp analysis NAME`` and ``senmp report`` read.

An :class:`Analysis` is one object: its name, the help line, the table its ``analysis.json``
names, its design builder (command-line :class:`~senmp.analysis.chapter8.Options` → the runs),
its table builder (the finished runs → a :class:`~senmp.analysis.tables.Table`), its figures
(drawn from the directory and the table) and, for a study that is not a set of cases × seeds,
its own writer. :data:`ANALYSES` holds the built-ins as ``module:object`` strings; another
package registers one with ``ANALYSES.register(name, analysis)`` or under the entry-point group
``senmp.analyses``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from senmp.registry import Registry

ENTRY_POINT_GROUP = "senmp.analyses"
"""The entry-point group third-party packages declare their analyses in."""

Figures = list[tuple[str, str, Any]]
"""Drawn figures: (file stem, caption, figure or ``None`` when there is nothing to draw)."""


def _no_figures(design: Any, base: Path, table: Any) -> Figures:
    return []


def _cases_times_seeds(design: Any) -> int:
    return len(design.cases) * len(design.seeds)


def one_row_per_value(manifest: dict[str, Any], rows: list[list[str]]
                      ) -> tuple[bool, int, int, str]:
    """Whether a finished table is whole: one row per value of the manifest's ``rows``;
    ``(complete, wanted, found, what is counted)``."""
    want, have = len(manifest["rows"]), len(rows)
    return have == want, want, have, "values"


def _plain_subtitle(manifest: dict[str, Any]) -> str:
    return (f"{manifest['table']}, {len(manifest['seeds'])} runs per value, at most "
            f"{manifest['epochs']:,} generations")


@dataclass(frozen=True)
class Analysis:
    """One analysis of ``senmp analysis NAME``.

    ``design(options)`` gives the runs (a :class:`~senmp.analysis.chapter8.Design`, or what
    ``writer`` takes); ``table(design, base, rows)`` the table from the finished runs (``rows``:
    each case's ``runs.csv`` rows by case label); ``figures(design, base, table)`` the figures.
    ``writer(design, out, workers=, backend=, quiet=)`` replaces the generic one
    (:func:`senmp.analysis.study.run_analysis`); ``runs(design)`` counts the runs of a design;
    ``report_tables(manifest)`` the table titles ``senmp report`` expects in ``table.md``.

    What ``senmp report`` checks of the directory and shows: the manifest's whole numbers
    beyond ``epochs`` (``manifest_numbers``) and lists beyond seeds, systems and rows
    (``manifest_lists``: key → ``int`` or ``str``), ``complete(manifest, rows)`` for each
    finished table (:func:`one_row_per_value` by default), the sections ``table.md`` must hold
    after its tables (``closing_sections``) and the page's ``subtitle(manifest)``.
    """

    name: str
    help: str
    table: str
    design: Callable[[Any], Any]
    build_table: Callable[[Any, Path, dict[str, list[dict[str, Any]]]], Any] | None = None
    figures: Callable[[Any, Path, Any], Figures] = _no_figures
    writer: Callable[..., Any] | None = None
    runs: Callable[[Any], int] = _cases_times_seeds
    report_tables: Callable[[dict[str, Any]], list[str]] | None = None
    manifest_numbers: tuple[str, ...] = ()
    manifest_lists: tuple[tuple[str, type], ...] = ()
    complete: Callable[[dict[str, Any], list[list[str]]], tuple[bool, int, int, str]] = \
        one_row_per_value
    closing_sections: tuple[str, ...] = ()
    subtitle: Callable[[dict[str, Any]], str] = _plain_subtitle

    def expected_tables(self, manifest: dict[str, Any]) -> list[str]:
        """The titles of the tables ``table.md`` holds (its manifest's ``table`` by default)."""
        return self.report_tables(manifest) if self.report_tables else [self.table]


def _analysis(name: str, obj: Any) -> Analysis:
    if not isinstance(obj, Analysis):
        raise TypeError(f"gives {type(obj).__name__}, not a senmp.analysis.base.Analysis")
    if obj.name != name:
        raise ValueError(f"gives the analysis {obj.name!r}, not {name!r}")
    if obj.build_table is None and obj.writer is None:
        raise ValueError("gives an analysis with neither a table builder nor a writer")
    return obj


ANALYSES: Registry[Analysis] = Registry(
    "analysis", ENTRY_POINT_GROUP, {
        "population": "senmp.commands.analyses:POPULATION",
        "radius": "senmp.commands.analyses:RADIUS",
        "normalisation": "senmp.commands.analyses:NORMALISATION",
        "sigma": "senmp.commands.analyses:SIGMA",
        "symmetry": "senmp.commands.analyses:SYMMETRY",
        "plasticity": "senmp.commands.analyses:PLASTICITY",
    }, check=_analysis)
"""The analyses by name: ``senmp analysis`` and ``senmp report`` read only this registry."""
