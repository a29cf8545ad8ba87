"""``senmp report DIR`` of an analysis directory: its table and figures on one self-contained
page, rendered by headless Chromium like the run report."""

from __future__ import annotations

import json
import re
from html.parser import HTMLParser

import numpy as np
import pytest
from viz_checks import assert_sensible_image, load_in_chromium

from senmp.analysis.base import ANALYSES
from senmp.analysis.tables import Column, Table
from senmp.cli import main
from senmp.viz._mpl import new_figure, png_bytes


class _Page(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.refs: list[str] = []
        self.cells: list[str] = []
        self._in_cell = False

    def handle_starttag(self, tag, attrs) -> None:
        self._in_cell = tag in ("td", "th")
        self.refs += [v or "" for k, v in attrs if k in ("src", "href", "srcset", "data")]

    def handle_data(self, data) -> None:
        if self._in_cell:
            self.cells.append(data)
            self._in_cell = False


def _png(width: float) -> bytes:
    fig = new_figure(width, 3)
    fig.add_subplot().plot(np.arange(5), np.arange(5) ** 2)
    return png_bytes(fig, dpi=80)


@pytest.fixture
def analysis_dir(tmp_path):
    """An analysis directory as ``senmp analysis`` leaves it (table, figures, manifest)."""
    table = Table("Table 6 (§8.2): initial radius offset ro, DPNV",
                  [{"ro": "0.0", "solved": 2, "thesis": 20}, {"ro": "F2 <ref>", "solved": 1,
                                                              "thesis": 19}],
                  [Column("Radius offset ro", "ro"), Column("Solved (ours, of 2)", "solved"),
                   Column("Solved (thesis, of 20)", "thesis")], ["a note & more"])
    (tmp_path / "table.md").write_text(table.markdown())
    (tmp_path / "table.csv").write_text(table.csv())
    (tmp_path / "table6.png").write_bytes(_png(5))
    (tmp_path / "fig45.png").write_bytes(_png(14))
    (tmp_path / "analysis.json").write_text(json.dumps({
        "analysis": "radius", "table": "Table 6", "epochs": 3, "seeds": [1, 2],
        "systems": ["dpnv"], "rows": ["0.0", "F2"],
        "cases": [{"row": "0.0", "system": "dpnv", "directory": "runs/dpnv-offsetradius=0.0"}],
        "figures": [{"stem": "table6", "caption": "Table 6: solved %"},
                    {"stem": "fig45", "caption": "Fig. 45: initial distributions"}],
        "finished": True}))
    return tmp_path


def test_report_of_an_analysis_shows_its_table_escaped(analysis_dir, capsys) -> None:
    assert main(["report", str(analysis_dir)]) == 0
    page_path = analysis_dir / "report.html"
    assert capsys.readouterr().out.strip() == str(page_path)
    page = page_path.read_text()
    parser = _Page()
    parser.feed(page)
    assert len(parser.refs) == 2 and all(r.startswith("data:image/png;base64,")
                                         for r in parser.refs)
    assert re.search(r"https?://", page) is None and "<script" not in page
    assert parser.cells[:3] == ["Radius offset ro", "Solved (ours, of 2)",
                                "Solved (thesis, of 20)"]
    assert "F2 &lt;ref&gt;" in page and "a note &amp; more" in page
    assert "runs/dpnv-offsetradius=0.0" in page


def test_an_analysis_without_its_table_is_one_line(analysis_dir, capsys) -> None:
    (analysis_dir / "table.md").unlink()
    assert main(["report", str(analysis_dir)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("senmp: ") and "no table.md yet" in err and "\n" not in err


@pytest.mark.browser
def test_analysis_page_renders_in_chromium(chromium, analysis_dir) -> None:
    from senmp.viz.analysis_report import build_analysis_report

    path = build_analysis_report(analysis_dir, analyses=ANALYSES)
    load = load_in_chromium(chromium, path)
    assert load.console_errors == [] and load.page_errors == []
    assert load.outside_requests == []
    assert load.title == "senmp analysis radius"
    assert len(load.images) == 2
    for img in load.images:
        assert img["complete"] and img["naturalWidth"] > 0 and img["width"] > 0, img
    assert_sensible_image(load.screenshot, min_size=(1400, 900))


# -- a damaged or hostile analysis directory: one line naming the file, exit 2, no page -------
def _manifest(d):
    return json.loads((d / "analysis.json").read_text())


def _set_manifest(d, **changes) -> None:
    (d / "analysis.json").write_text(json.dumps({**_manifest(d), **changes}))


def _refused(d, capsys, *words: str) -> None:
    assert main(["report", str(d)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("senmp: ") and err.count("\n") == 1 and "Traceback" not in err, err
    for word in words:
        assert word in err, err
    assert not (d / "report.html").exists()


@pytest.fixture
def secret_png(tmp_path_factory):
    """A real PNG outside the analysis directory, the file an attacker wants embedded."""
    path = tmp_path_factory.mktemp("elsewhere") / "secret.png"
    path.write_bytes(_png(3))
    return path


def test_a_traversing_figure_stem_is_refused_and_nothing_embedded(analysis_dir, secret_png,
                                                                  capsys) -> None:
    depth = len(analysis_dir.resolve().parts)
    stem = "../" * depth + str(secret_png.with_suffix("")).lstrip("/")  # ../../../../tmp/...
    assert (analysis_dir / f"{stem}.png").resolve() == secret_png.resolve()
    _set_manifest(analysis_dir, figures=[{"stem": stem, "caption": "secret"}])
    _refused(analysis_dir, capsys, "analysis.json: figures[0].stem", "leads outside")
    _set_manifest(analysis_dir, figures=[{"stem": str(secret_png.with_suffix("")),
                                          "caption": "secret"}])
    _refused(analysis_dir, capsys, "figures[0].stem", "is an absolute path")


def test_a_figure_that_is_a_symlink_out_of_the_directory_is_refused(analysis_dir, secret_png,
                                                                     capsys) -> None:
    (analysis_dir / "fig45.png").unlink()
    (analysis_dir / "fig45.png").symlink_to(secret_png)
    _refused(analysis_dir, capsys, "figures[1].stem", "'fig45.png' leads outside")


@pytest.mark.parametrize("directory, words", [
    ("/etc", ("cases[0].directory", "'/etc' is an absolute path")),
    ("runs/../../../etc", ("cases[0].directory", "leads outside")),
    ("", ("cases[0].directory", "is not a path")),
    ("linked/passwd", ("cases[0].directory", "leads outside")),  # linked -> /etc
])
def test_a_case_directory_outside_the_analysis_is_refused(analysis_dir, capsys, directory,
                                                          words) -> None:
    (analysis_dir / "linked").symlink_to("/etc")
    _set_manifest(analysis_dir, cases=[{"row": "0.0", "system": "dpnv",
                                        "directory": directory}])
    _refused(analysis_dir, capsys, *words)


def test_paths_inside_the_analysis_are_fine_even_through_a_symlink(analysis_dir,
                                                                    capsys) -> None:
    (analysis_dir / "figs").mkdir()
    (analysis_dir / "fig45.png").rename(analysis_dir / "figs" / "f.png")
    (analysis_dir / "fig45.png").symlink_to(analysis_dir / "figs" / "f.png")
    _set_manifest(analysis_dir, cases=[{"row": "0.0", "system": "dpnv",
                                        "directory": "runs/x/../dpnv-offsetradius=0.0"}])
    assert main(["report", str(analysis_dir)]) == 0, capsys.readouterr().err
    assert (analysis_dir / "report.html").read_text().count("<img") == 2


MANIFEST_DAMAGE = {
    "garbled": (lambda d: (d / "analysis.json").write_text('{"analysis": "radius", "ta'),
                ("analysis.json: not JSON (line 1",)),
    "a list": (lambda d: (d / "analysis.json").write_text("[]"),
               ("analysis.json: not an analysis manifest (a JSON object), found a list",)),
    "not UTF-8": (lambda d: (d / "analysis.json").write_bytes(b'{"analysis": "\xff"}'),
                  ("analysis.json: not UTF-8 text (byte 14)",)),
    "unknown analysis": (lambda d: _set_manifest(d, analysis="bogus"),
                         ("analysis.json: 'analysis' is 'bogus', not one of population",)),
    "another table": (lambda d: _set_manifest(d, table="Table 5"),
                      ("'table' is \"Table 5\", but the radius analysis writes Table 6",)),
    "seeds as text": (lambda d: _set_manifest(d, seeds="1,2"),
                      ("'seeds' must be a list of whole numbers, found text",)),
    "epochs as text": (lambda d: _set_manifest(d, epochs="3"),
                       ("'epochs' must be a whole number >= 1, found text",)),
    "no cases": (lambda d: _set_manifest(d, cases=None),
                 ("'cases' must be a list, found null",)),
    "a figure as text": (lambda d: _set_manifest(d, figures=["table6"]),
                         ("'figures[0]' must be an object, found text",)),
    "a number as directory": (lambda d: _set_manifest(d, cases=[{"row": "0.0", "system": "x",
                                                                 "directory": 5}]),
                              ("'cases[0].directory' must be text, found a whole number",)),
    "finished as text": (lambda d: _set_manifest(d, finished="yes"),
                         ("'finished' must be true or false, found text",)),
    "a figure missing": (lambda d: (d / "fig45.png").unlink(),
                         ("fig45.png: listed in", "(figures[1]) but missing")),
    "a figure not a PNG": (lambda d: (d / "fig45.png").write_bytes(b"\x89PNG\r\n\x1a\nxx"),
                           ("fig45.png: not a PNG image that can be decoded",)),
}


@pytest.mark.parametrize("damage", MANIFEST_DAMAGE)
def test_a_damaged_manifest_is_one_line_naming_it(analysis_dir, capsys, damage) -> None:
    change, words = MANIFEST_DAMAGE[damage]
    change(analysis_dir)
    _refused(analysis_dir, capsys, *words)


def _cut(d, marker: str, keep: int) -> None:
    """Cut ``table.md`` ``keep`` characters after the start of ``marker``."""
    text = (d / "table.md").read_text()
    (d / "table.md").write_text(text[:text.index(marker) + keep])


def _other_table(d) -> None:
    table = Table("Table 5 (§8.1): population size N, DPNV", [{"N": 2}, {"N": 4}],
                  [Column("N", "N")])
    (d / "table.md").write_text(table.markdown())


TABLE_DAMAGE = {
    "not UTF-8": (lambda d: (d / "table.md").write_bytes(
        (d / "table.md").read_bytes().replace("§".encode(), b"\xa7")),
                  ("table.md: not UTF-8 text (byte 11)",)),
    "cut in a row": (lambda d: _cut(d, "| F2 <ref>", 6), ("table.md:6: cut short",)),
    "cut in a note": (lambda d: _cut(d, "- a note", 5),
                      ("table.md:8: cut short (the last line has no line end)",)),
    "cut after a row": (lambda d: _cut(d, "| F2 <ref>", 0),
                        ("table.md: 'Table 6 (§8.2): initial radius offset ro' has 1 row, "
                         "analysis.json lists 2 values",)),
    "empty": (lambda d: (d / "table.md").write_text(""), ("table.md: empty",)),
    "a row of other width": (lambda d: (d / "table.md").write_text(
        (d / "table.md").read_text().replace("| 0.0 | 2 |", "| 0.0 | 2 | 9 |")),
                             ("table.md:5: 4 cells, where the table's header has 3",)),
    "another analysis's table": (_other_table,
                                 ("table.md: holds 'Table 5 (§8.1): population size N, DPNV', "
                                  "not the Table 6 that analysis.json names",)),
}


@pytest.mark.parametrize("damage", TABLE_DAMAGE)
def test_a_damaged_table_is_one_line_naming_it(analysis_dir, capsys, damage) -> None:
    change, words = TABLE_DAMAGE[damage]
    change(analysis_dir)
    _refused(analysis_dir, capsys, *words)


def test_the_report_knows_the_table_of_every_analysis() -> None:
    """The table each registered analysis names is the one its design writes."""
    from senmp.analysis.adaptation import PlasticityDesign
    from senmp.analysis.base import ANALYSES
    from senmp.analysis.chapter8 import Options, design

    assert set(ANALYSES.local_names()) >= {"population", "radius", "normalisation", "sigma",
                                           "symmetry", "plasticity"}
    for name in ANALYSES.local_names():
        if name != "plasticity":
            assert design(name, Options(runs=1, epochs=1)).table == ANALYSES.get(name).table
    assert PlasticityDesign.table == ANALYSES.get("plasticity").table


def test_a_report_html_link_out_of_the_directory_is_replaced_not_followed(
        analysis_dir, tmp_path_factory, capsys) -> None:
    victim = tmp_path_factory.mktemp("home") / ".profile"
    victim.write_text("export PATH=/usr/bin\n")
    (analysis_dir / "report.html").symlink_to(victim)
    assert main(["report", str(analysis_dir)]) == 0, capsys.readouterr().err
    assert victim.read_text() == "export PATH=/usr/bin\n"
    page = analysis_dir / "report.html"
    assert not page.is_symlink() and page.read_text().startswith("<!DOCTYPE html>")


def test_a_rerun_with_more_values_still_running_is_not_damage(analysis_dir, capsys) -> None:
    """A rerun writes its new manifest first and the table when it ends: until then the
    table has fewer rows than the manifest's values."""
    _set_manifest(analysis_dir, rows=["0.0", "F2", "0.6"], finished=False)
    assert main(["report", str(analysis_dir)]) == 0, capsys.readouterr().err
    (analysis_dir / "report.html").unlink()
    _set_manifest(analysis_dir, finished=True)
    _refused(analysis_dir, capsys, "has 2 rows, analysis.json lists 3 values")
