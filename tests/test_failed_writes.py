"""A failed write never costs the previous output: figures, animations, reports, analysis
tables and figures, sweep and bench summaries each survive a real file-size limit (``ulimit
-f``: EFBIG, SIGXFSZ ignored) that stops their rewrite, and no temporary file is left."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import senmp
from senmp.cli import main

EXAMPLES = Path(__file__).resolve().parents[1] / "examples" / "thesis"

LIMITED = """\
import resource, signal, sys
from senmp.cli import main
{preload}
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
resource.setrlimit(resource.RLIMIT_FSIZE, ({limit}, {limit}))
{body}
"""


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(Path(senmp.__file__).parents[1])
    return env


def _limited(limit: int, body: str, preload: str = "") -> subprocess.CompletedProcess[str]:
    """Python running ``body`` under a file-size limit of ``limit`` bytes (set after the
    imports in ``preload``, so that no import-time cache write meets it)."""
    code = LIMITED.format(preload=preload, limit=limit, body=body)
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=_env(), timeout=300)


def _cli_limited(limit: int, argv: list[str]) -> subprocess.CompletedProcess[str]:
    return _limited(limit, f"sys.exit(main({argv!r}))",
                    preload="import senmp.viz.runs, senmp.viz.report, senmp.analysis.study, "
                            "senmp.commands.analyses, senmp.commands.chapter8")


def _files(d: Path) -> dict[str, bytes]:
    """Every file under ``d`` (but the lock) by relative path, with its bytes."""
    return {str(p.relative_to(d)): p.read_bytes() for p in sorted(d.rglob("*"))
            if p.is_file() and p.name != ".lock"}


def _temporaries(d: Path) -> list[Path]:
    return [p for p in d.rglob(".*") if ".tmp" in p.name]


def _one_failed_write(proc: subprocess.CompletedProcess[str], where: Path) -> None:
    """One line, exit 2, naming a file under ``where`` (not its temporary) and the reason."""
    assert proc.returncode == 2, proc.stderr
    err = proc.stderr
    assert err.startswith("senmp: ") and err.count("\n") == 1, err
    assert "File too large" in err and str(where) in err and ".tmp" not in err, err


@pytest.fixture(scope="module")
def xor_run(tmp_path_factory) -> Path:
    from senmp.config import load_config
    from senmp.run import Run

    d = tmp_path_factory.mktemp("xor") / "run"
    Run(load_config(EXAMPLES / "xor.xml").with_epochs(6), seed=2, out=d, workers=1).run()
    return d


def test_a_failed_plot_keeps_the_old_figures(xor_run, tmp_path) -> None:
    out = tmp_path / "figures"
    assert main(["plot", str(xor_run), "--out", str(out), "--format", "png,svg"]) == 0
    before = _files(out)
    assert min(len(b) for b in before.values()) > 3000
    _one_failed_write(_cli_limited(3000, ["plot", str(xor_run), "--out", str(out),
                                          "--format", "png,svg"]), out)
    assert _files(out) == before and _temporaries(out) == []


def test_a_failed_animation_keeps_the_old_gif(xor_run, tmp_path) -> None:
    stem = tmp_path / "anim" / "migration"
    argv = ["animate", str(xor_run), "--out", str(stem), "--frames", "3", "--size", "160",
            "--no-mp4"]
    assert main(argv) == 0
    before = _files(stem.parent)
    assert list(before) == ["migration.gif"] and len(before["migration.gif"]) > 2000
    _one_failed_write(_cli_limited(2000, argv), stem.parent)
    assert _files(stem.parent) == before and _temporaries(stem.parent) == []


def test_a_failed_report_keeps_the_old_page(xor_run, tmp_path) -> None:
    page = tmp_path / "rep" / "report.html"
    argv = ["report", str(xor_run), "--out", str(page), "--no-animation"]
    assert main(argv) == 0
    before = page.read_bytes()
    assert len(before) > 20_000 and before.rstrip().endswith(b"</html>")
    _one_failed_write(_cli_limited(20_000, argv), page.parent)
    assert page.read_bytes() == before and _temporaries(page.parent) == []


def test_a_failed_analysis_report_keeps_the_old_page(tmp_path) -> None:
    d = tmp_path / "analysis"
    d.mkdir()
    (d / "table.md").write_text("**Table 6 (§8.2): initial radius offset ro, DPNV**\n\n"
                                "| Radius offset ro | Solved |\n| --- | --- |\n| 0.0 | 1 |\n"
                                + "".join(f"- note {i} {'x' * 60}\n" for i in range(80)))
    (d / "analysis.json").write_text(json.dumps({
        "analysis": "radius", "table": "Table 6", "epochs": 3, "seeds": [1], "systems": ["dpnv"],
        "rows": ["0.0"], "cases": [], "figures": [], "finished": True}))
    assert main(["report", str(d)]) == 0
    before = (d / "report.html").read_bytes()
    assert len(before) > 6000
    _one_failed_write(_cli_limited(6000, ["report", str(d)]), d)
    assert (d / "report.html").read_bytes() == before and _temporaries(d) == []


def test_a_failed_analysis_rewrite_keeps_its_table_and_figures(tmp_path) -> None:
    """Rerunning a finished analysis rewrites its tables and figures from the runs; the limit
    lets every table through and stops the first figure, which must stay as it was."""
    d = tmp_path / "population"
    argv = ["analysis", "population", "--values", "2", "--runs", "1", "--epochs", "2",
            "--workers", "1", "--out", str(d), "--quiet"]
    assert main(argv) == 0
    before = _files(d)
    figures = {k: v for k, v in before.items() if k.endswith((".png", ".svg"))}
    tables = {k: v for k, v in before.items() if k.endswith((".md", ".csv", ".json"))}
    assert {"table5.png", "table5.svg", "table.md", "table.csv"} <= set(before)
    limit = max(len(v) for v in tables.values()) + 200
    assert limit < min(len(v) for v in figures.values())
    _one_failed_write(_cli_limited(limit, argv), d)
    after = _files(d)
    assert {k: after[k] for k in figures} == figures
    assert after["table.md"] == before["table.md"] and after["table.csv"] == before["table.csv"]
    assert _temporaries(d) == []


def test_a_failed_sweep_summary_keeps_the_old_one(tmp_path) -> None:
    s = tmp_path / "sweep"
    argv = ["sweep", str(EXAMPLES / "xor.xml"), "--seeds", "1-2", "--epochs", "3", "--out",
            str(s), "--workers", "1", "--quiet"]
    assert main(argv) == 0
    runs_csv, table = (s / "runs.csv").read_bytes(), (s / "sweep.json").read_bytes()
    assert len(runs_csv) + 200 < len(table)
    # runs.csv is rewritten, sweep.json fails; the start's 64 KiB writability check (which a
    # limit this small would fail first, tested in tests/run/test_sweep_hardening.py) is off
    proc = _limited(len(runs_csv) + 100, f"sys.exit(main({argv!r}))",
                    preload="import senmp.run.sweep as sweep\n"
                            "sweep.check_writable = lambda path: None")
    _one_failed_write(proc, s / "sweep.json")
    assert (s / "sweep.json").read_bytes() == table
    assert (s / "runs.csv").read_bytes() == runs_csv and _temporaries(s) == []


def _bench_results(out: Path) -> tuple[object, list[object]]:
    """A bench's results for two runs, as ``senmp bench`` writes them into ``out``."""
    from senmp.bench import double_pole as bench

    runs = [bench.RunRecord("dpv", "senmp", s, True, 1000 * s, 20, 0.5, 48, 1e5) for s in (1, 2)]
    writer = bench.ResultWriter(out)
    for r in runs:
        writer.add(r)
    writer.finish(runs, bench.summarise(runs, bench.PRESETS["dpv"]), {"note": "first"})
    return writer, runs


