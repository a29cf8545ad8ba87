"""The video of a played controller (``senmp play --video``): the cart and its two poles, the
robot in its world with its sonar rays, or a Gymnasium env's own ``rgb_array`` frames, drawn
with Pillow and written as GIF (Pillow) or MP4 (imageio's ffmpeg writer), both of the viz
extra."""

from __future__ import annotations

import math
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from senmp._atomic import atomic_path
from senmp._optional import require
from senmp.errors import SenmpError

VIDEO_SUFFIXES = (".gif", ".mp4")
RAY_COLOUR = (255, 120, 0)
"""The sonar rays' colour in a navigation video (a test looks for it)."""
PATH_COLOUR = (30, 90, 200)
ROBOT_COLOUR = (120, 120, 120)
WALL_COLOUR = (20, 20, 20)
GOAL_COLOUR = (170, 230, 170)
CART_COLOUR = (60, 60, 160)
POLE_COLOURS = ((200, 40, 40), (40, 150, 40))
DOUBLE_POLE_FPS = 25.0


def check_video_path(path: str | Path) -> Path:
    """``path`` if it ends in ``.gif`` or ``.mp4`` and its directory exists, and the viz extra
    (and, for MP4, an ffmpeg encoder) is installed; else one line."""
    p = Path(path)
    if p.suffix.lower() not in VIDEO_SUFFIXES:
        raise SenmpError(f"{p}: a video ends in {' or '.join(VIDEO_SUFFIXES)}, not "
                         f"{p.suffix or 'no suffix'!r}")
    require("PIL", "a video")
    if p.suffix.lower() == ".mp4":
        require("imageio", "an MP4 video")
        from senmp.viz.animation import mp4_encoder

        if mp4_encoder() is None:
            raise SenmpError(f"{p}: no ffmpeg encoder for an MP4 video (imageio-ffmpeg); "
                             "write a .gif instead")
    if not p.parent.is_dir():
        raise SenmpError(f"{p}: no directory {p.parent} to write it in")
    return p


def _even(n: float) -> int:
    """A frame dimension: a multiple of 16 (the MP4 encoder's macro block), at least 160."""
    return max(160, int(math.ceil(n / 16.0)) * 16)


def double_pole_frames(video: dict[str, Any], width: int = 640,
                       height: int = 320) -> Iterator[np.ndarray]:
    """One frame per 0.04 s: the track, the cart, both poles and the force's direction."""
    from PIL import Image, ImageDraw

    states, forces, dt = video["states"], video["forces"], float(video["dt"])
    limit, length1 = float(video["track_limit"]), float(video["pole_length"])
    every = max(1, int(round(1.0 / (DOUBLE_POLE_FPS * dt))))
    scale = (width - 40) / (2 * limit + 0.6)
    ground = height - 60
    for t in range(0, len(states), every):
        x, _, th1, _, th2, _ = states[t]
        img = Image.new("RGB", (width, height), (255, 255, 255))
        d = ImageDraw.Draw(img)
        cx = width / 2 + x * scale
        d.line([(width / 2 - limit * scale, ground), (width / 2 + limit * scale, ground)],
               fill=WALL_COLOUR, width=2)
        for edge in (-limit, limit):
            ex = width / 2 + edge * scale
            d.line([(ex, ground - 12), (ex, ground + 12)], fill=WALL_COLOUR, width=3)
        d.rectangle([cx - 25, ground - 20, cx + 25, ground], fill=CART_COLOUR)
        for angle, length, colour, offset in ((th1, length1, POLE_COLOURS[0], -10),
                                              (th2, 0.1, POLE_COLOURS[1], 10)):
            pivot = (cx + offset, ground - 20)
            tip = (pivot[0] + length * scale * math.sin(angle),
                   pivot[1] - length * scale * math.cos(angle))
            d.line([pivot, tip], fill=colour, width=5)
        force = forces[t]
        if np.isfinite(force) and force != 0:
            direction = 1.0 if force > 0 else -1.0
            d.line([(cx, ground + 30), (cx + direction * 40, ground + 30)], fill=(0, 0, 0),
                   width=3)
        failed = video.get("failed_at")
        d.text((10, 10), f"t = {t * dt:6.2f} s   x = {x:+.3f} m   theta1 = "
                         f"{math.degrees(th1):+.2f} deg   theta2 = {math.degrees(th2):+.2f} deg",
               fill=(0, 0, 0))
        if failed is not None and t >= failed:
            d.text((10, 26), "failed", fill=(200, 0, 0))
        yield np.asarray(img)


