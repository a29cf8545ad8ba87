"""An analysis added from outside the package: the spread of XOR runs over two population
sizes, in a module of its own in tmp_path, registered with ``ANALYSES.register`` or found
through the ``senmp.analyses`` entry point (a hand-written dist-info on ``sys.path``), run by
``senmp analysis NAME`` at a tiny scale and rendered by ``senmp report``; and a broken analysis
plugin, one line naming it."""

from __future__ import annotations

import csv
import importlib.metadata
import json
import sys
from pathlib import Path

import pytest

from senmp.analysis.base import ANALYSES
from senmp.cli import main

XOR = Path(__file__).resolve().parents[2] / "examples" / "thesis" / "xor.xml"

SPREAD = f'''
"""The spread of XOR runs over population sizes: one module, one Analysis."""

from matplotlib.figure import Figure

from senmp.analysis.base import Analysis
from senmp.analysis.chapter8 import Design, checked
from senmp.analysis.runner import Case
from senmp.analysis.tables import Column, Table
from senmp.config import load_config


def design(options):
    sizes = [int(v) for v in (options.values or ["4", "6"])]
    seeds = list(range(options.seed0, options.seed0 + (options.runs or 2)))
    base = load_config({str(XOR)!r}).with_epochs(options.epochs or 3)
    cases = [Case(str(n), "xor", f"xor-configs={{n}}", base.with_senmp(configs=n))
             for n in sizes]
    return Design("xorspread", "Spread", cases, seeds, options.epochs or 3,
                  [str(n) for n in sizes], ["xor"])


def table(design, base, rows):
    out = []
    for case in design.cases:
        runs = rows.get(case.label, [])
        best = [float(r["best_fitness"]) for r in runs]
        out.append({{"N": case.row, "runs": len(runs),
                    "solved": sum(bool(r["solved"]) for r in runs),
                    "best_min": min(best), "best_max": max(best)}})
    cols = [Column("N", "N"), Column("Runs", "runs"), Column("Solved", "solved"),
            Column("Best (min)", "best_min", lambda v: f"{{v:.1f}}"),
            Column("Best (max)", "best_max", lambda v: f"{{v:.1f}}")]
    return Table("Spread: best fitness of XOR runs by population size", out, cols)


def figures(design, base, table):
    fig = Figure(figsize=(4, 3))
    ax = fig.add_subplot()
    for i, r in enumerate(table.rows):
        ax.plot([i, i], [r["best_min"], r["best_max"]], color="black")
    return [("spread", "best fitness, lowest to highest run, per population size", fig)]


ANALYSIS = Analysis("xorspread", "the spread of XOR runs", "Spread",
                    checked("xorspread", design), table, figures,
                    subtitle=lambda m: "the spread of %d runs per size" % len(m["seeds"]))
'''

BROKEN = "raise RuntimeError('needs a GPU')\n"


def _site(tmp_path: Path, entries: dict[str, str]) -> Path:
    """The plugin modules and a dist-info declaring ``entries`` in group senmp.analyses."""
    site = tmp_path / "site"
    info = site / "senmp_spread-0.1.dist-info"
    info.mkdir(parents=True)
    (site / "senmp_spread.py").write_text(SPREAD)
    (site / "senmp_spread_broken.py").write_text(BROKEN)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: senmp-spread\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(
        "[senmp.analyses]\n" + "".join(f"{k} = {v}\n" for k, v in entries.items()))
    return site


@pytest.fixture
def site(tmp_path, monkeypatch):
    """The dist-info's entry points, and only they, in the group senmp.analyses (whatever else
    is installed)."""
    site = _site(tmp_path, {"xorspread": "senmp_spread:ANALYSIS",
                            "brokenspread": "senmp_spread_broken:ANALYSIS"})
    monkeypatch.syspath_prepend(str(site))
    found = [ep for d in importlib.metadata.distributions(path=[str(site)])
             for ep in d.entry_points if ep.group == "senmp.analyses"]
    real = importlib.metadata.entry_points
    monkeypatch.setattr(importlib.metadata, "entry_points",
                        lambda **kw: found if kw.get("group") == "senmp.analyses"
                        else real(**kw))
    yield site
    for name in ("xorspread", "brokenspread"):
        ANALYSES.unregister(name)  # forgets what the entry point loaded or failed to load
    sys.modules.pop("senmp_spread", None)
    sys.modules.pop("senmp_spread_broken", None)


def _run_and_report(out: Path, capsys) -> None:
    assert main(["analysis", "xorspread", "--values", "4,6", "--runs", "2", "--epochs", "2",
                 "--workers", "1", "--quiet", "--out", str(out)]) == 0, capsys.readouterr().err
    with open(out / "table.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [(r["N"], r["runs"]) for r in rows] == [("4", "2"), ("6", "2")]
    for n in (4, 6):  # the runs are real run directories of N networks, two seeds each
        summaries = sorted((out / "runs" / f"xor-configs={n}").glob("seed-*/summary.json"))
        assert len(summaries) == 2
        best = [json.loads(p.read_text())["best_fitness"] for p in summaries]
        row = next(r for r in rows if r["N"] == str(n))
        assert float(row["best_min"]) == min(best) and float(row["best_max"]) == max(best)
    manifest = json.loads((out / "analysis.json").read_text())
    assert manifest["analysis"] == "xorspread" and manifest["finished"]
    assert [f["stem"] for f in manifest["figures"]] == ["spread"]
    assert (out / "spread.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    capsys.readouterr()
    assert main(["report", str(out)]) == 0, capsys.readouterr().err
    page = (out / "report.html").read_text()
    assert "senmp analysis xorspread" in page and page.count("<img") == 1
    assert "Spread: best fitness of XOR runs by population size" in page
    assert "the spread of 2 runs per size" in page  # the analysis's own subtitle


def test_an_analysis_registered_in_this_process_runs_and_reports(tmp_path, monkeypatch,
                                                                 capsys) -> None:
    monkeypatch.syspath_prepend(str(_site(tmp_path, {})))
    import senmp_spread

    ANALYSES.register("xorspread", senmp_spread.ANALYSIS)
    try:
        _run_and_report(tmp_path / "spread", capsys)
    finally:
        ANALYSES.unregister("xorspread")
        sys.modules.pop("senmp_spread", None)


def test_an_analysis_of_an_entry_point_runs_and_reports(site, tmp_path, capsys) -> None:
    assert "xorspread" in ANALYSES.names() and not ANALYSES.is_builtin("xorspread")
    _run_and_report(tmp_path / "spread", capsys)


def test_a_broken_analysis_plugin_is_one_line_naming_it(site, tmp_path, capsys) -> None:
    assert main(["analysis", "brokenspread", "--out", str(tmp_path / "b")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert ("entry point 'brokenspread' = 'senmp_spread_broken:ANALYSIS' of group "
            "'senmp.analyses' of distribution 'senmp-spread' failed to load "
            "(RuntimeError: needs a GPU)") in err, err
    assert not (tmp_path / "b").exists()
    # the other analyses do not depend on it
    assert main(["analysis", "population", "--values", "x", "--out",
                 str(tmp_path / "p")]) == 2
    assert "is not an integer" in capsys.readouterr().err
