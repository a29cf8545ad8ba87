"""The migration of neurons as an animation: one neuron-distribution frame per chosen
generation, with the generation counter and the mean diameter, written as GIF (Pillow, always)
and MP4 (imageio's ffmpeg writer, where an ffmpeg encoder is available)."""

from __future__ import annotations

import warnings
from collections.abc import Iterator, Sequence
from contextlib import ExitStack
from pathlib import Path

import numpy as np

from senmp._atomic import atomic_path
from senmp._optional import missing_extra
from senmp.errors import SenmpError
from senmp.model.genome import diameters
from senmp.viz._mpl import new_figure, rgb_array
from senmp.viz.neurons import draw_neuron_distribution, legend_handles, plane_limits
from senmp.viz.output import output_dir

try:
    from PIL import Image
except ImportError:  # the viz extra brings Pillow
    raise missing_extra("PIL", "the animation") from None

FRAMINGS = ("follow", "fixed")


def mp4_encoder() -> str | None:
    """Path of the ffmpeg executable imageio would use, or None when there is none."""
    try:
        import imageio  # noqa: F401 - the writer itself
        import imageio_ffmpeg
    except ImportError:
        return None
    try:
        return str(imageio_ffmpeg.get_ffmpeg_exe())
    except RuntimeError:
        return None


def render_frames(
    ensembles: Sequence[np.ndarray],
    generations: Sequence[int],
    layer_kind: np.ndarray,
    *,
    framing: str = "follow",
    size_px: int = 560,
    title: str = "Neuron migration",
    show_sigma: bool = True,
) -> Iterator[np.ndarray]:
    """RGB frames ``(size_px, size_px, 3)`` uint8, one per ensemble.

    ``framing='follow'`` fits each frame to its own cloud (the clusters stay readable while the
    cloud grows; the axis ticks and the diameter show the growth); ``'fixed'`` uses one frame for
    the whole run, so the expansion of the cloud itself is seen.
    """
    if framing not in FRAMINGS:
        raise SenmpError(f"unknown framing '{framing}' (one of {', '.join(FRAMINGS)})")
    if len(ensembles) != len(generations) or not ensembles:
        raise SenmpError("an animation needs one generation number per ensemble, at least one")
    if size_px % 16 or size_px < 160:
        raise SenmpError(f"frame size must be a multiple of 16 and >= 160 px, got {size_px}")
    fixed = plane_limits(ensembles, sigma=show_sigma) if framing == "fixed" else None
    dpi = 80
    for pop, gen in zip(ensembles, generations, strict=True):
        pop = np.asarray(pop, dtype=np.float64)
        fig = new_figure(size_px / dpi, size_px / dpi, constrained=False)
        fig.set_dpi(dpi)
        ax = fig.add_axes((0.12, 0.16, 0.8, 0.72))
        st = draw_neuron_distribution(ax, pop, layer_kind, limits=fixed, show_sigma=show_sigma)
        d = float(diameters(pop).mean())
        ax.set_title(f"{title}\nGEN {gen}    mean diameter d = {d:.3g}", fontsize=10)
        fig.legend(handles=legend_handles(layer_kind, bool(np.any(st.feedback_radius > 0)),
                                          show_sigma),
                   loc="lower center", bbox_to_anchor=(0.5, 0.0), ncol=2, fontsize=7,
                   frameon=False)
        frame = rgb_array(fig)
        if frame.shape[:2] != (size_px, size_px):  # pragma: no cover - guards a Matplotlib change
            frame = np.asarray(Image.fromarray(frame).resize((size_px, size_px)))
        yield frame


class _GifWriter:
    """Collects frames for a looping GIF, each mapped onto the first frame's palette so that
    colours hold from frame to frame."""

    def __init__(self) -> None:
        self.images: list[Image.Image] = []

    def append(self, frame: np.ndarray) -> None:
        img = Image.fromarray(np.asarray(frame, dtype=np.uint8), "RGB")
        if not self.images:
            self.images.append(img.quantize(colors=128, method=Image.Quantize.MEDIANCUT))
        else:
            self.images.append(img.quantize(palette=self.images[0], dither=Image.Dither.NONE))

    def save(self, path: Path, fps: float) -> Path:
        if not self.images:
            raise SenmpError("an animation needs at least one frame")
        duration = int(round(1000 / fps))
        durations = [duration] * len(self.images)
        durations[-1] = max(duration, 1500)  # rest on the final ensemble before looping
        self.images[0].save(path, save_all=True, append_images=self.images[1:],
                            duration=durations, loop=0, optimize=False, disposal=1,
                            format="GIF")
        return path


def _mp4_writer(path: Path, fps: float):  # -> imageio writer
    import imageio.v2 as imageio

    return imageio.get_writer(path, format="FFMPEG", mode="I", fps=fps, codec="libx264",
                              pixelformat="yuv420p", macro_block_size=16,
                              ffmpeg_log_level="error")


def write_animation(
    ensembles: Sequence[np.ndarray],
    generations: Sequence[int],
    layer_kind: np.ndarray,
    out_stem: str | Path,
    *,
    fps: float = 8.0,
    framing: str = "follow",
    size_px: int = 560,
    mp4: bool = True,
    title: str = "Neuron migration",
    show_sigma: bool = True,
) -> dict[str, Path]:
    """Write ``out_stem.gif`` and, when asked and an encoder exists, ``out_stem.mp4``; frames are
    rendered once and streamed to both, each into a temporary file renamed into place when
    both are complete (old files survive a failed write). Returns the paths keyed by format."""
    if fps <= 0:
        raise SenmpError(f"frames per second must be positive, got {fps}")
    stem = Path(out_stem)
    output_dir(stem.parent)
    frames = render_frames(ensembles, generations, layer_kind, framing=framing,
                           size_px=size_px, title=title, show_sigma=show_sigma)
    gif = _GifWriter()
    gif_path, mp4_path = stem.with_suffix(".gif"), stem.with_suffix(".mp4")
    written_paths: dict[str, Path] = {}
    with ExitStack() as stack:  # each file renamed into place only once both are complete
        mp4_tmp = stack.enter_context(atomic_path(mp4_path)) if mp4 and mp4_encoder() else None
        gif_tmp = stack.enter_context(atomic_path(gif_path))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            video = _mp4_writer(mp4_tmp, fps) if mp4_tmp is not None else None
            try:
                for frame in frames:
                    gif.append(frame)
                    if video is not None:
                        video.append_data(frame)
            finally:
                if video is not None:
                    video.close()
        gif.save(gif_tmp, fps)
    written_paths["gif"] = gif_path
    if mp4_tmp is not None:
        written_paths["mp4"] = mp4_path
    return written_paths
