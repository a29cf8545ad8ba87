"""Tables 5–8 and the Fig. 46 figures of merit, ours beside the thesis's.

Each table is one row per value (``table.csv``: every figure at full precision, the run count
and the seeds) and the same as Markdown (``table.md``) the way the thesis prints it, our
column next to the thesis column. Where the thesis's "generations" is ambiguous both readings
are given — mean over the solved runs, and with unsolved runs counted as the generations run —
and the notes say which one the thesis's own rows fit (docs/decisions.md, "Chapter 8 analyses").
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from senmp.analysis import thesis_tables as tt
from senmp.analysis.chapter8 import (
    F2,
    SYSTEM_NAMES,
    CaseResult,
    Design,
    case_result,
    seeds_text,
)

Rows = dict[str, list[dict[str, Any]]]


@dataclass(frozen=True)
class Column:
    """A Markdown column: its header, the CSV column it shows and how."""

    header: str
    key: str
    fmt: Callable[[Any], str] = str


@dataclass
class Table:
    """One analysis's table: CSV rows, the Markdown columns and notes under the table."""

    title: str
    rows: list[dict[str, Any]]
    columns: list[Column]
    notes: list[str] = field(default_factory=list)

    def csv(self) -> str:
        keys = list(dict.fromkeys(k for r in self.rows for k in r))
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(keys)
        for r in self.rows:
            w.writerow(["" if _missing(r.get(k)) else r.get(k) for k in keys])
        return buf.getvalue()

    def markdown(self) -> str:
        lines = [f"**{self.title}**", "",
                 "| " + " | ".join(c.header for c in self.columns) + " |",
                 "|" + "|".join(" --- " for _ in self.columns) + "|"]
        for r in self.rows:
            lines.append("| " + " | ".join(
                "—" if _missing(r.get(c.key)) else c.fmt(r[c.key]) for c in self.columns) + " |")
        if self.notes:
            lines.append("")
            lines += [f"- {n}" for n in self.notes]
        return "\n".join(lines) + "\n"


def _missing(value: Any) -> bool:
    return value is None or (isinstance(value, float) and math.isnan(value))


def whole(value: Any) -> str:
    return f"{float(value):,.0f}"


def one(value: Any) -> str:
    return f"{float(value):,.1f}"


def _common(result: CaseResult) -> dict[str, Any]:
    return {"runs": result.runs, "solved": result.solved, "solved_pct": result.solved_pct}


def build_table(design: Design, rows: Rows) -> Table:
    """The table of ``design`` from each case's run rows (by case label)."""
    builders = {"population": _population, "radius": _radius, "normalisation": _two,
                "sigma": _two}
    table = builders[design.name](design, rows)
    table.notes.append(f"Ours: {len(design.seeds)} runs per value, seeds "
                       f"{seeds_text(design.seeds)}, at most {design.epochs:,} generations; "
                       f"solved = an acceptable solution within them.")
    return table


def _result(design: Design, rows: Rows, row: str, system: str) -> CaseResult | None:
    case = design.cases_of(row).get(system)
    return None if case is None else case_result(rows[case.label], design.epochs)


def _population(design: Design, rows: Rows) -> Table:
    k = len(design.seeds)
    out = []
    for row in design.rows:
        r = _result(design, rows, row, "dpnv")
        assert r is not None
        thesis = tt.TABLE5_SOLVED.get(int(row))
        out.append({"N": int(row), **_common(r),
                    "thesis_solved_of_10": thesis,
                    "thesis_solved_pct": None if thesis is None else 100.0 * thesis / 10,
                    "evaluations_mean_solved": r.evaluations_solved,
                    "evaluations_sd_solved": r.evaluations_sd,
                    "seeds": seeds_text(design.seeds)})
    cols = [Column("N", "N"), Column(f"Solved (ours, of {k})", "solved"),
            Column("Solved (thesis, of 10)", "thesis_solved_of_10"),
            Column("Solved % (ours)", "solved_pct", whole),
            Column("Solved % (thesis)", "thesis_solved_pct", whole),
            Column("Evaluations (ours, solved runs)", "evaluations_mean_solved", whole)]
    big = [(row, _result(design, rows, row, "dpnv")) for row in design.rows if int(row) >= 18]
    evals = [e["solved_evaluations"] for row, _ in big
             for e in rows[design.cases_of(row)["dpnv"].label] if e.get("solved")]
    notes = ["The thesis prints N = 2–4 and 18–32 as one row each; here every N is a row."]
    if evals:
        import numpy as np

        mean, sd = float(np.mean(evals)), float(np.std(evals, ddof=1)) if len(evals) > 1 else 0.0
        notes.append(f"Mean evaluations to a solution for N = 18–32: ours {mean:,.0f} "
                     f"(sd {sd:,.0f}, {len(evals)} solved runs), thesis "
                     f"{tt.TABLE5_EVALUATIONS_18_32[0]:,.0f} (sd "
                     f"{tt.TABLE5_EVALUATIONS_18_32[1]:,.0f}).")
    return Table("Table 5 (§8.1): population size N, DPNV", out, cols, notes)


