"""The report page on its own: self-contained, escaped, and rendered by headless Chromium."""

from __future__ import annotations

import re
from html.parser import HTMLParser

import numpy as np
import pytest
from viz_checks import assert_sensible_image, image_pixels, load_in_chromium

from senmp.errors import SenmpError
from senmp.viz._mpl import new_figure, png_bytes
from senmp.viz.report import ReportImage, RunSection, render_html, write_html


class _Refs(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.refs: list[tuple[str, str, str]] = []
        self.tags: list[str] = []

    def handle_starttag(self, tag, attrs) -> None:
        self.tags.append(tag)
        for name, value in attrs:
            if name in ("src", "href", "srcset", "poster", "data", "action"):
                self.refs.append((tag, name, value or ""))


def small_png(colour: str = "#1f4e9c") -> bytes:
    fig = new_figure(4, 3)
    ax = fig.add_subplot()
    ax.plot(np.arange(10), np.arange(10) ** 2, color=colour)
    ax.set_title("test")
    return png_bytes(fig, dpi=80)


def small_gif() -> bytes:
    import io

    from PIL import Image

    frames = [Image.new("RGB", (64, 48), c) for c in ("red", "green", "blue")]
    buf = io.BytesIO()
    frames[0].save(buf, format="GIF", save_all=True, append_images=frames[1:], duration=100)
    return buf.getvalue()


def sample_page() -> str:
    run = RunSection(
        name="xor <seed 1>", source="/tmp/run&1",
        config_xml="<controller epochs='10'><xorsystem mse='0.1'/></controller>",
        summary={"seed": 1, "generations": 10, "solved": True, "best_fitness": 1000.0,
                 "milestones": {"perfect": 3}},
        images=[ReportImage("fitness", small_png()), ReportImage("animation", small_gif())],
        notes=["a note"],
    )
    other = RunSection(name="second", source="/tmp/b", config_xml="<controller/>", summary={},
                       images=[ReportImage("diameter", small_png("#d62728"))])
    return render_html("Report", [run, other], comparison=[ReportImage("all", small_png())])


def test_page_refers_to_nothing_outside_itself() -> None:
    page = sample_page()
    parser = _Refs()
    parser.feed(page)
    assert parser.refs, "no references at all: the test would prove nothing"
    for tag, name, value in parser.refs:
        assert value.startswith(("data:image/png;base64,", "data:image/gif;base64,", "#")), (
            tag, name, value[:40])
    assert "script" not in parser.tags and "link" not in parser.tags
    assert re.search(r"https?://", page) is None
    assert "Content-Security-Policy" in page and "default-src 'none'" in page


def test_page_escapes_text_and_shows_the_config() -> None:
    page = sample_page()
    assert "&lt;controller epochs=&#x27;10&#x27;&gt;" in page
    assert "xor &lt;seed 1&gt;" in page and "/tmp/run&amp;1" in page
    assert "<th>milestones</th><td>perfect: 3</td>" in page
    assert 'href="#run-2"' in page and 'id="run-2"' in page


def test_the_summary_prints_a_seed_plain_and_counts_with_separators() -> None:
    page = render_html("r", [RunSection("a", "s", "", {"seed": 4922682171146237731,
                                                        "evaluations": 1234567})])
    assert "<th>seed</th><td>4922682171146237731</td>" in page
    assert "<th>evaluations</th><td>1,234,567</td>" in page


def test_report_images_must_be_png_or_gif() -> None:
    with pytest.raises(SenmpError, match="neither PNG nor GIF"):
        render_html("r", [RunSection("a", "s", "", {}, images=[ReportImage("x", b"BM....")])])
    with pytest.raises(SenmpError, match="at least one run"):
        render_html("r", [])


@pytest.mark.browser
def test_page_renders_in_chromium_with_every_image(chromium, tmp_path) -> None:
    path = write_html(tmp_path / "report.html", sample_page())
    load = load_in_chromium(chromium, path)
    assert load.console_errors == [] and load.page_errors == []
    assert load.outside_requests == []
    assert load.title == "Report"
    assert len(load.images) == 4
    for img in load.images:
        assert img["complete"] and img["naturalWidth"] > 0 and img["naturalHeight"] > 0, img
        assert img["width"] > 0 and img["height"] > 0, img
    shot = assert_sensible_image(load.screenshot, min_size=(1400, 900))
    # the blue header band is drawn at the top of the page
    top = image_pixels(load.screenshot)[10, 700]
    assert abs(int(top[2]) - 0x9C) < 20 and int(top[0]) < 60, top
    assert shot.shape[0] > 900


@pytest.mark.browser
def test_a_broken_image_is_detected(chromium, tmp_path) -> None:
    """The harness itself: a page with an undecodable image and an outside request fails."""
    path = tmp_path / "bad.html"
    path.write_text('<!DOCTYPE html><html><head><title>bad</title></head><body>'
                    '<img src="data:image/png;base64,AAAA" alt="broken">'
                    '<img src="http://example.invalid/x.png" alt="remote"></body></html>')
    load = load_in_chromium(chromium, path)
    assert load.outside_requests == ["http://example.invalid/x.png"]
    assert any(img["naturalWidth"] == 0 for img in load.images)
