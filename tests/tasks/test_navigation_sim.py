"""The simulator against geometry and kinematics worked out by hand (thesis §7.3)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from senmp.tasks.navigation.geometry import normalise
from senmp.tasks.navigation.robot import (
    RADIUS,
    WHEEL_BASE,
    RobotError,
    RobotSpec,
    front_sonar_indices,
    nomad_speed,
    sonar_angles,
)
from senmp.tasks.navigation.simulator import Simulator
from senmp.tasks.navigation.turns import wheel_commands
from senmp.tasks.navigation.world import World

DEG = math.pi / 180
FAR = 50.0


ENCLOSURE = ((-FAR, -FAR, FAR, -FAR), (FAR, -FAR, FAR, FAR), (FAR, FAR, -FAR, FAR),
             (-FAR, FAR, -FAR, -FAR))  # a 100 m square, far beyond sonar range


def world_of(*segments: tuple[float, float, float, float],
             start: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> World:
    """The given walls inside the enclosure (worlds are closed)."""
    segs = np.array([*segments, *ENCLOSURE], dtype=np.float64)
    return World(name="test", segments=segs, start=start)


def open_world() -> World:
    """Nothing within sonar range of the origin."""
    return world_of()


def wall_x(d: float) -> tuple[float, float, float, float]:
    return (d, -FAR, d, FAR)


def reading_to_wall_x(d: float, sonar_angle: float) -> float:
    """Hand geometry: the sonar sits on the rim at ``sonar_angle``; its five rays are at
    −12.5°, −6.25°, 0°, 6.25°, 12.5° about the axis; the ray closest to the wall's normal
    (angle 0) reaches x = d first."""
    sx = RADIUS * math.cos(sonar_angle)
    rays = sonar_angle + np.linspace(-12.5, 12.5, 5) * DEG
    best = min(abs(r) for r in rays)
    return (d - sx) / math.cos(best)


class TestSonarLayout:
    def test_front_sonars_of_the_thesis(self):
        assert list(front_sonar_indices(7)) == [-3, -2, -1, 0, 1, 2, 3]
        assert np.allclose(sonar_angles(7) / DEG, [-67.5, -45, -22.5, 0, 22.5, 45, 67.5])
        assert np.allclose(sonar_angles(9)[[0, -1]] / DEG, [-90, 90])
        assert list(front_sonar_indices(8)) == [-3, -2, -1, 0, 1, 2, 3, 4]
        assert len(set(front_sonar_indices(16) % 16)) == 16

    def test_bad_counts(self):
        with pytest.raises(RobotError):
            RobotSpec(sonarcount=17)
        with pytest.raises(RobotError):
            RobotSpec(bumpers=3)

    def test_nomad_units(self):
        assert nomad_speed(200) == pytest.approx(0.508)
        assert RobotSpec(maxspeed=200).max_wheel_speed == pytest.approx(0.508)


class TestSonarReadings:
    def test_wall_ahead_at_known_distance(self):
        sim = Simulator(world_of(wall_x(2.0)))
        d = sim.distances
        assert d[3] == pytest.approx(2.0 - RADIUS, abs=1e-12)  # straight ahead
        for i, a in enumerate(sonar_angles(7)):
            assert d[i] == pytest.approx(reading_to_wall_x(2.0, abs(a)), rel=1e-12), i
        # by hand for the 22.5° sonar: the −12.5° ray, at 10°, meets the wall first
        assert d[4] == pytest.approx((2.0 - RADIUS * math.cos(22.5 * DEG)) / math.cos(10 * DEG))

    def test_readings_turn_with_the_robot(self):
        """The same scene rotated by 50° about the origin reads the same."""
        base = Simulator(world_of(wall_x(2.0))).distances
        c, s = math.cos(50 * DEG), math.sin(50 * DEG)
        p0, p1 = np.array([2.0, -FAR]), np.array([2.0, FAR])
        rot = np.array([[c, -s], [s, c]])
        q0, q1 = rot @ p0, rot @ p1
        turned = Simulator(world_of((*q0, *q1), start=(0.0, 0.0, 50 * DEG))).distances
        assert np.allclose(turned, base, rtol=1e-12)

    def test_wall_at_an_angle(self):
        """A wall x = 2 seen by a robot heading 30°: the sonar at −22.5° looks along 7.5°; its
        rays are at −5°, 1.25°, 7.5°, 13.75°, 20°, and the 1.25° ray is nearest the normal."""
        sim = Simulator(world_of(wall_x(2.0), start=(0.0, 0.0, 30 * DEG)))
        a = 30 * DEG - 22.5 * DEG  # absolute axis of sonar index 2
        sx = RADIUS * math.cos(a)
        rays = a + np.linspace(-12.5, 12.5, 5) * DEG
        expected = (2.0 - sx) / math.cos(min(abs(r) for r in rays))
        assert sim.distances[2] == pytest.approx(expected, rel=1e-12)
        assert min(abs(r) for r in rays) == pytest.approx(1.25 * DEG)

    def test_corner_reads_the_nearer_wall(self):
        # walls x = 2 (y ≤ 1.5) and y = 1.5 (x ≤ 2) meeting in a corner
        sim = Simulator(world_of((2.0, -FAR, 2.0, 1.5), (-FAR, 1.5, 2.0, 1.5)))
        sx, sy = RADIUS * math.cos(67.5 * DEG), RADIUS * math.sin(67.5 * DEG)
        to_side = (1.5 - sy) / math.sin(80 * DEG)  # the 80° ray to y = 1.5
        to_front = (2.0 - sx) / math.cos(55 * DEG)  # the 55° ray to x = 2
        assert to_side < to_front
        assert sim.distances[6] == pytest.approx(to_side, rel=1e-12)
        sx, sy = RADIUS * math.cos(45 * DEG), RADIUS * math.sin(45 * DEG)
        assert sim.distances[5] == pytest.approx((1.5 - sy) / math.sin(57.5 * DEG), rel=1e-12)
        assert sim.distances[3] == pytest.approx(2.0 - RADIUS, rel=1e-12)

    def test_short_segment_missed_by_every_ray(self):
        # a 0.1 m stub at 2 m, 1 m to the left: no ray of the front sonar meets it
        sim = Simulator(world_of((2.0, 1.0, 2.0, 1.1)))
        assert sim.distances[3] == 3.5

    def test_out_of_range_saturates(self):
        for d, expected in ((5.0, 3.5), (3.5 + RADIUS + 0.01, 3.5), (3.6, 3.6 - RADIUS)):
            sim = Simulator(world_of(wall_x(d)))
            assert sim.distances[3] == pytest.approx(expected, abs=1e-12)
        sim = Simulator(world_of(wall_x(5.0)))
        assert sim.inputs()[3] == 1.0
        sim = Simulator(world_of(wall_x(5.0)), RobotSpec(closehighmeasurements=True))
        assert sim.inputs()[3] == 0.0
        sim = Simulator(world_of(wall_x(3.6)), RobotSpec(closehighmeasurements=True))
        assert sim.inputs()[3] == pytest.approx(3.4 / 3.5)

    def test_sonarrange_percentage(self):
        spec = RobotSpec(sonarrange=50)  # saturates at 1.75 m
        near = Simulator(world_of(wall_x(1.2)), spec)
        assert near.inputs()[3] == pytest.approx(1.0 / 1.75)
        far = Simulator(world_of(wall_x(2.0)), spec)
        assert far.distances[3] == 1.75 and far.inputs()[3] == 1.0

    def test_normalise_rule(self):
        d = np.array([0.0, 1.75, 3.49, 3.5, 9.0])
        out = np.full(7, -1.0)
        normalise(d, 3.5, False, out, 1)  # at an offset into the input vector
        assert out[0] == out[6] == -1.0
        assert np.allclose(out[1:6], [0, 0.5, 3.49 / 3.5, 1, 1])
        normalise(d, 3.5, True, out, 1)
        assert np.allclose(out[1:6], [0, 0.5, 3.49 / 3.5, 0, 0])

    def test_input_vector_layout(self):
        sim = Simulator(world_of(wall_x(2.0)), RobotSpec(sonarcount=9, bumpers=4))
        x = sim.inputs()
        assert x.shape == (13,)
        assert np.all(x[9:] == 0)
        assert x[4] == pytest.approx((2.0 - RADIUS) / 3.5)


class TestKinematics:
    def test_straight(self):
        sim = Simulator(open_world())
        for _ in range(10):
            sim.step(0.3, 0.3)
        assert sim.pose == pytest.approx([0.3, 0.0, 0.0], abs=1e-12)

    def test_spin_in_place(self):
        sim = Simulator(open_world())
        sim.step(-0.2, 0.2)
        assert sim.pose[:2] == pytest.approx([0.0, 0.0], abs=1e-15)
        assert sim.pose[2] == pytest.approx(2 * 0.2 * 0.1 / WHEEL_BASE, rel=1e-12)
        for _ in range(9):
            sim.step(-0.2, 0.2)
        assert sim.pose[2] == pytest.approx(20 * 0.2 * 0.1 / WHEEL_BASE, rel=1e-12)

    def test_arc(self):
        """v = 0.2 m/s, ω = 0.2/0.345 rad/s for 1 s: a circle of radius v/ω."""
        sim = Simulator(open_world())
        for _ in range(10):
            sim.step(0.1, 0.3)
        w = 0.2 / WHEEL_BASE
        r = 0.2 / w
        assert sim.pose == pytest.approx([r * math.sin(w), r * (1 - math.cos(w)), w], abs=1e-12)

    def test_speed_is_capped(self):
        sim = Simulator(open_world(), RobotSpec(maxspeed=100))  # 0.254 m/s
        sim.step(10.0, 10.0)
        assert sim.pose[0] == pytest.approx(0.0254, abs=1e-12)

    def test_wheel_speeds_from_outputs(self):
        """Thesis §7.3.2: v = y·v_max with two outputs, (y1 − y2)·v_max with four, clipped to
        ±v_max; the output neurons start at ``out0`` of the network's output vector."""
        y = np.array([9.0, 0.5, -0.25])
        assert wheel_commands(y, 1, 2, 0.4) == pytest.approx((0.2, -0.1))
        y = np.array([9.0, 9.0, 1.0, 0.0, 0.0, 1.0])
        assert wheel_commands(y, 2, 4, 0.4) == pytest.approx((0.4, -0.4))
        assert wheel_commands(np.array([3.0, -2.0]), 0, 2, 0.4) == pytest.approx((0.4, -0.4))


