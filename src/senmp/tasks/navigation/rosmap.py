"""ROS ``map_server`` occupancy maps (YAML + PGM/PNG) as wall segments.

The YAML keys of ``map_server`` are understood: ``image``, ``resolution``, ``origin``,
``negate``, ``occupied_thresh``, ``free_thresh``, ``mode`` (trinary, scale, raw); other keys
are ignored, as ``map_server`` does, except our extension ``start: [x, y, yaw]`` (metres,
radians, like ``origin``). A pixel is *free* when its occupancy probability is below
``free_thresh``; occupied and unknown pixels, and everything outside the image, are walls
(**D**: a robot cannot know that unknown space is empty, and the world stays closed).
PGM (P2/P5) is read here; PNG and other formats need Pillow (the ``viz`` extra).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from senmp.errors import SenmpError


class MapError(SenmpError):
    """An occupancy map that cannot be read: names the file and, where it can, the line."""

    exit_code = 2

    def __init__(self, path: str | Path, line: int | None, message: str) -> None:
        where = f"{path}:{line}" if line is not None else str(path)
        super().__init__(f"{where}: {message}")


@dataclass(frozen=True)
class OccupancyMap:
    """A map: ``free`` ``(H, W)`` bool, row 0 the top of the image (largest y)."""

    free: np.ndarray
    resolution: float
    origin: tuple[float, float, float]
    start: tuple[float, float, float] | None
    source: str

    def cell_center(self, row: int, col: int) -> tuple[float, float]:
        h = self.free.shape[0]
        mx, my = (col + 0.5) * self.resolution, (h - 1 - row + 0.5) * self.resolution
        return self.to_world(mx, my)

    def to_world(self, mx: float, my: float) -> tuple[float, float]:
        ox, oy, yaw = self.origin
        c, s = math.cos(yaw), math.sin(yaw)
        return ox + c * mx - s * my, oy + s * mx + c * my

    def to_cell(self, x: float, y: float) -> tuple[int, int]:
        ox, oy, yaw = self.origin
        c, s = math.cos(yaw), math.sin(yaw)
        dx, dy = x - ox, y - oy
        mx, my = c * dx + s * dy, -s * dx + c * dy
        col = math.floor(mx / self.resolution)
        row = self.free.shape[0] - 1 - math.floor(my / self.resolution)
        return row, col

    def is_free(self, x: float, y: float) -> bool:
        row, col = self.to_cell(x, y)
        h, w = self.free.shape
        return 0 <= row < h and 0 <= col < w and bool(self.free[row, col])


# --- the YAML subset map_server files use --------------------------------------------------

_KEY = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)\s*:\s*(.*)$")


def _strip_comment(text: str) -> str:
    out, quote = [], None
    for ch in text:
        if quote:
            if ch == quote:
                quote = None
        elif ch in "'\"":
            quote = ch
        elif ch == "#":
            break
        out.append(ch)
    return "".join(out).strip()


def _scalar(text: str) -> object:
    if len(text) >= 2 and text[0] == text[-1] and text[0] in "'\"":
        return text[1:-1]
    low = text.lower()
    if low in ("true", "yes", "on"):
        return True
    if low in ("false", "no", "off"):
        return False
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        return text


def parse_map_yaml(text: str, path: str | Path) -> dict[str, tuple[object, int]]:
    """The flat ``key: value`` mapping of a map_server YAML file, each value with its line."""
    out: dict[str, tuple[object, int]] = {}
    for number, raw in enumerate(text.splitlines(), start=1):
        line = _strip_comment(raw)
        if not line or line in ("---", "..."):
            continue
        if raw[:1].isspace():
            raise MapError(path, number, "nested YAML is not part of the map_server format")
        m = _KEY.match(line)
        if not m:
            raise MapError(path, number, f"expected 'key: value', found {line!r}")
        key, value = m.group(1), m.group(2).strip()
        if key in out:
            raise MapError(path, number, f"key '{key}' given twice (first on line "
                                         f"{out[key][1]})")
        if value.startswith("["):
            if not value.endswith("]"):
                raise MapError(path, number, f"unterminated list for '{key}'")
            inner = value[1:-1].strip()
            items = [_scalar(v.strip()) for v in inner.split(",")] if inner else []
            out[key] = (items, number)
        else:
            out[key] = (_scalar(value), number)
    return out


def _number(entries: dict, key: str, path: Path, default: float | None = None) -> float:
    if key not in entries:
        if default is None:
            raise MapError(path, None, f"the map has no '{key}'")
        return default
    value, line = entries[key]
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise MapError(path, line, f"'{key}' must be a number, got {value!r}")
    return float(value)


def _triple(entries: dict, key: str, path: Path) -> tuple[float, float, float] | None:
    if key not in entries:
        return None
    value, line = entries[key]
    if (not isinstance(value, list) or len(value) != 3
            or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)):
        raise MapError(path, line, f"'{key}' must be a list [x, y, yaw] of three numbers, "
                                   f"got {value!r}")
    return float(value[0]), float(value[1]), float(value[2])


# --- images -----------------------------------------------------------------------------------

def read_pgm(path: Path) -> np.ndarray:
    """Grey values ``(H, W)`` scaled to 0..255 from a binary (P5) or plain (P2) PGM."""
    data = path.read_bytes()
    tokens: list[bytes] = []
    pos = 0
    while len(tokens) < 4:
        while pos < len(data) and data[pos:pos + 1].isspace():
            pos += 1
        if data[pos:pos + 1] == b"#":
            while pos < len(data) and data[pos:pos + 1] not in (b"\n", b"\r"):
                pos += 1
            continue
        start = pos
        while pos < len(data) and not data[pos:pos + 1].isspace() and data[pos:pos + 1] != b"#":
            pos += 1
        if start == pos:
            raise MapError(path, None, "truncated PGM header")
        tokens.append(data[start:pos])
    magic = tokens[0]
    if magic not in (b"P5", b"P2"):
        raise MapError(path, None, f"not a PGM image (magic {magic!r}, expected P5 or P2)")
    try:
        width, height, maxval = (int(t) for t in tokens[1:])
    except ValueError:
        raise MapError(path, None, "malformed PGM header") from None
    if width < 1 or height < 1 or not 1 <= maxval <= 65535:
        raise MapError(path, None, f"impossible PGM size {width}x{height}, maxval {maxval}")
    count = width * height
    if magic == b"P5":
        pos += 1  # the single whitespace after maxval
        dtype = np.dtype(">u2") if maxval > 255 else np.dtype("u1")
        need = count * dtype.itemsize
        if len(data) - pos < need:
            raise MapError(path, None, f"PGM pixel data truncated ({len(data) - pos} of {need} "
                                       "bytes)")
        pixels = np.frombuffer(data, dtype=dtype, count=count, offset=pos).astype(np.float64)
    else:
        values = data[pos:].split()
        if len(values) < count:
            raise MapError(path, None, f"PGM pixel data truncated ({len(values)} of {count})")
        pixels = np.array([int(v) for v in values[:count]], dtype=np.float64)
    return pixels.reshape(height, width) * (255.0 / maxval)


def read_image(path: Path) -> np.ndarray:
    """Grey values ``(H, W)`` in 0..255 (colour averaged over RGB, alpha ignored, as
    map_server does)."""
    if not path.is_file():
        raise MapError(path, None, "map image not found")
    if path.suffix.lower() == ".pgm" or path.read_bytes()[:2] in (b"P5", b"P2"):
        return read_pgm(path)
    try:
        from PIL import Image
    except ImportError:  # pragma: no cover - Pillow is installed with the viz extra
        raise MapError(path, None, "reading this image format needs Pillow (pip install "
                                   "'senmp[viz]'), or convert the map to PGM") from None
    try:
        with Image.open(path) as img:
            if img.mode in ("L", "LA", "1", "I", "I;16", "F"):
                grey = np.asarray(img.convert("F"), dtype=np.float64)
                if img.mode.startswith("I") and grey.max(initial=0) > 255:
                    grey = grey * (255.0 / 65535.0)
                return grey
            rgb = np.asarray(img.convert("RGB"), dtype=np.float64)
            return rgb.mean(axis=2)
    except (OSError, ValueError) as exc:
        raise MapError(path, None, f"cannot read the map image: {exc}") from None


def occupancy_free(grey: np.ndarray, negate: bool, free: float, mode: str) -> np.ndarray:
    """Free cells of a map image under map_server's interpretation of its pixels.

    Only ``free_thresh`` decides: occupied and unknown cells are both walls to the simulator,
    so ``occupied_thresh`` is validated but does not change the map."""
    if mode == "raw":
        value = np.rint(grey)
        return value / 100.0 < free  # 0..100 occupancy; 101..255 (unknown) is never free
    p = grey / 255.0 if negate else (255.0 - grey) / 255.0
    return p < free


def read_text_file(path: Path, error: type[SenmpError], what: str) -> str:
    """The UTF-8 text of ``path``, or ``error(path, None, …)`` naming ``what`` could not be read."""
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise error(path, None, f"{what} not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise error(path, None, f"cannot read the {what}: {exc}") from None


def load_ros_map(path: str | Path) -> OccupancyMap:
    """The occupancy map of a map_server YAML file and its image."""
    path = Path(path)
    text = read_text_file(path, MapError, "map file")
    entries = parse_map_yaml(text, path)
    if "image" not in entries:
        raise MapError(path, None, "the map has no 'image'")
    image, image_line = entries["image"]
    if not isinstance(image, str) or not image:
        raise MapError(path, image_line, f"'image' must be a file name, got {image!r}")
    resolution = _number(entries, "resolution", path)
    if resolution <= 0:
        raise MapError(path, entries["resolution"][1], "'resolution' must be positive")
    origin = _triple(entries, "origin", path)
    if origin is None:
        raise MapError(path, None, "the map has no 'origin'")
    occupied = _number(entries, "occupied_thresh", path, 0.65)
    free = _number(entries, "free_thresh", path, 0.196)
    if not 0 <= free <= occupied <= 1:
        raise MapError(path, entries.get("free_thresh", (None, None))[1],
                       f"thresholds must satisfy 0 <= free_thresh ({free}) <= occupied_thresh "
                       f"({occupied}) <= 1")
    negate_value, negate_line = entries.get("negate", (0, None))
    if negate_value not in (0, 1, True, False):
        raise MapError(path, negate_line, f"'negate' must be 0 or 1, got {negate_value!r}")
    mode, mode_line = entries.get("mode", ("trinary", None))
    if mode not in ("trinary", "scale", "raw"):
        raise MapError(path, mode_line, f"unknown mode {mode!r} (trinary, scale or raw)")
    image_path = (path.parent / image).resolve()
    if not image_path.is_file():
        raise MapError(path, image_line, f"map image {image!r} not found ({image_path})")
    grey = read_image(image_path)
    free_cells = occupancy_free(grey, bool(negate_value), free, str(mode))
    return OccupancyMap(free=free_cells, resolution=resolution, origin=origin,
                        start=_triple(entries, "start", path), source=str(path))


# --- cells to walls ----------------------------------------------------------------------------

def _runs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Starts and (exclusive) ends of the True runs of a 1-D bool array."""
    padded = np.concatenate(([False], mask, [False])).astype(np.int8)
    change = np.diff(padded)
    return np.flatnonzero(change == 1), np.flatnonzero(change == -1)


