"""Figures for a notebook: each returns what Jupyter shows inline.

``senmp.viz.fitness(run)``, ``senmp.viz.diameter(run)`` and
``senmp.viz.distribution(run, generation)`` return Matplotlib figures; ``senmp.viz.animate(run)``
an :class:`Animation` that a notebook shows as an HTML5 video (an animated GIF where no MP4
encoder is installed). ``run`` is a run directory's path, a :class:`~senmp.run.records.RunRecord`
or a :class:`~senmp.run.Run` (its directory is read), and each is drawn as ``senmp plot`` and
``senmp animate`` draw it.
"""

from __future__ import annotations

import base64
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from senmp.errors import SenmpError
from senmp.run.records import RunRecord, load_run


def record_of(run: Any) -> RunRecord:
    """The record of a path, a record or a :class:`~senmp.run.Run` with a directory."""
    if isinstance(run, RunRecord):
        return run
    directory = getattr(run, "directory", None)
    if directory is not None:
        return load_run(directory.path)
    if hasattr(run, "config") and directory is None:
        raise SenmpError("this run has no directory to draw from: give Run(..., out=DIR)")
    return load_run(run)


def fitness(run: Any) -> Any:
    """Mean and best fitness per generation (Figs. 15, 21, 26, 35)."""
    from senmp.viz.runs import fitness_of_runs

    return fitness_of_runs([record_of(run)])


def diameter(run: Any) -> Any:
    """The mean network diameter per generation with its min–max band (Fig. 14)."""
    from senmp.viz.runs import diameter_of_runs

    return diameter_of_runs([record_of(run)])


def distribution(run: Any, generation: int | Sequence[int] | None = None) -> Any:
    """The neurons of one or several generations (default: the thesis's choice of those the
    run reached; Figs. 16, 22, 27, 36)."""
    from senmp.viz.runs import distribution_of_runs

    gens = [generation] if isinstance(generation, int) else generation
    return distribution_of_runs([record_of(run)], gens)


class Animation:
    """A run's neuron migration, shown inline by Jupyter (``_repr_html_``); ``save(path)``
    writes it (``.mp4`` or ``.gif``)."""

    def __init__(self, data: bytes, mime: str) -> None:
        self.data, self.mime = data, mime

    def _repr_html_(self) -> str:
        encoded = base64.b64encode(self.data).decode()
        if self.mime == "video/mp4":
            return (f'<video controls autoplay loop muted playsinline>'
                    f'<source src="data:video/mp4;base64,{encoded}" type="video/mp4"></video>')
        return f'<img alt="neuron migration" src="data:image/gif;base64,{encoded}">'

    def save(self, path: str | Path) -> Path:
        p = Path(path)
        want = ".mp4" if self.mime == "video/mp4" else ".gif"
        if p.suffix != want:
            raise SenmpError(f"{p}: this animation is {want[1:].upper()}; save it as {want}")
        p.write_bytes(self.data)
        return p


def animate(run: Any, frames: int = 48, fps: float = 8.0, framing: str = "follow",
            size: int = 400) -> Animation:
    """The neuron migration of a run over ``frames`` generations, as ``senmp animate``."""
    from senmp.viz.animation import mp4_encoder
    from senmp.viz.runs import animate_run

    record = record_of(run)
    with tempfile.TemporaryDirectory() as tmp:
        stem = Path(tmp) / "migration"
        written = animate_run(record.path, out_stem=stem, frames=frames, fps=fps,
                              framing=framing, size_px=size, mp4=mp4_encoder() is not None)
        if "mp4" in written:
            return Animation(stem.with_suffix(".mp4").read_bytes(), "video/mp4")
        return Animation(stem.with_suffix(".gif").read_bytes(), "image/gif")
