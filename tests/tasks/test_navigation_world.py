"""World files, ROS map_server maps and the shipped thesis worlds."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from senmp.tasks.navigation.robot import RADIUS
from senmp.tasks.navigation.rosmap import MapError, load_ros_map, map_segments, parse_map_yaml
from senmp.tasks.navigation.simulator import Simulator
from senmp.tasks.navigation.world import (
    WorldError,
    load_world,
    parse_world,
    shipped_worlds,
)

ROOM = """
start 1 1 90
polygon 0 0 4 0 4 3 0 3
"""


def seg_set(segs: np.ndarray) -> set[tuple[float, ...]]:
    """Segments as direction-free rounded tuples."""
    out = set()
    for x0, y0, x1, y1 in np.round(segs, 9):
        a, b = (x0, y0), (x1, y1)
        out.add((*min(a, b), *max(a, b)))
    return out


class TestWorldFormat:
    def test_directives(self):
        w = parse_world("""name room-1
describe a room with a box
start 1 1 90        # x y heading
goal 3 2 4 3
polygon 0 0 4 0 4 3
        0 3         # continuation of the polygon
box 3 1 0.5 0.2
wall 2 0 2 1
polyline 0 2 0.5 2 0.5 2.5
""", "room.world")
        assert w.name == "room-1"
        assert w.description == "a room with a box"
        assert w.start == pytest.approx((1.0, 1.0, math.pi / 2))
        assert w.goal == (3.0, 2.0, 4.0, 3.0)
        assert w.segments.shape == (4 + 4 + 1 + 2, 4)
        assert (2.75, 0.9, 3.25, 0.9) in seg_set(w.segments)
        assert w.in_goal(3.5, 2.5) and not w.in_goal(1, 1)
        assert list(w.segment_lines[:4]) == [5] * 4

    def test_rotated_box(self):
        w = parse_world("start 1 1 0\npolygon 0 0 4 0 4 3 0 3\nbox 3 1.5 0.4 0.4 45\n")
        corners = w.segments[4:, :2]
        r = 0.2 * math.sqrt(2)
        assert np.allclose(np.sort(np.hypot(corners[:, 0] - 3, corners[:, 1] - 1.5)), r)
        assert np.allclose(np.sort(corners[:, 0]), [3 - r, 3, 3, 3 + r])

    def test_door_cuts_the_wall(self):
        outside = "polygon -9 -9 9 -9 9 9 -9 9\n"  # the door opens the room, not the world
        w = parse_world(ROOM + "door 1.5 0 2.5 0\n" + outside)
        s = seg_set(w.segments)
        assert (0.0, 0.0, 1.5, 0.0) in s and (2.5, 0.0, 4.0, 0.0) in s
        assert (0.0, 0.0, 4.0, 0.0) not in s and len(s) == 5 + 4
        with pytest.raises(WorldError, match="not closed"):
            parse_world(ROOM + "door 1.5 0 2.5 0\n")
        # a door cut across two collinear walls, and one that reaches past a wall's end
        w = parse_world("start 1 1 0\npolygon 0 0 4 0 4 3 0 3\nwall 4 0 6 0\n"
                        "door 3.5 0 4.5 0\ndoor 3 3 5 3\npolygon -9 -9 9 -9 9 9 -9 9\n")
        s = seg_set(w.segments)
        assert {(0.0, 0.0, 3.5, 0.0), (4.5, 0.0, 6.0, 0.0), (0.0, 3.0, 3.0, 3.0)} <= s
        assert len(s) == 4 + 1 + 4

    def test_door_opens_the_way(self):
        """A robot driving at a door goes through; without the door it stops at the wall."""
        text = "start 2 1.5 -90\npolygon 0 -3 4 -3 4 3 0 3\nwall 0 0 4 0\n"
        walled = Simulator(parse_world(text))
        door = Simulator(parse_world(text + "door 1.4 0 2.6 0\n"))
        for _ in range(40):
            walled.step(0.4, 0.4)
            door.step(0.4, 0.4)
        assert walled.pose[1] == pytest.approx(RADIUS, abs=1e-9)
        assert door.pose[1] == pytest.approx(1.5 - 40 * 0.04)
        assert door.onsets == 0

    @pytest.mark.parametrize(("text", "line", "message"), [
        ("start 1 1 0\npolygon 0 0 4 0 4 3 0 3\nteleport 1 2\n", 3, "unknown directive"),
        ("start 1 1 0\npolygon 0 0 4 0 4 3\n   0 x\n", 3, "'x' is not a number"),
        ("start 1 1 0\nwall 0 0 1\n", 2, "wall takes x0 y0 x1 y1, got 3"),
        ("start 1 1 0\npolygon 0 0 4 0\n", 2, "polygon takes at least 3 points"),
        ("start 1 1 0\npolygon 0 0 4 0 4 3 0 3\nstart 2 2 0\n", 3, "second start pose"),
        ("start 1 1 0\npolygon 0 0 4 0 4 3 0 3\nbox 2 2 0 1\n", 3, "must be positive"),
        ("start 1 1 0\npolygon 0 0 4 0 4 3 0 3\ndoor 1 1 2 1\n", 3, "does not lie on any wall"),
        ("start 3.9 1 0\npolygon 0 0 4 0 4 3 0 3\n", 1, "inside a wall"),
        ("start 2 1 0\npolygon 0 0 4 0 4 3 0 3\nbox 2 1 1 1\n", 1, "inside the box of line 3"),
        ("start 2 1 0\npolyline 0 0 4 0 4 3 0 3\n", 1, "not closed"),
        ("  start 1 1 0\n", 1, "continues a directive"),
        ("start 1 1 0\n", None, "no walls"),
        ("polygon 0 0 4 0 4 3 0 3\n", None, "no start pose"),
        ("start 1 1 0\npolygon 0 0 4 0 4 3 0 3\nmap nowhere.yaml\n", 3, "map file not found"),
    ])
    def test_errors_name_file_and_line(self, text, line, message):
        with pytest.raises(WorldError, match=message) as info:
            parse_world(text, "bad.world")
        where = "bad.world" if line is None else f"bad.world:{line}:"
        assert str(info.value).startswith(where)
        assert "\n" not in str(info.value)

    def test_unknown_world_and_missing_file(self, tmp_path):
        with pytest.raises(WorldError, match="unknown world 'nowhere'.*corridor-turns"):
            load_world("nowhere")
        with pytest.raises(WorldError, match="world file not found"):
            load_world(tmp_path / "missing.world")

    def test_world_file_on_disk(self, tmp_path):
        path = tmp_path / "lab.world"
        path.write_text(ROOM)
        w = load_world(path)
        assert w.name == "lab" and w.source == str(path)


class TestShippedWorlds:
    def test_the_three_thesis_worlds(self):
        assert {"corridor-turns", "corridor-obstacles", "corridor-rooms"} <= set(shipped_worlds())
        assert load_world().name == "corridor-turns"

    @pytest.mark.parametrize("name", ["corridor-turns", "corridor-obstacles", "corridor-rooms",
                                      "corridor-s"])
    def test_office_scale(self, name):
        w = load_world(name)
        x0, y0, x1, y1 = w.bounds
        assert max(x1 - x0, y1 - y0) >= 20  # tens of metres long
        sim = Simulator(w)
        # 2 m wide corridor at the start: walls 1 m either side of the robot
        left, right = sim.distances[-1], sim.distances[0]
        sy = RADIUS * math.sin(67.5 * math.pi / 180)
        assert left == pytest.approx((1.0 - sy) / math.sin(80 * math.pi / 180))
        assert right == pytest.approx(left)
        assert w.goal is not None and not w.in_goal(*w.start[:2])

    @pytest.mark.parametrize(("name", "pose", "clear"), [
        ("corridor-s", None, True),  # the first leg, east
        ("corridor-s", (19.0, 7.0, 180.0), True),  # the middle leg, west
        ("corridor-turns", (11.0, 1.5, 90.0), False),  # the second leg, north: 8.3 m to its end
    ])
    def test_s_corridor_has_room_for_a_whole_turn(self, name, pose, clear):
        """200 steps straight ahead at full speed (10.16 m) along a leg of corridor-s stay
        clear of its walls; along the second leg of corridor-turns they reach its end wall."""
        w = load_world(name)
        sim = Simulator(w)
        if pose is not None:
            sim.reset((pose[0], pose[1], math.radians(pose[2])))
        start = sim.pose.copy()
        for _ in range(200):
            sim.step(0.508, 0.508)
        travelled = float(np.hypot(*(sim.pose[:2] - start[:2])))
        assert (sim.onsets == 0) is clear
        assert travelled == pytest.approx(200 * 0.0508 if clear else 10 - RADIUS - 1.5)

    def test_s_corridor_legs(self):
        """Three 20 m legs, 2 m wide, joined at alternate ends: east, north, west, north, east."""
        w = load_world("corridor-s")
        assert w.bounds == (0.0, 0.0, 20.0, 14.0)
        for x, y in [(10, 1), (19, 4), (10, 7), (1, 10), (10, 13)]:  # along the centre line
            assert w.clearance(x, y) == pytest.approx(1.0)
        for x, y in [(10, 4), (10, 10)]:  # the solid blocks between the legs
            assert w.clearance(x, y) == pytest.approx(2.0)
        assert w.in_goal(19, 13) and not w.in_goal(19, 1)

    def test_obstacle_and_room_worlds_extend_the_corridor(self):
        turns = seg_set(load_world("corridor-turns").segments)
        obstacles = seg_set(load_world("corridor-obstacles").segments)
        assert turns < obstacles
        rooms = load_world("corridor-rooms")
        assert rooms.bounds[1] < 0 and rooms.bounds[3] > 10  # rooms beyond the corridor


def write_pgm(path: Path, grey: np.ndarray) -> None:
    h, w = grey.shape
    path.write_bytes(f"P5\n# test map\n{w} {h}\n255\n".encode() + grey.astype(np.uint8).tobytes())


def room_image(h: int = 30, w: int = 40) -> np.ndarray:
    """White (free) inside, black (occupied) one-pixel border, grey (unknown) block."""
    img = np.full((h, w), 254, dtype=np.uint8)
    img[0, :] = img[-1, :] = img[:, 0] = img[:, -1] = 0
    img[10:15, 30:35] = 205
    return img


def write_map(tmp_path: Path, extra: str = "", image: str = "room.pgm",
              origin: str = "[-1.0, -2.0, 0.0]") -> Path:
    yaml = tmp_path / "room.yaml"
    yaml.write_text(f"image: {image}\nresolution: 0.1\norigin: {origin}\nnegate: 0\n"
                    f"occupied_thresh: 0.65\nfree_thresh: 0.196\n{extra}")
    return yaml


class TestRosMaps:
    def test_cells_become_walls(self, tmp_path):
        write_pgm(tmp_path / "room.pgm", room_image())
        occ = load_ros_map(write_map(tmp_path))
        assert occ.free.shape == (30, 40)
        assert occ.free[5, 5] and not occ.free[0, 5] and not occ.free[12, 32]
        segs = map_segments(occ)
        s = seg_set(segs)
        # the free interior spans columns 1..38, rows 1..28: x from 0.1 to 3.9, y from 0.1 to
        # 2.9 in map coordinates, shifted by the origin (-1, -2)
        assert (-0.9, -1.9, 2.9, -1.9) in s  # bottom
        assert (-0.9, 0.9, 2.9, 0.9) in s  # top
        assert (-0.9, -1.9, -0.9, 0.9) in s  # left
        # the unknown block (rows 10..14, columns 30..34) is a wall too
        assert (2.0, -0.5, 2.5, -0.5) in s  # its top: map y = (30 - 10)·0.1
        assert len(s) == 8

    def test_sonar_in_a_map(self, tmp_path):
        write_pgm(tmp_path / "room.pgm", room_image())
        path = write_map(tmp_path, extra="start: [0.0, -1.0, 3.14159265358979]\n")
        w = load_world(path)
        sim = Simulator(w)
        assert w.start[:2] == (0.0, -1.0)
        # heading west: the wall at x = -0.9 is 0.9 m ahead of the centre
        assert sim.distances[3] == pytest.approx(0.9 - RADIUS, abs=1e-9)

    def test_default_start_is_the_clearest_point(self, tmp_path):
        img = np.full((21, 21), 254, dtype=np.uint8)
        img[0, :] = img[-1, :] = img[:, 0] = img[:, -1] = 0
        write_pgm(tmp_path / "room.pgm", img)
        w = load_world(write_map(tmp_path, origin="[0, 0, 0]"))
        assert w.start == pytest.approx((1.05, 1.05, 0.0))

    def test_yaw_rotates_the_map(self, tmp_path):
        write_pgm(tmp_path / "room.pgm", room_image())
        plain = map_segments(load_ros_map(write_map(tmp_path, origin="[0, 0, 0]")))
        quarter = f"[0, 0, {math.pi / 2!r}]"
        turned = map_segments(load_ros_map(write_map(tmp_path, origin=quarter)))
        rot = np.column_stack((-plain[:, 1], plain[:, 0], -plain[:, 3], plain[:, 2]))
        assert seg_set(turned) == seg_set(rot)

    def test_negate_and_png(self, tmp_path):
        pytest.importorskip("PIL")
        from PIL import Image

        img = 255 - room_image()  # negated: occupied is white
        Image.fromarray(img).convert("RGB").save(tmp_path / "room.png")
        path = write_map(tmp_path, image="room.png")
        path.write_text(path.read_text().replace("negate: 0", "negate: 1"))
        negated = load_ros_map(path)
        write_pgm(tmp_path / "room.pgm", room_image())
        plain = load_ros_map(write_map(tmp_path))
        assert np.array_equal(negated.free, plain.free)

    def test_plain_pgm_and_raw_mode(self, tmp_path):
        (tmp_path / "tiny.pgm").write_text("P2\n3 2\n100\n0 100 50\n100 100 0\n")
        path = tmp_path / "tiny.yaml"
        path.write_text("image: tiny.pgm\nresolution: 1\norigin: [0, 0, 0]\n")
        occ = load_ros_map(path)
        assert occ.free.tolist() == [[False, True, False], [True, True, False]]
        path.write_text("image: tiny.pgm\nresolution: 1\norigin: [0, 0, 0]\nmode: raw\n")
        # raw: grey values 0, 255, 127.5 -> occupancy 0 (free), unknown, 128 (unknown)
        assert load_ros_map(path).free.tolist() == [[True, False, False], [False, False, True]]

    def test_world_file_with_a_map(self, tmp_path):
        write_pgm(tmp_path / "room.pgm", room_image())
        write_map(tmp_path)
        (tmp_path / "lab.world").write_text("map room.yaml\nstart 0 -1 0\nbox 1 0 0.4 0.4\n")
        w = load_world(tmp_path / "lab.world")
        assert w.segments.shape[0] == 8 + 4
        (tmp_path / "bad.world").write_text("map room.yaml\nstart 2.2 -0.3 0\n")
        with pytest.raises(WorldError, match=r"bad.world:2: .*unknown cell"):
            load_world(tmp_path / "bad.world")

    @pytest.mark.parametrize(("yaml", "message"), [
        ("resolution: 0.1\norigin: [0, 0, 0]\n", "no 'image'"),
        ("image: room.pgm\norigin: [0, 0, 0]\n", "no 'resolution'"),
        ("image: room.pgm\nresolution: fine\norigin: [0, 0, 0]\n", ":2: 'resolution' must be"),
        ("image: room.pgm\nresolution: 0.1\norigin: [0, 0]\n", ":3: 'origin' must be a list"),
        ("image: room.pgm\nresolution: 0.1\norigin: [0, 0, 0\n", ":3: unterminated list"),
        ("image: room.pgm\nresolution: 0.1\norigin: [0, 0, 0]\nmode: fancy\n", ":4: unknown mode"),
        ("image: other.pgm\nresolution: 0.1\norigin: [0, 0, 0]\n", "image .other.pgm. not found"),
        ("image: room.pgm\nresolution: 0.1\nresolution: 0.2\norigin: [0, 0, 0]\n", ":3: key"),
        ("image: room.pgm\n  nested: 1\n", ":2: nested YAML"),
    ])
    def test_map_errors(self, tmp_path, yaml, message):
        write_pgm(tmp_path / "room.pgm", room_image())
        path = tmp_path / "m.yaml"
        path.write_text(yaml)
        with pytest.raises(MapError, match=message) as info:
            load_world(path)
        assert str(info.value).startswith(str(path))

    def test_bad_images(self, tmp_path):
        (tmp_path / "room.pgm").write_bytes(b"P5\n40 30\n255\n" + bytes(10))
        with pytest.raises(MapError, match="truncated"):
            load_ros_map(write_map(tmp_path))
        (tmp_path / "room.pgm").write_bytes(b"P7\n1 1\n255\n\x00")
        with pytest.raises(MapError, match="not a PGM"):
            load_ros_map(write_map(tmp_path))

    def test_start_in_a_wall_of_a_map(self, tmp_path):
        write_pgm(tmp_path / "room.pgm", room_image())
        with pytest.raises(MapError, match="wall or unknown cell"):
            load_world(write_map(tmp_path, extra="start: [2.2, -0.3, 0]\n"))
        with pytest.raises(MapError, match="inside a wall"):
            load_world(write_map(tmp_path, extra="start: [-0.85, 0, 0]\n"))

    def test_yaml_subset(self):
        got = parse_map_yaml("image: 'a b.pgm'  # comment\nnegate: true\norigin: [1, -2.5, 0]\n",
                             "m.yaml")
        assert got == {"image": ("a b.pgm", 1), "negate": (True, 2), "origin": ([1, -2.5, 0], 3)}