def test_a_failed_bench_write_keeps_its_rows_and_summary(tmp_path) -> None:
    """``runs.csv`` grows a row per finished run; a row that cannot be written leaves the
    table of the runs before it, and a summary that cannot be written the old summary."""
    import inspect

    out, reference = tmp_path / "bench", tmp_path / "reference"
    _bench_results(reference)[0].close()  # the writer owns its directory until closed
    size = len((reference / "runs.csv").read_bytes())
    assert min(len(b) for b in _files(reference).values() if b[:1] != b"p") > size + 50
    body = f"""\
from pathlib import Path
from senmp.bench import double_pole as bench
from senmp.errors import RunError
{inspect.getsource(_bench_results)}
writer, runs = _bench_results(Path({str(out)!r}))
resource.setrlimit(resource.RLIMIT_FSIZE, ({size + 50}, {size + 50}))
big = bench.RunRecord("dpv", "cma-es", 3, False, 0, 0, 0.0, 0, 0.0, error="E" * 400)
summary = bench.summarise(runs + [big], bench.PRESETS["dpv"])
for step in (lambda: writer.add(big),
             lambda: writer.finish(runs + [big], summary, {{"note": "x"}})):
    try:
        step()
    except RunError as exc:
        print(exc)
"""
    proc = _limited(10**8, body.replace("    from senmp.bench import double_pole as bench\n", ""),
                    preload="import senmp.bench.double_pole")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.splitlines() == [f"{out / name}: cannot write (File too large)"
                                        for name in ("runs.csv", "summary.json")]
    assert _files(out) == _files(reference) and _temporaries(out) == []
