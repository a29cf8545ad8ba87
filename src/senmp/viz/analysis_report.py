"""``senmp report DIR`` for an analysis directory: its table and figures on one self-contained
page, in the style of the run report (``senmp.viz.report``).

What each analysis writes comes from the caller's registry of analyses (``analyses``: anything
with ``find(name)`` and ``names()``, whose entries have ``table`` and
``expected_tables(manifest)``; ``senmp.analysis.base.ANALYSES`` for the command), so this
module imports no analysis.
"""

from __future__ import annotations

import html
import json
from pathlib import Path
from typing import Any

from senmp.errors import RunError, SenmpError


def markdown_sections(text: str) -> list[tuple[str, list[list[str]], list[str]]]:
    """The sections of a ``table.md``: each a title (a ``**…**`` line), its table cells
    (header first, no separator row) and its notes (``- …`` lines). Notes after the last
    table (or before any title) belong to the section they follow."""
    sections: list[tuple[str, list[list[str]], list[str]]] = []
    title, cells, notes = "", [], []  # type: ignore[var-annotated]
    for line in text.splitlines():
        line = line.strip()
        if line.startswith("**") and line.endswith("**"):
            if cells or notes or title:
                sections.append((title, cells, notes))
            title, cells, notes = line.strip("*"), [], []
        elif line.startswith("|"):
            row = [c.strip() for c in line.strip("|").split("|")]
            if not all(set(c) <= {"-", " ", ":"} for c in row):
                cells.append(row)
        elif line.startswith("- "):
            notes.append(line[2:])
    if cells or notes or title:
        sections.append((title, cells, notes))
    return sections


def table_html(cells: list[list[str]]) -> str:
    if not cells:
        return "<p>No table.</p>"
    head = "".join(f"<th>{html.escape(c)}</th>" for c in cells[0])
    body = "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in row) + "</tr>"
                   for row in cells[1:])
    return f"<table><tr>{head}</tr>{body}</table>"


MANIFEST = "analysis.json"


def is_analysis(path: str | Path) -> bool:
    """Whether ``path`` is an analysis directory (it holds an ``analysis.json``)."""
    return (Path(path) / MANIFEST).is_file()

_LISTS = {"seeds": int, "systems": str, "rows": str}
_ENTRIES = {"cases": ("row", "system", "directory"), "figures": ("stem", "caption")}


def _kind(value: object) -> str:
    """What a JSON value is, for a message."""
    if isinstance(value, bool):
        return "true/false"
    return {dict: "an object", list: "a list", str: "text", int: "a whole number",
            float: "a number", type(None): "null"}.get(type(value), type(value).__name__)


