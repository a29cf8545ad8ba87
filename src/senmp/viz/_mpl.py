"""Matplotlib access for the figures: object-oriented ``Figure`` only, never pyplot, so that
plotting neither needs nor changes a global backend."""

from __future__ import annotations

import io
from collections.abc import Iterable
from pathlib import Path

from senmp._optional import missing_extra

try:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
except ImportError:  # exercised by faking the extra away (tests/viz/test_viz_optional.py)
    raise missing_extra("matplotlib", "plotting") from None

__all__ = ["Figure", "new_figure", "png_bytes", "rgb_array", "save_figure"]

DPI = 120


def new_figure(width: float, height: float, *, constrained: bool = True) -> Figure:
    """A figure of ``width`` × ``height`` inches with an Agg canvas attached; constrained
    layout unless the caller places its axes itself (animation frames, for speed)."""
    fig = Figure(figsize=(width, height), dpi=DPI, layout="constrained" if constrained else None)
    FigureCanvasAgg(fig)
    return fig


def save_figure(
    fig: Figure, out_dir: str | Path, stem: str, formats: Iterable[str] = ("png", "svg")
) -> list[Path]:
    """Write ``fig`` as ``out_dir/stem.<format>`` for each format, each file whole or not at
    all (an old one survives a failed write); returns the paths."""
    from senmp._atomic import atomic_path
    from senmp.viz.output import output_dir, output_file

    out = output_dir(out_dir)
    paths = []
    for fmt in formats:
        path = output_file(out / f"{stem}.{fmt}")
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format=fmt, dpi=DPI)
        paths.append(path)
    return paths


def png_bytes(fig: Figure, dpi: int = DPI) -> bytes:
    """The figure as PNG bytes."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()


def rgb_array(fig: Figure):  # -> np.ndarray (h, w, 3) uint8
    """Render the figure and return its pixels as an RGB array."""
    import numpy as np

    canvas = fig.canvas
    if not isinstance(canvas, FigureCanvasAgg):
        canvas = FigureCanvasAgg(fig)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[:, :, :3].copy()
