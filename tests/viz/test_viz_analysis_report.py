"""``senmp report DIR`` of an analysis directory: its table and figures on one self-contained
page, rendered by headless Chromium like the run report."""

from __future__ import annotations

import json
import re
from html.parser import HTMLParser

import numpy as np
import pytest
from viz_checks import assert_sensible_image, load_in_chromium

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

    path = build_analysis_report(analysis_dir)
    load = load_in_chromium(chromium, path)
    assert load.console_errors == [] and load.page_errors == []
    assert load.outside_requests == []
    assert load.title == "senmp analysis radius"
    assert len(load.images) == 2
    for img in load.images:
        assert img["complete"] and img["naturalWidth"] > 0 and img["width"] > 0, img
    assert_sensible_image(load.screenshot, min_size=(1400, 900))
