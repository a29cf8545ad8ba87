"""Worlds: the walls the robot drives among, its start pose and an optional goal region.

A world file (``.world``) is plain text, one directive per line, ``#`` starting a comment and
an indented line continuing the directive above it. Lengths are metres, angles degrees::

    name     corridor-turns                 # optional; default: the file's stem
    describe Corridor with left and right turns (thesis Fig. 32)
    start    1.0 1.0 0                      # x y heading: exactly one
    goal     30 0 32 2                      # x0 y0 x1 y1: optional goal rectangle
    wall     0 0 12 0                       # one segment x0 y0 x1 y1
    polyline 0 0 12 0 12 8                  # connected segments through the points
    polygon  0 0 4 0 4 4 0 4                # closed: the last point joins the first
    box      6 1 0.4 0.4 [angle]            # a cx cy w h rectangle obstacle, turned by angle
    door     4.5 0 5.4 0 [name]             # an opening cut out of the walls it lies on
    map      building.yaml                  # the walls of a ROS map_server map

Doors are cut after all walls are read. See ``docs/navigation.md`` for the whole description.
The three thesis worlds and ``corridor-s`` ship in ``senmp/data/worlds``; :func:`load_world`
takes their name, a world file, or a ROS map's YAML file.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from senmp.errors import SenmpError
from senmp.tasks.navigation.geometry import in_rectangle, segment_distance
from senmp.tasks.navigation.robot import RADIUS
from senmp.tasks.navigation.rosmap import (
    MapError,
    clearest_free_point,
    load_ros_map,
    map_segments,
    read_text_file,
)

DEFAULT_WORLD = "corridor-turns"
COLLINEAR_TOL = 1e-6  # m


class WorldError(SenmpError):
    """A world that cannot be used: names the file and line (``FILE:LINE: message``)."""

    exit_code = 2

    def __init__(self, path: str | Path | None, line: int | None, message: str) -> None:
        self.path, self.line = path, line
        where = str(path) if path is not None else None
        if where is not None and line is not None:
            where = f"{where}:{line}"
        super().__init__(f"{where}: {message}" if where else message)


@dataclass(frozen=True)
class World:
    """Wall segments ``(S, 4)`` (x0, y0, x1, y1), the start pose ``(x, y, heading)`` with the
    heading in radians, and an optional goal rectangle ``(x0, y0, x1, y1)``."""

    name: str
    segments: np.ndarray
    start: tuple[float, float, float]
    goal: tuple[float, float, float, float] | None = None
    description: str = ""
    source: str | None = None
    segment_lines: np.ndarray | None = field(default=None, repr=False, compare=False)
    #: the ``door`` openings, ``(name, (x0, y0, x1, y1))`` in the order of the file; a door
    #: without a name is ``door-LINE``
    openings: tuple[tuple[str, tuple[float, float, float, float]], ...] = field(
        default=(), repr=False, compare=False)

    def in_goal(self, x: float, y: float) -> bool:
        return in_rectangle(self.goal, x, y)

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        s = self.segments
        xs, ys = s[:, 0::2], s[:, 1::2]
        return float(xs.min()), float(ys.min()), float(xs.max()), float(ys.max())

    @property
    def fingerprint(self) -> str:
        """A short hash of the walls and start pose: equal worlds, equal fingerprints."""
        h = hashlib.sha256(np.ascontiguousarray(self.segments, dtype=np.float64).tobytes())
        h.update(np.asarray(self.start, dtype=np.float64).tobytes())
        return h.hexdigest()[:16]

    def describe(self) -> dict[str, object]:
        """The world part of the protocol's ``hello`` reply."""
        return {
            "name": self.name,
            "start": [float(v) for v in self.start],
            "goal": None if self.goal is None else [float(v) for v in self.goal],
            "bounds": list(self.bounds),
            "segments": int(self.segments.shape[0]),
        }

    def clearance(self, x: float, y: float) -> float:
        """Distance from ``(x, y)`` to the nearest wall."""
        return float(segment_distance(x, y, self.segments).min())


