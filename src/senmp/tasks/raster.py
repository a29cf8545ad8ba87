"""A tiny RGB rasteriser for the Gymnasium environments' ``rgb_array`` frames (numpy only).

Shapes are drawn in pixel coordinates, ``x`` to the right and ``y`` down, onto an
``(height, width, 3)`` uint8 image, each covering the pixels whose centre lies inside it.
"""

from __future__ import annotations

import importlib.util
import os
import sys
from typing import Any

import numpy as np

Color = tuple[int, int, int]


class Canvas:
    """An RGB image to draw lines, rectangles and discs on."""

    def __init__(self, width: int, height: int, background: Color = (255, 255, 255)) -> None:
        self.image = np.empty((height, width, 3), dtype=np.uint8)
        self.image[:] = background

    def _window(self, x0: float, y0: float, x1: float, y1: float
                ) -> tuple[np.ndarray, np.ndarray, tuple[slice, slice]] | None:
        """Pixel-centre coordinates of the pixels in a bounding box, and its slices."""
        height, width = self.image.shape[:2]
        c0, c1 = max(int(np.floor(x0)), 0), min(int(np.ceil(x1)) + 1, width)
        r0, r1 = max(int(np.floor(y0)), 0), min(int(np.ceil(y1)) + 1, height)
        if c0 >= c1 or r0 >= r1:
            return None
        ys, xs = np.mgrid[r0:r1, c0:c1] + 0.5
        return xs, ys, (slice(r0, r1), slice(c0, c1))

    def _paint(self, window: tuple[slice, slice], mask: np.ndarray, color: Color) -> None:
        self.image[window][mask] = color

    def line(self, x0: float, y0: float, x1: float, y1: float, thickness: float,
             color: Color) -> None:
        """A segment ``thickness`` pixels wide with round ends."""
        half = max(thickness, 1.0) / 2
        found = self._window(min(x0, x1) - half, min(y0, y1) - half,
                             max(x0, x1) + half, max(y0, y1) + half)
        if found is None:
            return
        xs, ys, window = found
        dx, dy = x1 - x0, y1 - y0
        length2 = dx * dx + dy * dy
        t = 0.0 if length2 == 0 else np.clip(((xs - x0) * dx + (ys - y0) * dy) / length2, 0, 1)
        dist2 = (xs - x0 - t * dx) ** 2 + (ys - y0 - t * dy) ** 2
        self._paint(window, dist2 <= half * half, color)

    def rect(self, x0: float, y0: float, x1: float, y1: float, color: Color) -> None:
        """A filled axis-parallel rectangle."""
        found = self._window(min(x0, x1), min(y0, y1), max(x0, x1), max(y0, y1))
        if found is None:
            return
        xs, ys, window = found
        mask = ((xs >= min(x0, x1)) & (xs <= max(x0, x1))
                & (ys >= min(y0, y1)) & (ys <= max(y0, y1)))
        self._paint(window, mask, color)

    def disc(self, cx: float, cy: float, radius: float, color: Color) -> None:
        """A filled circle."""
        radius = max(radius, 0.5)
        found = self._window(cx - radius, cy - radius, cx + radius, cy + radius)
        if found is None:
            return
        xs, ys, window = found
        self._paint(window, (xs - cx) ** 2 + (ys - cy) ** 2 <= radius * radius, color)


_TOOLKITS = ("tkinter", "PyQt6", "PySide6", "PyQt5", "PySide2", "gi", "wx")
_FILE_BACKENDS = ("agg", "cairo", "pdf", "pgf", "ps", "svg", "template")


def window_possible() -> bool:
    """Whether matplotlib can open a window here (the ``human`` render mode), judged without
    importing it: matplotlib installed, a display (always on macOS and Windows), a GUI toolkit,
    and no file-only ``MPLBACKEND``."""
    def found(name: str) -> bool:
        try:
            return importlib.util.find_spec(name) is not None
        except (ImportError, ValueError):
            return False

    backend = os.environ.get("MPLBACKEND", "").lower()
    if not found("matplotlib") or backend in _FILE_BACKENDS:
        return False
    if sys.platform in ("darwin", "win32"):
        return True
    display = bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    return display and any(found(name) for name in _TOOLKITS)


def render_modes() -> list[str]:
    """The render modes of the environments: ``rgb_array``, and ``human`` where possible."""
    return ["rgb_array", "human"] if window_possible() else ["rgb_array"]


def show(frame: np.ndarray, state: dict[str, object], title: str, fps: float) -> None:
    """Show ``frame`` in a matplotlib window (the ``human`` render mode); ``state`` keeps the
    window between calls."""
    import matplotlib.pyplot as plt

    if "figure" not in state or not plt.fignum_exists(state["figure"].number):  # type: ignore[attr-defined]
        figure, axes = plt.subplots(num=title)
        axes.set_axis_off()
        state["figure"], state["image"] = figure, axes.imshow(frame)
        plt.show(block=False)
    else:
        state["image"].set_data(frame)  # type: ignore[attr-defined]
    plt.pause(1.0 / fps)


def close(state: dict[str, object]) -> None:
    """Close the ``human`` window, if one is open."""
    if "figure" in state:
        import matplotlib.pyplot as plt

        plt.close(state.pop("figure"))  # type: ignore[arg-type]
        state.pop("image", None)


class Rendered:
    """``render()`` and ``close()`` of an environment that draws its frames itself
    (``_frame()``): the RGB frame (``rgb_array``), a window (``human``), or nothing without a
    render mode. Mixed in before ``gymnasium.Env``; ``env_id`` titles the window."""

    env_id: str
    render_mode: str | None
    metadata: dict[str, Any]
    _window: dict[str, object]

    def _frame(self) -> np.ndarray:
        raise NotImplementedError

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            return None
        frame = self._frame()
        if self.render_mode == "human":
            show(frame, self._window, self.env_id, self.metadata["render_fps"])
            return None
        return frame

    def close(self) -> None:
        close(self._window)
