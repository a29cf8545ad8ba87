"""``senmp plot``, ``senmp animate`` and ``senmp report``.

Registered by ``senmp.cli`` through ``register(subparsers)``. Nothing here imports Matplotlib
until a command runs, so the command line starts without the plotting extra and says how to
install it when a plotting command is used.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Iterator
from contextlib import contextmanager

from senmp._optional import require
from senmp.arguments import between, positive, positive_float
from senmp.config.schema import comma_items, quoted
from senmp.errors import RunError, SenmpError
from senmp.viz.generations import parse_generations


def _generations(text: str) -> list[int]:
    try:
        return parse_generations(text)
    except SenmpError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _frame_size(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text[:20]}' is not an integer") from None
    if value % 16 or not 160 <= value <= 4096:
        raise argparse.ArgumentTypeError(f"{value} px: must be a multiple of 16 from 160 "
                                         f"to 4096")
    return value


def _formats(text: str) -> list[str]:
    try:
        formats = [f.lower() for f in comma_items(text)]
    except SenmpError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    if any(f not in ("png", "svg", "pdf") for f in formats):
        raise argparse.ArgumentTypeError(f"formats are png, svg, pdf, got {quoted(text)}")
    return formats


@contextmanager
def _one_line() -> Iterator[None]:
    """An input or output file that fails (permission, disk full, a path that vanished) is
    bad input of the command: one line naming the file, exit code 2."""
    try:
        yield
    except OSError as exc:
        where = exc.filename or "output"
        raise RunError(f"{where}: {exc.strerror or exc}") from None


def _print_notes(notes: list[str]) -> None:
    for note in dict.fromkeys(notes):
        print(f"senmp: note: {note}", file=sys.stderr)


def needs_viz(what: str) -> None:
    """The viz extra (Matplotlib, Pillow) checked before a command reads anything: without it,
    one line naming the extra, exit 2."""
    for module in ("matplotlib", "PIL"):
        require(module, what)


def cmd_plot(args: argparse.Namespace) -> int:
    needs_viz("plotting")
    from senmp.viz.runs import plot_runs

    notes: list[str] = []
    with _one_line():
        written = plot_runs(args.run_dirs, generations=args.generations, out_dir=args.out,
                            formats=args.format, notes=notes)
    for path in written:
        print(path)
    _print_notes(notes)
    return 0


def cmd_animate(args: argparse.Namespace) -> int:
    needs_viz("the animation")
    from senmp.viz.animation import mp4_encoder
    from senmp.viz.runs import animate_run

    notes: list[str] = []
    with _one_line():
        written = animate_run(args.run_dir, out_stem=args.out, frames=args.frames,
                              fps=args.fps, framing=args.framing, size_px=args.size,
                              mp4=not args.no_mp4, notes=notes)
    for path in written.values():
        print(path)
    _print_notes(notes)
    if not args.no_mp4 and "mp4" not in written and mp4_encoder() is None:
        print("senmp: no ffmpeg encoder found, wrote the GIF only "
              "(pip install imageio-ffmpeg, or put ffmpeg on PATH)")
    return 0


def cmd_serve(args: argparse.Namespace) -> int:
    from senmp.viz.serve import serve

    serve(args.path, args.host, args.port)
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    """``senmp report`` of run directories (an analysis directory's is the command layer's,
    ``senmp.commands.analysis``, which knows the registered analyses)."""
    needs_viz("the HTML report")
    from senmp.viz.report import build_report

    notes: list[str] = []
    with _one_line():
        page = build_report(args.run_dirs, out=args.out, generations=args.generations,
                            frames=args.frames, animation=not args.no_animation, notes=notes)
    print(page)
    _print_notes(notes)
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("plot", help="draw the figures of one or several runs (PNG and SVG)")
    p.add_argument("run_dirs", nargs="+", metavar="RUN_DIR")
    p.add_argument("--generations", type=_generations, metavar="LIST",
                   help="generations of the neuron-distribution figure, e.g. 100,300,600,1000 "
                        "(default: the thesis's choice that the run reached)")
    p.add_argument("--out", metavar="DIR",
                   help="output directory (default: RUN_DIR/figures; ./figures for several runs)")
    p.add_argument("--format", type=_formats, default=["png", "svg"], metavar="LIST",
                   help="file formats (default: png,svg)")
    p.set_defaults(func=cmd_plot)

    p = sub.add_parser("animate", help="the neuron migration of a run as GIF (and MP4)")
    p.add_argument("run_dir", metavar="RUN_DIR")
    p.add_argument("--out", metavar="STEM",
                   help="output path without suffix (default: RUN_DIR/figures/migration)")
    p.add_argument("--frames", type=positive, default=120,
                   help="generations shown, evenly spread (default: 120)")
    p.add_argument("--fps", type=positive_float, default=10.0, help="frames per second")
    p.add_argument("--framing", choices=("follow", "fixed"), default="follow",
                   help="follow: each frame fitted to its cloud; fixed: one frame for the run")
    p.add_argument("--size", type=_frame_size, default=560,
                   help="frame size in pixels, a multiple of 16, at least 160")
    p.add_argument("--no-mp4", action="store_true", help="write the GIF only")
    p.set_defaults(func=cmd_animate)

    p = sub.add_parser("report", help="one self-contained HTML page of one or several runs, "
                                      "or of an analysis directory (senmp analysis)")
    p.add_argument("run_dirs", nargs="+", metavar="RUN_DIR")
    p.add_argument("--out", metavar="FILE",
                   help="HTML file (default: RUN_DIR/report.html; ./report.html for several)")
    p.add_argument("--generations", type=_generations, metavar="LIST",
                   help="generations of the neuron-distribution snapshots")
    p.add_argument("--frames", type=positive, default=48,
                   help="frames of the embedded animation (default: 48)")
    p.add_argument("--no-animation", action="store_true", help="leave the animation out")
    p.set_defaults(func=cmd_report)

    p = sub.add_parser("serve", help="a live web page of runs, sweeps or analyses as they run")
    p.add_argument("path", metavar="PATH",
                   help="a run directory, sweep, analysis, or a folder holding any of them")
    p.add_argument("--host", default="127.0.0.1",
                   help="address to bind (default 127.0.0.1; another is reachable from other "
                        "machines and the page has no authentication)")
    p.add_argument("--port", type=between(0, 65535), default=8765,
                   help="port (default 8765; 0: any free one)")
    p.set_defaults(func=cmd_serve)