def pose_error(world: World, x: float, y: float) -> str | None:
    """Why the robot cannot stand at ``(x, y)`` in ``world``, or None if it can."""
    if not (math.isfinite(x) and math.isfinite(y)):
        return f"pose ({x}, {y}) is not a finite point"
    dist = segment_distance(x, y, world.segments)
    nearest = int(np.argmin(dist))
    if dist[nearest] < RADIUS:
        where = ""
        if world.segment_lines is not None and world.segment_lines[nearest] > 0:
            where = f" (the wall of line {int(world.segment_lines[nearest])})"
        return (f"pose ({x:g}, {y:g}) is inside a wall: the robot's {RADIUS:g} m radius "
                f"reaches a wall {dist[nearest]:.3f} m away{where}")
    escape = _escaping_heading(world.segments, x, y, rays=72)
    if escape is not None:
        return (f"pose ({x:g}, {y:g}) is outside the world: a ray at {escape:.0f} degrees "
                "meets no wall")
    return None


# --- parsing ----------------------------------------------------------------------------------

Token = tuple[str, int]  # text and line number


def _directives(text: str, path: str) -> list[tuple[str, list[Token], int]]:
    out: list[tuple[str, list[Token], int]] = []
    for number, raw in enumerate(text.splitlines(), start=1):
        body = raw.split("#", 1)[0]
        if not body.strip():
            continue
        words = [(w, number) for w in body.split()]
        if raw[:1].isspace():
            if not out:
                raise WorldError(path, number, "an indented line continues a directive, but "
                                               "there is none above it")
            out[-1][1].extend(words)
        else:
            out.append((words[0][0].lower(), words[1:], number))
    return out


def _numbers(args: list[Token], path: str, keyword: str) -> list[float]:
    values = []
    for text, at in args:
        try:
            value = float(text)
        except ValueError:
            raise WorldError(path, at, f"{keyword}: {text!r} is not a number") from None
        if not math.isfinite(value):
            raise WorldError(path, at, f"{keyword}: {text!r} is not a finite number")
        values.append(value)
    return values


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _count(values: list[float], path: str, line: int, keyword: str, usage: str,
           allowed: tuple[int, ...] | None = None, pairs_from: int | None = None) -> None:
    n = len(values)
    least = pairs_from or 0
    ok = (n in allowed) if allowed else (n >= 2 * least and n % 2 == 0)
    if not ok:
        raise WorldError(path, line, f"{keyword} takes {usage}, got {n} numbers")


def _box_corners(cx: float, cy: float, w: float, h: float, angle_deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(angle_deg)), math.sin(math.radians(angle_deg))
    local = np.array([[-w, -h], [w, -h], [w, h], [-w, h]]) / 2
    return np.column_stack((cx + c * local[:, 0] - s * local[:, 1],
                            cy + s * local[:, 0] + c * local[:, 1]))


def _ring(points: np.ndarray, closed: bool) -> np.ndarray:
    ends = np.roll(points, -1, axis=0) if closed else points[1:]
    starts = points if closed else points[:-1]
    return np.column_stack((starts, ends))


def _cut(segs: np.ndarray, lines: np.ndarray, door: np.ndarray) -> tuple[np.ndarray, np.ndarray,
                                                                         int]:
    """Remove the part of every wall that the door segment lies on; also return how many
    walls it cut."""
    a, b = door[:2], door[2:]
    keep, keep_lines, cut = [], [], 0
    for seg, line in zip(segs, lines, strict=True):
        p, q = seg[:2], seg[2:]
        e = q - p
        length = float(np.hypot(*e))
        if length == 0.0:
            continue
        u = e / length
        normal = np.array([-u[1], u[0]])
        if abs(np.dot(a - p, normal)) > COLLINEAR_TOL or abs(np.dot(b - p, normal)) > COLLINEAR_TOL:
            keep.append(seg)
            keep_lines.append(line)
            continue
        ta, tb = sorted((float(np.dot(a - p, u)), float(np.dot(b - p, u))))
        lo, hi = max(ta, 0.0), min(tb, length)
        if hi - lo <= COLLINEAR_TOL:
            keep.append(seg)
            keep_lines.append(line)
            continue
        cut += 1
        for t0, t1 in ((0.0, lo), (hi, length)):
            if t1 - t0 > COLLINEAR_TOL:
                keep.append(np.concatenate((p + t0 * u, p + t1 * u)))
                keep_lines.append(line)
    out = np.array(keep, dtype=np.float64).reshape(-1, 4)
    return out, np.array(keep_lines, dtype=np.int64), cut