def map_segments(occ: OccupancyMap) -> np.ndarray:
    """Wall segments ``(S, 4)`` in world coordinates along every border between a free cell
    and a wall cell, collinear neighbours merged."""
    free = occ.free
    h, w = free.shape
    blocked = np.ones((h + 2, w + 2), dtype=bool)
    blocked[1:-1, 1:-1] = ~free
    res = occ.resolution
    out: list[np.ndarray] = []
    # horizontal borders: between padded rows i and i+1 (image row i-1 and i), y = (h - i)·res
    horiz = blocked[:-1, 1:-1] != blocked[1:, 1:-1]
    for i in np.flatnonzero(horiz.any(axis=1)):
        starts, ends = _runs(horiz[i])
        y = (h - i) * res
        out.append(np.column_stack((starts * res, np.full(starts.size, y),
                                    ends * res, np.full(starts.size, y))))
    # vertical borders: between padded columns j and j+1, x = j·res
    vert = blocked[1:-1, :-1] != blocked[1:-1, 1:]
    for j in np.flatnonzero(vert.any(axis=0)):
        starts, ends = _runs(vert[:, j])
        x = j * res
        # image rows [a, b) span y from (h - b)·res to (h - a)·res
        out.append(np.column_stack((np.full(starts.size, x), (h - ends) * res,
                                    np.full(starts.size, x), (h - starts) * res)))
    if not out:
        return np.zeros((0, 4))
    segs = np.concatenate(out).astype(np.float64)
    ox, oy, yaw = occ.origin
    c, s = math.cos(yaw), math.sin(yaw)
    xs, ys = segs[:, 0::2], segs[:, 1::2]
    wx, wy = ox + c * xs - s * ys, oy + s * xs + c * ys
    return np.column_stack((wx[:, 0], wy[:, 0], wx[:, 1], wy[:, 1]))


def clearest_free_point(occ: OccupancyMap) -> tuple[float, float]:
    """The centre of the free cell farthest from any wall (the default start of a bare map)."""
    from scipy.ndimage import distance_transform_edt

    if not occ.free.any():
        raise MapError(occ.source, None, "the map has no free cell")
    padded = np.zeros((occ.free.shape[0] + 2, occ.free.shape[1] + 2), dtype=bool)
    padded[1:-1, 1:-1] = occ.free
    dist = distance_transform_edt(padded)[1:-1, 1:-1]
    row, col = np.unravel_index(int(np.argmax(dist)), dist.shape)
    return occ.cell_center(int(row), int(col))
