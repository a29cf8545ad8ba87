"""The numpy rasteriser of the environments' frames, and when ``human`` is offered."""

from __future__ import annotations

import numpy as np
import pytest

from senmp.tasks import raster

RED = (255, 0, 0)


def test_shapes_cover_the_pixels_inside_them():
    canvas = raster.Canvas(20, 10)
    canvas.rect(2, 2, 6, 5, RED)
    canvas.line(10, 5, 18, 5, 3, (0, 255, 0))
    canvas.disc(-50, -50, 3, (0, 0, 255))  # entirely outside: nothing, no error
    image = canvas.image
    red = np.all(image == RED, axis=2)
    assert red.sum() == 4 * 3 and red[2:5, 2:6].all()
    green = np.all(image == (0, 255, 0), axis=2)
    assert green[4:7, 10:18].all() and not green[:3].any() and not green[8:].any()
    assert np.all(image[~(red | green)] == 255)


def test_human_is_offered_only_where_a_window_can_open(monkeypatch):
    monkeypatch.setattr(raster.sys, "platform", "linux")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.delenv("MPLBACKEND", raising=False)
    assert raster.render_modes() == ["rgb_array"]  # headless
    monkeypatch.setenv("DISPLAY", ":0")
    found = raster.window_possible()
    assert raster.render_modes() == (["rgb_array", "human"] if found else ["rgb_array"])
    monkeypatch.setenv("MPLBACKEND", "Agg")
    assert raster.render_modes() == ["rgb_array"]  # files only


def test_human_window_shows_and_updates_the_frame():
    matplotlib = pytest.importorskip("matplotlib")
    matplotlib.use("Agg")  # no display in tests: the same calls, drawn off screen
    window: dict[str, object] = {}
    frame = np.zeros((10, 20, 3), dtype=np.uint8)
    raster.show(frame, window, "test", 1000)
    raster.show(frame + 7, window, "test", 1000)
    assert window["image"].get_array().max() == 7
    raster.close(window)
    assert window == {}