def parse_world(text: str, path: str | Path = "<world>", name: str | None = None) -> World:
    """The world described by the text of a world file (see the module docstring)."""
    path = str(path)
    pieces: list[np.ndarray] = []
    piece_lines: list[np.ndarray] = []
    boxes: list[tuple[np.ndarray, int]] = []
    doors: list[tuple[np.ndarray, int, str]] = []
    start: tuple[float, float, float] | None = None
    start_line = 0
    goal = None
    description = ""
    maps = []

    def add(segments: np.ndarray, line: int) -> None:
        pieces.append(segments)
        piece_lines.append(np.full(segments.shape[0], line, dtype=np.int64))

    for keyword, args, line in _directives(text, path):
        if keyword == "name":
            if len(args) != 1:
                raise WorldError(path, line, "name takes one word")
            name = args[0][0]
        elif keyword in ("describe", "description"):
            description = " ".join(t for t, _ in args)
        elif keyword == "map":
            if len(args) != 1:
                raise WorldError(path, line, "map takes one file name (a map_server YAML file)")
            map_path = (Path(path).parent / args[0][0]) if path != "<world>" else Path(args[0][0])
            try:
                occ = load_ros_map(map_path)
            except MapError as exc:
                raise WorldError(path, line, f"map: {exc}") from None
            maps.append(occ)
            add(map_segments(occ), line)
        else:
            label = None
            if keyword == "door" and len(args) == 5 and not _is_number(args[4][0]):
                label = args[4][0]
                args = args[:4]
            values = _numbers(args, path, keyword)
            if keyword == "start":
                if start is not None:
                    raise WorldError(path, line, f"a second start pose (the first is on line "
                                                 f"{start_line})")
                _count(values, path, line, keyword, "x y heading", allowed=(3,))
                start = (values[0], values[1], math.radians(values[2]))
                start_line = line
            elif keyword == "goal":
                _count(values, path, line, keyword, "x0 y0 x1 y1", allowed=(4,))
                x0, y0, x1, y1 = values
                goal = (min(x0, x1), min(y0, y1), max(x0, x1), max(y0, y1))
            elif keyword == "wall":
                _count(values, path, line, keyword, "x0 y0 x1 y1", allowed=(4,))
                add(np.array([values]), line)
            elif keyword in ("polyline", "polygon"):
                least = 2 if keyword == "polyline" else 3
                _count(values, path, line, keyword, f"at least {least} points (x y pairs)",
                       pairs_from=least)
                pts = np.array(values).reshape(-1, 2)
                add(_ring(pts, closed=keyword == "polygon"), line)
            elif keyword == "box":
                _count(values, path, line, keyword, "cx cy w h [angle]", allowed=(4, 5))
                if values[2] <= 0 or values[3] <= 0:
                    raise WorldError(path, line, "box: width and height must be positive")
                cx, cy, w, h = values[:4]
                corners = _box_corners(cx, cy, w, h, values[4] if len(values) == 5 else 0.0)
                boxes.append((corners, line))
                add(_ring(corners, closed=True), line)
            elif keyword == "door":
                _count(values, path, line, keyword, "x0 y0 x1 y1 [name]", allowed=(4,))
                doors.append((np.array(values), line, label or f"door-{line}"))
            else:
                raise WorldError(path, line, f"unknown directive {keyword!r} (name, describe, "
                                             "start, goal, wall, polyline, polygon, box, door, "
                                             "map)")

    if not pieces:
        raise WorldError(path, None, "the world has no walls")
    segs = np.concatenate(pieces)
    lines = np.concatenate(piece_lines)
    for door, line, _ in doors:
        segs, lines, cut = _cut(segs, lines, door)
        if cut == 0:
            raise WorldError(path, line, "door: the opening does not lie on any wall")
    segs, lines = _drop_degenerate(segs, lines)
    if start is None:
        if len(maps) == 1 and maps[0].start is not None:
            start = maps[0].start
        else:
            raise WorldError(path, None, "the world has no start pose (start x y heading)")
    if name is None:
        name = Path(path).stem if path != "<world>" else "world"
    openings = tuple((label, (float(d[0]), float(d[1]), float(d[2]), float(d[3])))
                     for d, _, label in doors)
    world = World(name=name, segments=segs, start=start, goal=goal, description=description,
                  source=path, segment_lines=lines, openings=openings)
    check_world(world, start_line or None, boxes, maps)
    return world


