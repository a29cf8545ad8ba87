"""The migration animation: one frame per chosen generation, GIF always, MP4 with an encoder."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from senmp.errors import SenmpError
from senmp.model.genome import PHASE, SIGMA, X, Y
from senmp.viz.animation import mp4_encoder, render_frames, write_animation
from senmp.viz.generations import frame_generations
from senmp.viz.neurons import plane_limits

KINDS = np.array([0, 0, 1, 1, 2])


def growing_ensembles(count: int) -> list[np.ndarray]:
    rng = np.random.default_rng(11)
    centres = rng.normal(size=(5, 2))
    out = []
    for i in range(count):
        scale = 0.02 * 1.6**i
        pop = np.zeros((8, 5, 6))
        pop[:, :, [X, Y]] = scale * (centres + 0.2 * rng.normal(size=(8, 5, 2)))
        pop[:, :, PHASE] = rng.uniform(-np.pi, np.pi, (8, 5))
        pop[:, :, SIGMA] = 2 * (0.1 * scale) ** 2
        out.append(pop)
    return out


def test_frame_generations_spread_and_keep_first_and_last() -> None:
    assert frame_generations(1000, 5) == [1, 251, 500, 750, 1000]
    assert frame_generations(3, 10) == [1, 2, 3]
    assert frame_generations(7, 1) == [7]
    with pytest.raises(SenmpError):
        frame_generations(0, 5)


def test_frames_differ_and_have_the_requested_size() -> None:
    frames = list(render_frames(growing_ensembles(3), [1, 2, 3], KINDS, size_px=320))
    assert all(f.shape == (320, 320, 3) and f.dtype == np.uint8 for f in frames)
    assert not np.array_equal(frames[0], frames[1])


def test_fixed_framing_covers_the_whole_run() -> None:
    pops = growing_ensembles(4)
    (x0, x1), _ = plane_limits(pops)
    (fx0, fx1), _ = plane_limits(pops[-1:])
    (sx0, sx1), _ = plane_limits(pops[:1])
    assert x1 - x0 >= fx1 - fx0 > 3 * (sx1 - sx0)


def test_gif_has_one_frame_per_generation(tmp_path) -> None:
    written = write_animation(growing_ensembles(4), [1, 5, 9, 13], KINDS, tmp_path / "m",
                              size_px=320, mp4=False, framing="fixed")
    assert set(written) == {"gif"}
    with Image.open(written["gif"]) as gif:
        assert gif.format == "GIF" and gif.size == (320, 320)
        assert gif.n_frames == 4
        assert gif.info.get("loop") == 0
        firsts = []
        for i in range(gif.n_frames):
            gif.seek(i)
            firsts.append(np.asarray(gif.convert("RGB")))
    assert not np.array_equal(firsts[0], firsts[-1])


@pytest.mark.skipif(mp4_encoder() is None, reason="no ffmpeg encoder available for MP4")
def test_mp4_when_an_encoder_exists(tmp_path) -> None:
    import imageio.v2 as imageio

    written = write_animation(growing_ensembles(5), [1, 2, 3, 4, 5], KINDS, tmp_path / "m",
                              size_px=320, fps=5)
    assert set(written) == {"gif", "mp4"}
    reader = imageio.get_reader(written["mp4"], format="FFMPEG")
    try:
        frames = [f for f in reader]
    finally:
        reader.close()
    assert len(frames) == 5 and frames[0].shape[:2] == (320, 320)


def test_bad_animation_arguments_are_one_line_errors(tmp_path) -> None:
    pops = growing_ensembles(2)
    with pytest.raises(SenmpError, match="framing"):
        write_animation(pops, [1, 2], KINDS, tmp_path / "a", framing="zoom")
    with pytest.raises(SenmpError, match="one generation number per ensemble"):
        write_animation(pops, [1], KINDS, tmp_path / "a")
    with pytest.raises(SenmpError, match="multiple of 16"):
        write_animation(pops, [1, 2], KINDS, tmp_path / "a", size_px=300)