def navigation_frames(video: dict[str, Any], size: int = 560) -> Iterator[np.ndarray]:
    """One frame per control step: walls, goal, the path so far, the robot and one ray per
    sonar to its echo (to the saturation range when it hears none)."""
    from PIL import Image, ImageDraw

    world, robot = video["world"], video["robot"]
    poses, ranges, angles = video["poses"], video["ranges"], video["angles"]
    x0, y0, x1, y1 = world.bounds
    margin = 0.5
    span = max(x1 - x0, y1 - y0) + 2 * margin
    scale = (size - 20) / span
    width = _even((x1 - x0 + 2 * margin) * scale + 20)
    height = _even((y1 - y0 + 2 * margin) * scale + 36)

    def px(x: float, y: float) -> tuple[float, float]:
        return 10 + (x - x0 + margin) * scale, height - 10 - (y - y0 + margin) * scale

    from senmp.tasks.navigation.robot import RADIUS

    reach = float(robot.saturation_range)
    for t in range(len(poses)):
        img = Image.new("RGB", (width, height), (255, 255, 255))
        d = ImageDraw.Draw(img)
        if world.goal is not None:
            gx0, gy0, gx1, gy1 = world.goal
            a, b = px(gx0, gy0), px(gx1, gy1)
            d.rectangle([min(a[0], b[0]), min(a[1], b[1]), max(a[0], b[0]), max(a[1], b[1])],
                        fill=GOAL_COLOUR)
        for sx0, sy0, sx1, sy1 in np.asarray(world.segments):
            d.line([px(sx0, sy0), px(sx1, sy1)], fill=WALL_COLOUR, width=2)
        if t > 0:
            d.line([px(p[0], p[1]) for p in poses[: t + 1]], fill=PATH_COLOUR, width=2)
        x, y, heading = poses[t]
        for angle, r in zip(angles, ranges[t], strict=True):
            length = min(float(r), reach) if np.isfinite(r) else reach
            a = heading + angle
            start = (x + RADIUS * math.cos(a), y + RADIUS * math.sin(a))
            end = (start[0] + length * math.cos(a), start[1] + length * math.sin(a))
            d.line([px(*start), px(*end)], fill=RAY_COLOUR, width=1)
        c = px(x, y)
        rad = RADIUS * scale
        d.ellipse([c[0] - rad, c[1] - rad, c[0] + rad, c[1] + rad], outline=ROBOT_COLOUR,
                  width=2)
        nose = px(x + RADIUS * math.cos(heading), y + RADIUS * math.sin(heading))
        d.line([c, nose], fill=ROBOT_COLOUR, width=2)
        d.text((10, 6), f"{world.name}   t = {t * float(video['dt']):6.1f} s", fill=(0, 0, 0))
        _legend(d, width, (("path", PATH_COLOUR), ("sonar rays", RAY_COLOUR),
                           ("robot", ROBOT_COLOUR)))
        yield np.asarray(img)


def _legend(d: Any, width: int, entries: tuple[tuple[str, tuple[int, int, int]], ...]) -> None:
    """Colour swatches in the top right corner; in every frame, so that a GIF's palette (made
    from the first frame) holds every colour."""
    x = width - 10 - 90 * len(entries)
    for label, colour in entries:
        d.line([(x, 12), (x + 18, 12)], fill=colour, width=3)
        d.text((x + 22, 6), label, fill=(0, 0, 0))
        x += 90


def _padded(frames: list[np.ndarray]) -> Iterator[np.ndarray]:
    """An env's frames padded (white) to multiples of 16 pixels."""
    for f in frames:
        h, w = f.shape[:2]
        out = np.full((_even(h), _even(w), 3), 255, dtype=np.uint8)
        out[:h, :w] = f[..., :3]
        yield out


def frames_of(video: dict[str, Any]) -> tuple[Iterator[np.ndarray], float]:
    """The frames of a played episode (``senmp.run.play.Played.video``) and their rate."""
    kind = video["kind"]
    if kind == "double_pole":
        return double_pole_frames(video), DOUBLE_POLE_FPS
    if kind == "navigation":
        return navigation_frames(video), 1.0 / float(video["dt"])
    return _padded(video["frames"]), float(video["fps"])


def write_video(video: dict[str, Any], path: str | Path) -> int:
    """Write the video of a played episode to ``path`` (``.gif`` or ``.mp4``, atomically);
    the number of frames."""
    from senmp.viz.animation import _GifWriter, _mp4_writer

    p = check_video_path(path)
    frames, fps = frames_of(video)
    count = 0
    with atomic_path(p) as tmp:
        if p.suffix.lower() == ".gif":
            gif = _GifWriter()
            for frame in frames:
                gif.append(frame)
                count += 1
            gif.save(tmp, fps)
        else:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                writer = _mp4_writer(tmp, fps)
                try:
                    for frame in frames:
                        writer.append_data(frame)
                        count += 1
                finally:
                    writer.close()
    if count == 0:
        raise SenmpError(f"{p}: the episode has no frame to show")
    return count
