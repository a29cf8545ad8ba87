"""One self-contained HTML report of one or several runs: configuration, summary, fitness and
diameter curves, migration snapshots and the animation, every image embedded as base64 so the
page needs no network and no other file."""

from __future__ import annotations

import base64
import html
import io
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from senmp._optional import missing_extra
from senmp.errors import SenmpError

try:
    from PIL import Image
except ImportError:  # the viz extra brings Pillow
    raise missing_extra("PIL", "the HTML report") from None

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
.grid { display: grid; grid-template-columns: repeat(auto-fit, minmax(520px, 1fr));
        gap: 0 1.2rem; }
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
        self.mime  # noqa: B018 - raises for anything but PNG or GIF
        try:
            with Image.open(io.BytesIO(self.data)) as img:
                return img.size
        except (OSError, SyntaxError) as exc:
            raise SenmpError(f"report image '{self.caption}' cannot be decoded: {exc}") from exc


@dataclass
class RunSection:
    """What the report shows of one run."""

    name: str
    source: str
    config_xml: str
    summary: Mapping[str, object]
    images: list[ReportImage] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    last_generation: Mapping[str, object] = field(default_factory=dict)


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
    """Rows as an HTML table; a seed plain (no thousands separators), to be pasted back."""
    cells = "".join(
        f"<tr><th>{html.escape(str(k))}</th>"
        f"<td>{html.escape(str(v) if k == 'seed' and isinstance(v, int) else _fmt(v))}</td></tr>"
        for k, v in rows.items()
    )
    return f"<table>{cells}</table>"


def _figure(img: ReportImage) -> str:
    mime = img.mime
    width, height = img.size()
    b64 = base64.b64encode(img.data).decode("ascii")
    alt = html.escape(img.alt or img.caption, quote=True)
    return (
        f'<figure><img src="data:{mime};base64,{b64}" width="{width}" height="{height}" '
        f'alt="{alt}"><figcaption>{html.escape(img.caption)}</figcaption></figure>'
    )


WIDE_PX = 1000


def _figures(images: Sequence[ReportImage]) -> list[str]:
    """Wide figures on their own line, narrower ones (curves, the animation) side by side."""
    parts: list[str] = []
    narrow: list[str] = []
    for img in images:
        if img.size()[0] >= WIDE_PX:
            if narrow:
                parts.append('<div class="grid">' + "".join(narrow) + "</div>")
                narrow = []
            parts.append(_figure(img))
        else:
            narrow.append(_figure(img))
    if narrow:
        parts.append('<div class="grid">' + "".join(narrow) + "</div>")
    return parts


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
        parts.extend(_figures(comparison))
        parts.append("</section>")
    for i, run in enumerate(runs):
        parts.append(f'<section id="{_anchor(i)}"><h2>{html.escape(run.name)}</h2>')
        parts.append(f"<p>Run directory: <code>{html.escape(run.source)}</code></p>")
        parts.extend(f'<p class="note">{html.escape(note)}</p>' for note in run.notes)
        parts.append("<h3>Summary</h3>")
        parts.append(_table(run.summary) if run.summary else "<p>No summary yet.</p>")
        if run.last_generation:
            parts.append("<h3>Last recorded generation</h3>")
            parts.append(_table(run.last_generation))
        parts.extend(_figures(run.images))
        parts.append("<details><summary>Configuration as run</summary>")
        parts.append(f"<pre>{html.escape(run.config_xml)}</pre></details></section>")
    parts.append("</main></body></html>")
    return "\n".join(p for p in parts if p)


def write_html(path: str | Path, text: str) -> Path:
    """Write the page as UTF-8, creating the parent directory; an old page survives a failed
    write."""
    from senmp._atomic import atomic_write_text
    from senmp.viz.output import output_file

    out = output_file(path)
    atomic_write_text(out, text)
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


def _last_row(columns: Mapping[str, object]) -> dict[str, object]:
    row: dict[str, object] = {}
    for key, values in columns.items():
        if len(values):  # type: ignore[arg-type]
            v = float(values[-1])  # type: ignore[index]
            row[key.replace("_", " ")] = int(v) if v.is_integer() and abs(v) < 1e15 else v
    return row


def build_report(
    run_dirs: Sequence[str | Path],
    *,
    out: str | Path | None = None,
    generations: Sequence[int] | None = None,
    frames: int = 48,
    animation: bool = True,
    animation_px: int = 400,
    notes: list[str] | None = None,
) -> Path:
    """Write the report of the runs to ``out`` (default ``RUN_DIR/report.html`` for one run,
    ``./report.html`` for several) and return its path."""
    import tempfile

    from senmp.viz._mpl import png_bytes
    from senmp.viz.output import output_file
    from senmp.viz.runs import (
        animate_run,
        diameter_of_runs,
        distribution_of_runs,
        draw_figures,
        fitness_of_runs,
        load_runs,
        mse_of_runs,
        run_notes,
        system_tag,
    )

    runs = load_runs(run_dirs)
    target = output_file(Path(out) if out else (
        runs[0].path / "report.html" if len(runs) == 1 else Path("report.html")))
    sections = []
    for record in runs:
        images = [ReportImage(kind.caption, png_bytes(fig), alt=stem)
                  for kind, stem, fig in draw_figures([record], generations)]
        section_notes = []
        if not record.summary:
            section_notes.append("The run has not finished (no summary.json): figures show "
                                 "the generations recorded so far.")
        if animation:
            with tempfile.TemporaryDirectory() as tmp:
                written = animate_run(record.path, out_stem=Path(tmp) / "migration",
                                      frames=frames, size_px=animation_px, mp4=False)
                images.append(ReportImage(
                    f"Neuron migration over {len(record.fitness)} generations "
                    f"({min(frames, len(record.fitness))} frames)",
                    written["gif"].read_bytes(), alt="migration animation"))
        section_notes += [f"Left out: {note}" for note in record.notes]
        config_path = record.path / "config.xml"
        sections.append(RunSection(
            name=record.path.name, source=str(record.path),
            config_xml=config_path.read_text(encoding="utf-8"),
            summary=summary_rows(record.summary), images=images, notes=section_notes,
            last_generation=_last_row(record.generations),
        ))
    comparison: list[ReportImage] = []
    if len(runs) > 1 and len({system_tag(r) for r in runs}) == 1:
        for caption, draw in (("Mean fitness of every run and their average", fitness_of_runs),
                              ("Mean squared error of every run", mse_of_runs),
                              ("Mean diameter of every run", diameter_of_runs)):
            fig = draw(runs)
            if fig is not None:
                comparison.append(ReportImage(caption, png_bytes(fig)))
        try:
            fig = distribution_of_runs(runs, generations)
        except SenmpError:
            fig = None  # different networks or generations: each run's section has its own
        if fig is not None:
            comparison.append(ReportImage("Neuron distributions of every run", png_bytes(fig)))
    if notes is not None:
        notes += run_notes(runs)
    names = ", ".join(sorted({system_tag(r) for r in runs}))
    title = "SENMP report" + (f": {runs[0].path.name}" if len(runs) == 1 else
                              f": {len(runs)} runs")
    return write_html(target, render_html(title, sections, comparison=comparison,
                                          subtitle=f"system {names}"))