def _whole(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def read_manifest(directory: Path, analyses: Any) -> dict:
    """``DIR/analysis.json`` checked as ``senmp analysis`` writes it: a one-line
    :class:`RunError` naming the file and the first field that is wrong, and every path in it
    (``cases[].directory``, ``figures[].stem``) inside ``DIR``."""
    from senmp._paths import inside

    path = directory / "analysis.json"
    try:
        text = path.read_bytes().decode("utf-8")
        manifest = json.loads(text)
    except UnicodeDecodeError as exc:
        raise RunError(f"{path}: not UTF-8 text (byte {exc.start})") from None
    except json.JSONDecodeError as exc:
        raise RunError(f"{path}: not JSON (line {exc.lineno} column {exc.colno}: "
                       f"{exc.msg})") from None
    except RecursionError:
        raise RunError(f"{path}: not an analysis manifest (nested too deeply)") from None
    except OSError as exc:
        raise RunError(f"{path}: cannot read ({exc.strerror or exc})") from None

    def bad(field: str, expected: str, value: object) -> RunError:
        return RunError(f"{path}: '{field}' must be {expected}, found {_kind(value)}")

    if not isinstance(manifest, dict):
        raise RunError(f"{path}: not an analysis manifest (a JSON object), found "
                       f"{_kind(manifest)}")
    name = manifest.get("analysis")
    analysis = analyses.find(name) if isinstance(name, str) and name else None
    if analysis is None:
        shown = repr(name[:40]) if isinstance(name, str) else _kind(name)
        raise RunError(f"{path}: 'analysis' is {shown}, not one of "
                       f"{', '.join(analyses.names())}")
    if manifest.get("table") != analysis.table:
        raise RunError(f"{path}: 'table' is {json.dumps(manifest.get('table'))[:40]}, but "
                       f"the {name} analysis writes {analysis.table}")
    for key in ("epochs", *analysis.manifest_numbers):
        if not _whole(manifest.get(key)) or manifest[key] < 1:
            raise bad(key, "a whole number >= 1", manifest.get(key))
    lists = {**_LISTS, **dict(analysis.manifest_lists)}
    for key, item in lists.items():
        value = manifest.get(key)
        ok = _whole if item is int else (lambda v: isinstance(v, str))
        if not isinstance(value, list) or not all(ok(v) for v in value):
            raise bad(key, f"a list of {'whole numbers' if item is int else 'texts'}", value)
    if not isinstance(manifest.get("finished"), bool):
        raise bad("finished", "true or false", manifest.get("finished"))
    for key, fields in _ENTRIES.items():
        entries = manifest.get(key)
        if not isinstance(entries, list):
            raise bad(key, "a list", entries)
        for i, entry in enumerate(entries):
            if not isinstance(entry, dict):
                raise bad(f"{key}[{i}]", "an object", entry)
            for f in fields:
                if not isinstance(entry.get(f), str):
                    raise bad(f"{key}[{i}].{f}", "text", entry.get(f))
        for i, entry in enumerate(entries):
            if key == "cases":
                inside(directory, entry["directory"], f"{path}: cases[{i}].directory")
            else:
                inside(directory, entry["stem"] + ".png", f"{path}: figures[{i}].stem")
    return manifest


def read_table(directory: Path, manifest: dict, analyses: Any
               ) -> list[tuple[str, list[list[str]], list[str]]]:
    """The sections of ``DIR/table.md``, checked to be whole (every row complete, the file's
    last line ended, as many rows as the manifest has values) and the table the manifest
    names; else a one-line :class:`RunError` naming the file (and line)."""
    path = directory / "table.md"
    if not path.is_file():
        raise RunError(f"{directory}: no table.md yet (the analysis has not finished once); "
                       f"run it again to write the table")
    try:
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        raise RunError(f"{path}: not UTF-8 text (byte {exc.start})") from None
    except OSError as exc:
        raise RunError(f"{path}: cannot read ({exc.strerror or exc})") from None
    lines = text.split("\n")
    if not text.strip():
        raise RunError(f"{path}: empty")
    if lines[-1]:
        raise RunError(f"{path}:{len(lines)}: cut short (the last line has no line end)")
    width = 0
    for number, line in enumerate(lines, 1):
        line = line.strip()
        if not line.startswith("|"):
            width = 0
            continue
        cells = len(line.strip("|").split("|"))
        if not line.endswith("|") or len(line) < 2:
            raise RunError(f"{path}:{number}: cut short (a table row without its closing '|')")
        if width and cells != width:
            raise RunError(f"{path}:{number}: {cells} cells, where the table's header has "
                           f"{width}")
        width = width or cells
    sections = markdown_sections(text)
    _check_kind(path, manifest, sections, analyses)
    return sections


def _check_kind(path: Path, manifest: dict,
                sections: list[tuple[str, list[list[str]], list[str]]], analyses: Any) -> None:
    """The table is the one the manifest names, with a row for each of its values once the
    analysis has finished (a rerun with more values rewrites the table when it ends)."""
    name, table = manifest["analysis"], manifest["table"]
    analysis = analyses.get(name)
    titles = [title for title, _, _ in sections]
    wanted = analysis.expected_tables(manifest)
    found = [t for t in titles if any(t.startswith(f"{w}:") or t.startswith(f"{w} (")
                                      for w in wanted)]
    first = titles[0][:60] if titles and titles[0] else "no title"
    if not found:
        raise RunError(f"{path}: holds '{first}', not the {table} that analysis.json names "
                       f"(the table of another analysis?)")
    for title, cells, _ in sections:
        if title not in found or not manifest["finished"]:
            continue
        complete, want, have, what = analysis.complete(manifest, cells[1:])  # below the header
        if not complete:
            raise RunError(f"{path}: '{title[:40]}' has {have} row{'s' * (have != 1)}, "
                           f"analysis.json lists {want} {what} (cut short or of another run?)")
    missing = [w for w in wanted if not any(t.startswith(f"{w}:") or t.startswith(f"{w} (")
                                            for t in found)]
    if missing:
        raise RunError(f"{path}: no {missing[0]} (cut short?)")
    for closing in analysis.closing_sections:
        if closing not in titles:
            raise RunError(f"{path}: cut short (no '{closing}' section after the tables)")


def _images(directory: Path, manifest: dict) -> list:
    """The figures the manifest lists, each a PNG inside ``directory`` that decodes."""
    from senmp.viz.report import ReportImage

    images = []
    for i, fig in enumerate(manifest["figures"]):
        png = directory / f"{fig['stem']}.png"
        if not png.is_file():
            raise RunError(f"{png}: listed in {directory / 'analysis.json'} (figures[{i}]) "
                           f"but missing; run the analysis again to draw it")
        try:
            image = ReportImage(fig["caption"], png.read_bytes(), alt=fig["stem"])
        except OSError as exc:
            raise RunError(f"{png}: cannot read ({exc.strerror or exc})") from None
        try:
            image.size()
        except SenmpError:
            raise RunError(f"{png}: not a PNG image that can be decoded") from None
        images.append(image)
    return images


def render_analysis(directory: Path, analyses: Any) -> str:
    """The page of analysis ``directory`` as one string (every image embedded); a damaged
    directory is a one-line :class:`RunError` naming the file."""
    from senmp.viz.report import CSP, STYLE, _figures

    manifest = read_manifest(directory, analyses)
    sections = read_table(directory, manifest, analyses)
    images = _images(directory, manifest)
    name = f"senmp analysis {manifest['analysis']}"
    runs = "".join(f"<li><code>{html.escape(c['directory'])}</code> ({html.escape(c['system'])}"
                   f" {html.escape(c['row'])})</li>" for c in manifest["cases"])
    parts = [
        "<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
        f'<meta http-equiv="Content-Security-Policy" content="{CSP}">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        f"<title>{html.escape(name)}</title><style>{STYLE}</style></head><body>",
        f"<header><h1>{html.escape(name)}</h1><p>"
        f"{html.escape(analyses.get(manifest['analysis']).subtitle(manifest))}"
        "</p></header><main>",
    ]
    for title, cells, notes in sections or [("", [], [])]:
        parts += [f"<section><h2>{html.escape(title or manifest['table'])}</h2>",
                  *([table_html(cells)] if cells or len(sections) < 2 else []),
                  *(f'<p class="note">{html.escape(n)}</p>' for n in notes), "</section>"]
    if images:
        parts += ["<section><h2>Figures</h2>", *_figures(images), "</section>"]
    parts += [f"<section><h2>Runs</h2><p>Each a run directory under "
              f"<code>{html.escape(str(directory))}</code> (<code>senmp plot</code>, "
              f"<code>senmp report</code> work on any of them):</p><ul>{runs}</ul></section>",
              "</main></body></html>"]
    return "\n".join(parts)


def build_analysis_report(directory: str | Path, out: str | Path | None = None, *,
                          analyses: Any) -> Path:
    """Write the page to ``out`` (default ``DIR/report.html``) and return its path."""
    from senmp.viz.report import write_html

    d = Path(directory)
    return write_html(Path(out) if out else d / "report.html", render_analysis(d, analyses))