class TestCollisions:
    def test_head_on_stops_at_the_wall_and_counts_one_onset(self):
        sim = Simulator(world_of(wall_x(2.0)))
        onsets = [sim.step(0.508, 0.508) for _ in range(60)]
        assert sim.pose[0] == pytest.approx(2.0 - RADIUS, abs=1e-9)
        assert sim.pose[1] == 0.0
        assert sum(onsets) == 1 and sim.onsets == 1
        assert sim.touching
        assert list(sim.bumpers) == [1.0, 1.0]  # dead ahead: both front bumpers
        # the onset happened on the step that reached the wall: 1.8 m at 0.0508 m per step
        # (35.4 steps: far from a whole number, so rounding cannot move the step)
        assert onsets.index(1) == math.ceil(1.8 / 0.0508) - 1
        # backing off ends the contact; coming back is a second onset
        sim.step(-0.2, -0.2)
        assert not sim.touching and list(sim.bumpers) == [0.0, 0.0]
        for _ in range(3):
            sim.step(0.3, 0.3)
        assert sim.onsets == 2

    def test_a_contact_ends_one_centimetre_clear(self):
        """Backing off less than 1 cm and pushing again is the same contact; more is a new one."""
        sim = Simulator(world_of(wall_x(2.0), start=(1.76, 0.0, 0.0)))
        sim.step(0.5, 0.5)
        assert sim.onsets == 1
        for _ in range(5):
            sim.step(-0.08, -0.08)  # 8 mm back
            assert sim.touching
            sim.step(0.5, 0.5)
        assert sim.onsets == 1
        sim.step(-0.12, -0.12)  # 12 mm back: released
        assert not sim.touching
        sim.step(0.5, 0.5)
        assert sim.onsets == 2

    def test_oblique_slides_along_the_wall(self):
        """Heading 45° into x = 2: the motion into the wall stops, the motion along it stays."""
        sim = Simulator(world_of(wall_x(2.0), start=(0.0, 0.0, 45 * DEG)))
        steps = 80
        for _ in range(steps):
            sim.step(0.4, 0.4)
        assert sim.pose[0] == pytest.approx(2.0 - RADIUS, abs=1e-9)
        assert sim.pose[1] == pytest.approx(steps * 0.04 * math.sin(45 * DEG), rel=1e-9)
        assert sim.onsets == 1

    def test_side_and_rear_bumpers(self):
        right = Simulator(world_of(wall_x(1.0), start=(0.0, 0.0, 60 * DEG)))
        for _ in range(100):
            right.step(0.3, 0.3)
        assert list(right.bumpers) == [1.0, 0.0]
        left = Simulator(world_of(wall_x(-1.0), start=(0.0, 0.0, 120 * DEG)))
        for _ in range(100):
            left.step(0.3, 0.3)
        assert list(left.bumpers) == [0.0, 1.0]
        # reversing into a wall: no front bumper, but a contact onset all the same
        back = Simulator(world_of(wall_x(-1.0)))
        for _ in range(40):
            back.step(-0.3, -0.3)
        assert back.pose[0] == pytest.approx(-1.0 + RADIUS, abs=1e-9)
        assert list(back.bumpers) == [0.0, 0.0] and back.onsets == 1
        quad = Simulator(world_of(wall_x(-1.0)), RobotSpec(bumpers=4))
        for _ in range(40):
            quad.step(-0.3, -0.3)
        assert list(quad.bumpers) == [0.0, 0.0, 1.0, 1.0]  # rear left and rear right

    def test_inner_corner_holds(self):
        """Driving into a right-angled corner at 45° ends touching both walls."""
        sim = Simulator(world_of((2.0, -FAR, 2.0, 2.0), (-FAR, 2.0, 2.0, 2.0),
                                 start=(0.0, 0.0, 45 * DEG)))
        for _ in range(100):
            sim.step(0.5, 0.5)
        assert sim.pose[:2] == pytest.approx([2.0 - RADIUS, 2.0 - RADIUS], abs=1e-9)
        assert sim.onsets == 1

    def test_never_inside_a_wall(self):
        """A random drive through a box-strewn room never lets the disc overlap a wall."""
        rng = np.random.default_rng(3)
        segs = []
        for cx, cy in rng.uniform(-4, 4, size=(25, 2)):
            if math.hypot(cx, cy) > 1.0:
                h = 0.2
                segs += [(cx - h, cy - h, cx + h, cy - h), (cx + h, cy - h, cx + h, cy + h),
                         (cx + h, cy + h, cx - h, cy + h), (cx - h, cy + h, cx - h, cy - h)]
        segs += [(-5, -5, 5, -5), (5, -5, 5, 5), (5, 5, -5, 5), (-5, 5, -5, -5)]
        world = world_of(*segs)
        sim = Simulator(world)
        for _ in range(3000):
            left, right = rng.uniform(-0.5, 0.6, size=2)
            sim.step(left, right)
            assert world.clearance(sim.pose[0], sim.pose[1]) >= RADIUS - 1e-9
        assert sim.onsets > 0

    def test_start_inside_a_wall_is_refused(self):
        sim = Simulator(world_of(wall_x(2.0)))
        with pytest.raises(RobotError, match="inside a wall"):
            sim.reset((1.9, 0.0, 0.0))
        with pytest.raises(RobotError, match="outside the world"):
            sim.reset((FAR + 1.0, 0.0, 0.0))

    def test_state_round_trip(self):
        sim = Simulator(world_of(wall_x(2.0)))
        for _ in range(50):
            sim.step(0.3, 0.25)
        state = sim.state_dict()
        twin = Simulator(world_of(wall_x(2.0)))
        twin.load_state_dict(state)
        assert np.array_equal(twin.inputs(), sim.inputs())
        for _ in range(30):
            sim.step(0.2, 0.3)
            twin.step(0.2, 0.3)
        assert np.array_equal(twin.pose, sim.pose) and twin.onsets == sim.onsets
