"""Checks shared by the figure tests: real images, valid SVG, and loading a page in Chromium."""

from __future__ import annotations

import io
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
    "--disable-component-update", "--disable-sync", "--no-first-run",
]


def image_pixels(data: bytes | Path, kind: str | None = None) -> np.ndarray:
    """Decode a PNG/GIF (first frame) to RGB pixels, checking its format."""
    from PIL import Image

    raw = data.read_bytes() if isinstance(data, Path) else data
    with Image.open(io.BytesIO(raw)) as img:
        if kind is not None:
            assert img.format == kind, f"expected {kind}, got {img.format}"
        img.load()
        return np.asarray(img.convert("RGB"))


def assert_sensible_image(
    data: bytes | Path, kind: str = "PNG", min_size: tuple[int, int] = (300, 200)
) -> np.ndarray:
    """A real picture: decodes, is at least ``min_size`` (w, h), and is not one flat colour
    (ink covers a visible share of the canvas)."""
    px = image_pixels(data, kind)
    h, w = px.shape[:2]
    assert w >= min_size[0] and h >= min_size[1], f"image only {w}x{h}"
    assert w <= 8000 and h <= 8000, f"image absurdly large {w}x{h}"
    ink = (px.astype(int).sum(axis=2) < 600).mean()
    assert 0.005 < ink < 0.9, f"ink coverage {ink:.4f} is not a drawn figure"
    return px


def assert_valid_svg(path: Path) -> None:
    import xml.etree.ElementTree as ET

    root = ET.parse(path).getroot()
    assert root.tag.endswith("svg")
    assert path.stat().st_size > 2000


@dataclass
class PageLoad:
    console_errors: list[str] = field(default_factory=list)
    page_errors: list[str] = field(default_factory=list)
    outside_requests: list[str] = field(default_factory=list)
    images: list[dict] = field(default_factory=list)
    screenshot: bytes = b""
    title: str = ""


def load_in_chromium(browser, page_path: Path) -> PageLoad:
    """Open a local HTML file, record console errors, page errors and any request that leaves
    the page (anything but the file itself and data: URLs), wait for every image and take a
    full-page screenshot."""
    result = PageLoad()
    page = browser.new_page(viewport={"width": 1400, "height": 900})
    url = page_path.resolve().as_uri()

    def route(r) -> None:
        req_url = r.request.url
        if req_url == url or req_url.startswith("data:"):
            r.continue_()
        else:
            result.outside_requests.append(req_url)
            r.abort()

    page.route("**/*", route)
    page.on("console", lambda m: m.type == "error" and result.console_errors.append(m.text))
    page.on("pageerror", lambda e: result.page_errors.append(str(e)))
    page.goto(url, wait_until="load")
    page.wait_for_function("Array.from(document.images).every(i => i.complete)")
    result.images = page.evaluate(
        """() => Array.from(document.images).map(i => {
            const r = i.getBoundingClientRect();
            return {alt: i.alt, complete: i.complete, naturalWidth: i.naturalWidth,
                    naturalHeight: i.naturalHeight, width: r.width, height: r.height};
        })"""
    )
    result.title = page.title()
    result.screenshot = page.screenshot(full_page=True)
    page.close()
    return result