def _drop_degenerate(segs: np.ndarray, lines: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    length = np.hypot(segs[:, 2] - segs[:, 0], segs[:, 3] - segs[:, 1])
    keep = length > 0
    return np.ascontiguousarray(segs[keep]), lines[keep]


def _inside(corners: np.ndarray, x: float, y: float) -> bool:
    inside = False
    n = len(corners)
    for i in range(n):
        (x0, y0), (x1, y1) = corners[i], corners[(i + 1) % n]
        if (y0 > y) != (y1 > y) and x < x0 + (y - y0) * (x1 - x0) / (y1 - y0):
            inside = not inside
    return inside


def check_world(world: World, start_line: int | None = None,
                boxes: list[tuple[np.ndarray, int]] | None = None,
                maps: list | None = None) -> None:
    """The start pose must leave the robot room to stand and the world must be closed around
    it; otherwise a :class:`WorldError`."""
    x, y, _ = world.start
    path = world.source
    for corners, line in boxes or ():
        if _inside(corners, x, y):
            raise WorldError(path, start_line, f"the start pose ({x:g}, {y:g}) is inside the box "
                                               f"of line {line}")
    for occ in maps or ():
        if not occ.is_free(x, y):
            raise WorldError(path, start_line, f"the start pose ({x:g}, {y:g}) is on a wall or "
                                               f"unknown cell of the map {occ.source}")
    dist = segment_distance(x, y, world.segments)
    if dist.min() < RADIUS:
        raise WorldError(path, start_line, f"the start {pose_error(world, x, y)}")
    escape = _escaping_heading(world.segments, x, y)
    if escape is not None:
        raise WorldError(path, start_line, f"the world is not closed: from the start pose a ray "
                                           f"at {escape:.0f} degrees meets no wall")


def _escaping_heading(s: np.ndarray, x: float, y: float, rays: int = 360) -> float | None:
    """A heading (degrees) in which a ray from ``(x, y)`` meets no segment, or None."""
    ex, ey = s[:, 2] - s[:, 0], s[:, 3] - s[:, 1]
    wx, wy = s[:, 0] - x, s[:, 1] - y
    for k in range(rays):
        a = 2 * math.pi * k / rays
        dx, dy = math.cos(a), math.sin(a)
        den = dx * ey - dy * ex
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (wx * ey - wy * ex) / den
            u = (wx * dy - wy * dx) / den
        if not np.any((den != 0) & (t >= 0) & (u >= 0) & (u <= 1)):
            return math.degrees(a)
    return None


def load_world_file(path: str | Path) -> World:
    """A world from a ``.world`` file or a map_server ``.yaml`` file."""
    path = Path(path)
    if path.suffix.lower() in (".yaml", ".yml"):
        return world_from_map(path)
    return parse_world(read_text_file(path, WorldError, "world file"), path)


def world_from_map(path: str | Path) -> World:
    """A world from a ROS map alone: its walls, and its ``start`` key or else the clearest
    free point, heading 0."""
    occ = load_ros_map(path)
    segs = map_segments(occ)
    if segs.shape[0] == 0:
        raise MapError(path, None, "the map has no walls")
    if occ.start is not None:
        start = occ.start
        if not occ.is_free(start[0], start[1]):
            raise MapError(path, None, f"the start pose ({start[0]:g}, {start[1]:g}) is on a "
                                       "wall or unknown cell")
    else:
        start = (*clearest_free_point(occ), 0.0)
    world = World(name=Path(path).stem, segments=segs, start=start, source=str(path))
    problem = pose_error(world, start[0], start[1])
    if problem is not None:
        raise MapError(path, None, f"the start {problem}")
    return world


def shipped_worlds() -> list[str]:
    """Names of the worlds that ship with senmp."""
    root = resources.files("senmp") / "data" / "worlds"
    return sorted(p.name[: -len(".world")] for p in root.iterdir() if p.name.endswith(".world"))


def load_world(name: str | Path | None = None) -> World:
    """A shipped world by name (default ``corridor-turns``), or a world or map file by path."""
    if name is None:
        name = DEFAULT_WORLD
    text = str(name)
    candidate = Path(text)
    if candidate.suffix.lower() in (".world", ".yaml", ".yml") or candidate.exists():
        return load_world_file(candidate)
    shipped = shipped_worlds()
    if text in shipped:
        resource = resources.files("senmp") / "data" / "worlds" / f"{text}.world"
        return parse_world(resource.read_text(encoding="utf-8"), f"{text}.world", name=text)
    raise WorldError(None, None, f"unknown world {text!r}: give a world file (.world), a ROS map "
                                 f"(.yaml) or one of {', '.join(shipped)}")
