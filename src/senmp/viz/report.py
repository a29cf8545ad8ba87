"""One self-contained HTML report of one or several runs: configuration, summary, fitness and
diameter curves, migration snapshots and the animation, every image embedded as base64 so the
page needs no network and no other file."""

from __future__ import annotations

import base64
import html
import io
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from PIL import Image

from senmp.errors import SenmpError

CSP = "default-src 'none'; img-src data:; style-src 'unsafe-inline'"

STYLE = """
body { font-family: system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; margin: 0;
       color: #1b1b1b; background: #fafafa; line-height: 1.45; }
header { background: #1f4e9c; color: #fff; padding: 1.2rem 2rem; }
header h1 { margin: 0; font-size: 1.5rem; }
header p { margin: .3rem 0 0; opacity: .9; }
main { max-width: 1500px; margin: 0 auto; padding: 1rem 2rem 3rem; }
section { background: #fff; border: 1px solid #ddd; border-radius: 6px; padding: 1rem 1.4rem;
          margin: 1.2rem 0; }
h2 { margin-top: .2rem; font-size: 1.25rem; }
h3 { font-size: 1.05rem; margin-bottom: .4rem; }
table { border-collapse: collapse; font-size: .92rem; }
td, th { border: 1px solid #ddd; padding: .25rem .6rem; text-align: left; vertical-align: top; }
th { background: #f1f3f6; font-weight: 600; }
figure { margin: 1rem 0; }
figure img { max-width: 100%; height: auto; border: 1px solid #eee; background: #fff; }
figcaption { font-size: .9rem; color: #444; margin-top: .3rem; }
pre { background: #f6f8fa; padding: .8rem; overflow-x: auto; font-size: .82rem; }
nav a { margin-right: 1rem; }
.note { color: #6a4a00; background: #fff8e1; padding: .4rem .7rem; border-radius: 4px; }
"""


@dataclass(frozen=True)
class ReportImage:
    """One embedded picture: PNG or GIF bytes with its caption."""

    caption: str
    data: bytes
    alt: str = ""

    @property
    def mime(self) -> str:
        if self.data[:8] == b"\x89PNG\r\n\x1a\n":
            return "image/png"
        if self.data[:6] in (b"GIF87a", b"GIF89a"):
            return "image/gif"
        raise SenmpError(f"report image '{self.caption}' is neither PNG nor GIF")

    def size(self) -> tuple[int, int]:
        with Image.open(io.BytesIO(self.data)) as img:
            return img.size


@dataclass
class RunSection:
    """What the report shows of one run."""

    name: str
    source: str
    config_xml: str
    summary: Mapping[str, object]
    images: list[ReportImage] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


def _fmt(value: object) -> str:
    if isinstance(value, bool) or value is None:
        return "—" if value is None else ("yes" if value else "no")
    if isinstance(value, float):
        if math.isnan(value):
            return "—"
        return f"{value:.6g}"
    if isinstance(value, int):
        return f"{value:,}"
    if isinstance(value, Mapping):
        return ", ".join(f"{k}: {_fmt(v)}" for k, v in value.items()) or "—"
    if isinstance(value, list | tuple):
        return ", ".join(_fmt(v) for v in value) or "—"
    return str(value)


def _table(rows: Mapping[str, object]) -> str:
    cells = "".join(
        f"<tr><th>{html.escape(str(k))}</th><td>{html.escape(_fmt(v))}</td></tr>"
        for k, v in rows.items()
    )
    return f"<table>{cells}</table>"


def _figure(img: ReportImage) -> str:
    width, height = img.size()
    b64 = base64.b64encode(img.data).decode("ascii")
    alt = html.escape(img.alt or img.caption, quote=True)
    return (
        f'<figure><img src="data:{img.mime};base64,{b64}" width="{width}" height="{height}" '
        f'alt="{alt}"><figcaption>{html.escape(img.caption)}</figcaption></figure>'
    )


def _anchor(i: int) -> str:
    return f"run-{i + 1}"


def render_html(
    title: str,
    runs: Sequence[RunSection],
    *,
    comparison: Sequence[ReportImage] = (),
    subtitle: str = "",
) -> str:
    """The whole page as one string; nothing in it refers to anything outside the page."""
    if not runs:
        raise SenmpError("a report needs at least one run")
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        f'<meta http-equiv="Content-Security-Policy" content="{CSP}">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        f"<title>{html.escape(title)}</title><style>{STYLE}</style></head><body>",
        f"<header><h1>{html.escape(title)}</h1>",
        f"<p>{html.escape(subtitle)}</p>" if subtitle else "",
        "</header><main>",
    ]
    if len(runs) > 1:
        links = "".join(
            f'<a href="#{_anchor(i)}">{html.escape(r.name)}</a>' for i, r in enumerate(runs)
        )
        parts.append(f"<nav>{links}</nav>")
    if comparison:
        parts.append(f"<section><h2>All {len(runs)} runs</h2>")
        parts.extend(_figure(img) for img in comparison)
        parts.append("</section>")
    for i, run in enumerate(runs):
        parts.append(f'<section id="{_anchor(i)}"><h2>{html.escape(run.name)}</h2>')
        parts.append(f"<p>Run directory: <code>{html.escape(run.source)}</code></p>")
        parts.extend(f'<p class="note">{html.escape(note)}</p>' for note in run.notes)
        parts.append("<h3>Summary</h3>")
        parts.append(_table(run.summary))
        parts.extend(_figure(img) for img in run.images)
        parts.append("<details><summary>Configuration as run</summary>")
        parts.append(f"<pre>{html.escape(run.config_xml)}</pre></details></section>")
    parts.append("</main></body></html>")
    return "\n".join(p for p in parts if p)


def write_html(path: str | Path, text: str) -> Path:
    """Write the page as UTF-8, creating the parent directory."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text, encoding="utf-8")
    return out


def summary_rows(summary: Mapping[str, object]) -> dict[str, object]:
    """The summary in a readable order, known fields first, anything else after."""
    order = (
        "seed", "generations", "evaluations", "solved", "solved_generation",
        "solved_evaluations", "best_fitness", "wall_seconds", "milestones",
        "final_population_sha256",
    )
    rows = {k: summary[k] for k in order if k in summary}
    rows.update({k: v for k, v in summary.items() if k not in rows})
    return rows


def pretty_json(value: object) -> str:
    return json.dumps(value, indent=2, sort_keys=True)