def _radius(design: Design, rows: Rows) -> Table:
    k = len(design.seeds)
    out = []
    for row in design.rows:
        r = _result(design, rows, row, "dpnv")
        assert r is not None
        thesis: int | None
        if row == F2:
            thesis = tt.FIG47_SOLVED["F2"]
            key = "F2: ro = 0.0, normalizationradius = 0.3 (Fig. 47)"
        else:
            thesis = tt.TABLE6_SOLVED.get(float(row))
            key = row + (" (F1 of Fig. 47)" if float(row) == 0.3 else "")
        out.append({"ro": key, **_common(r), "thesis_solved_of_20": thesis,
                    "thesis_solved_pct": None if thesis is None else 100.0 * thesis / 20,
                    "generations_mean_solved": r.generations_solved,
                    "seeds": seeds_text(design.seeds)})
    cols = [Column("Radius offset ro", "ro"), Column(f"Solved (ours, of {k})", "solved"),
            Column("Solved (thesis, of 20)", "thesis_solved_of_20"),
            Column("Solved % (ours)", "solved_pct", whole),
            Column("Solved % (thesis)", "thesis_solved_pct", whole)]
    return Table("Table 6 (§8.2): initial radius offset ro, DPNV", out, cols)


def _two(design: Design, rows: Rows) -> Table:
    """Tables 7 and 8: solved % and generations for DPV and DPNV."""
    seven = design.name == "normalisation"
    thesis_rows: dict[Any, tt.SolvedGenerations] = tt.TABLE7 if seven else tt.TABLE8
    from senmp.analysis.chapter8 import parse_set

    def thesis_of(row: str) -> tt.SolvedGenerations | None:
        return thesis_rows.get(parse_set(row) if seven else float(row))

    g = design.epochs
    out = []
    for row in design.rows:
        entry: dict[str, Any] = {"normalized" if seven else "sigma2": row}
        thesis = thesis_of(row)
        for system in design.systems:
            r = _result(design, rows, row, system)
            assert r is not None
            entry |= {f"{system}_runs": r.runs, f"{system}_solved": r.solved,
                      f"{system}_solved_pct": r.solved_pct,
                      f"{system}_thesis_solved_pct":
                          None if thesis is None else getattr(thesis, f"{system}_solved_pct"),
                      f"{system}_generations_solved_runs": r.generations_solved,
                      f"{system}_generations_unsolved_as_{g}": r.generations_all,
                      f"{system}_thesis_generations":
                          None if thesis is None else getattr(thesis, f"{system}_generations")}
        entry["seeds"] = seeds_text(design.seeds)
        out.append(entry)
    # Table 7's generations are over the solved runs, Table 8's count unsolved runs as 1,000
    matching, other = (("generations_solved_runs", f"generations_unsolved_as_{g}") if seven
                       else (f"generations_unsolved_as_{g}", "generations_solved_runs"))
    names = {"generations_solved_runs": "solved runs",
             f"generations_unsolved_as_{g}": f"unsolved = {g:,}"}
    cols = [Column("Normalized" if seven else "σ²", "normalized" if seven else "sigma2")]
    for system in design.systems:
        s = SYSTEM_NAMES[system]
        cols += [Column(f"{s} solved % (ours)", f"{system}_solved_pct", whole),
                 Column(f"{s} solved % (thesis)", f"{system}_thesis_solved_pct", whole),
                 Column(f"{s} generations (ours, {names[matching]})", f"{system}_{matching}",
                        whole),
                 Column(f"{s} generations (thesis)", f"{system}_thesis_generations", whole),
                 Column(f"{s} generations (ours, {names[other]})", f"{system}_{other}", whole)]
    if seven:
        title = "Table 7 (§8.3): normalisation of θ (phase), φ (feedback), τ (tau)"
        note = ("The thesis's generations are a mean over the solved runs: its () row, DPNV "
                "10 % solved at 680 generations, can be nothing else. The column beside it "
                "counts unsolved runs as the generations run, for comparison.")
    else:
        title = "Table 8 (§8.4): initial σ² (offsetsigma = 2σ²)"
        note = ("The thesis's generations count unsolved runs as 1,000: its 0 % row prints "
                "1,000. The last column of each system is the mean over the solved runs.")
    return Table(title, out, cols, [note])


def symmetry_table(entries: list[dict[str, Any]], design: Design) -> Table:
    """Fig. 46's figure of merit: the mirror axis of generation 1 and the last, per run."""
    cols = [Column("Run (seed)", "seed"), Column("Generation", "generation"),
            Column("Mirror pairs", "pairs"), Column("Axis angle (°)", "angle_deg", one),
            Column("Mean pair residual", "mean_residual", lambda v: f"{float(v):.4g}"),
            Column("Relative residual", "relative_residual", lambda v: f"{float(v):.3f}"),
            Column("Thesis (Fig. 46)", "thesis")]
    notes = ["The thesis gives no number: by generation 1,000 the input and output clusters "
             "form 'an approximately symmetrical pattern' (Fig. 46). The relative residual is "
             "the mean pair residual over the RMS distance of the paired cluster means from "
             "the axis point (0 = exactly symmetric)."]
    return Table("Fig. 46 (§8.2): symmetry of a navigation ensemble", entries, cols, notes)
