"""The sim-to-real model, the 80 m corridor and drive_world (thesis §7.3.3)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from senmp.config import loads_config
from senmp.errors import ConfigError, RunError
from senmp.model.genome import PHASE, SIGMA, X
from senmp.model.network import NetworkSpec
from senmp.tasks.check import check_task
from senmp.tasks.navigation import NavigationTask, Simulator, drive_world, load_world
from senmp.tasks.navigation.geometry import cap_speed, delay_command, sonar_scan_specular
from senmp.tasks.navigation.realworld import summarise
from senmp.tasks.navigation.robot import RADIUS
from senmp.tasks.navigation.spec import RobotServerConfig, sim_to_real
from senmp.tasks.navigation.turns import real_parameters
from senmp.tasks.navigation.world import parse_world

ROOT = Path(__file__).parents[2]
THESIS = ROOT / "examples" / "thesis" / "navigation.xml"
REAL_WORLD = ROOT / "examples" / "navigation" / "real-world.xml"
TOP = 200 * 0.00254 * math.tanh(2.0)  # the cruising genome's wheel speed (m/s)


def config(world: str | None = None, configs: int = 4, **system: str):
    """The thesis navigation file with ``configs`` networks; ``system`` adds attributes."""
    text = THESIS.read_text().replace("configs='48'", f"configs='{configs}'")
    attrs = {"time": "100", **system} | ({"world": world} if world else {})
    for key, value in attrs.items():
        if f"{key}='" in text.split("<senmp")[0]:
            head, rest = text.split(f"{key}='", 1)
            text = head + f"{key}='{value}'" + rest.split("'", 1)[1]
        else:
            text = text.replace("<robotserver ", f"<robotserver {key}='{value}' ", 1)
    return loads_config(text, "real-test.xml")


def cruise(spec: NetworkSpec) -> np.ndarray:
    """A network driving both wheels at tanh(2)·top speed whatever it senses (the bias into
    each output weighs 1, the sensors 0, the hidden neurons never fire)."""
    g = np.zeros((spec.n, 6))
    g[:, SIGMA] = 0.05
    g[: spec.n_sensory, X] = 1.0
    g[: spec.n_sensory, PHASE] = math.pi / 2
    out = spec.output_slice
    g[out.start:out.stop, PHASE] = math.pi / 2
    return g


def box_world(tmp_path: Path, length: float = 2.5) -> str:
    """The robot at (1, 1) heading east, a wall ``length − 1.2`` m ahead of its front sonar."""
    path = tmp_path / "box.world"
    path.write_text(f"start 1 1 0\npolygon 0 0 {length} 0 {length} 2 0 2\n")
    return str(path)


def front_readings(tmp_path: Path, networks: int = 48, **system: str) -> np.ndarray:
    """The front sonar's distance (m) at every step of a robot that stands still (a speed
    limit of 1 nm/s) facing a wall 1.3 m away, as the network received it."""
    cfg = config(box_world(tmp_path), configs=networks, speedlimit="1e-9", **system)
    cfg = cfg.with_senmp(enablenodeoutputlog=True)
    spec = NetworkSpec.from_config(cfg.network)
    task = NavigationTask(cfg, spec)
    pop = np.repeat(cruise(spec)[None], networks, axis=0)
    turns = task.drive(pop, draws=task.draw(networks, np.random.default_rng(7)))
    assert turns.node_outputs is not None
    front = 3  # of 7 sonars, rightmost first: the one straight ahead
    return turns.node_outputs[:, :, front].ravel() * 3.5


class TestSonar:
    def test_without_noise_the_input_is_the_distance(self, tmp_path):
        readings = front_readings(tmp_path, networks=2)
        np.testing.assert_allclose(readings, 1.5 - RADIUS, atol=1e-6)

    def test_noise_std_measured_is_the_one_set(self, tmp_path):
        readings = front_readings(tmp_path, sonarnoise="0.05")  # 48 × 100 readings
        assert abs(readings.mean() - 1.3) < 0.004
        assert readings.std() == pytest.approx(0.05, rel=0.04)

    def test_dropout_rate_is_the_one_set(self, tmp_path):
        readings = front_readings(tmp_path, sonardropout="0.2")
        lost = np.isclose(readings, 3.5)
        assert np.all(np.isclose(readings[~lost], 1.3, atol=1e-6))
        # 4,800 readings: the binomial's standard deviation is 0.006
        assert lost.mean() == pytest.approx(0.2, abs=0.02)

    @pytest.mark.parametrize("incidence, echo", [(25.0, True), (29.0, True), (31.0, False),
                                                 (35.0, False), (60.0, False)])
    def test_specular_max_range_beyond_the_critical_angle(self, incidence, echo):
        """One ray at a wall ``incidence`` degrees from its normal, critical angle 30°: the
        distance below the critical angle, no echo (max range) beyond it."""
        world = parse_world("start 0 0 0\npolygon -1 -5 1.5 -5 1.5 5 -1 5\n")
        sim = Simulator(world)
        # the sonar on the rim at heading h looks at the wall x = 1.5 with incidence h
        heading = math.radians(incidence)
        out = np.zeros(1)
        sonar_scan_specular(0.0, 0.0, heading, sim.segs, np.arange(4), 4, np.zeros(1),
                            np.zeros(1), RADIUS, 3.5, math.cos(math.radians(30)), out)
        expected = (1.5 - RADIUS * math.cos(heading)) / math.cos(heading)
        if echo:
            assert out[0] == pytest.approx(expected, abs=1e-9)
        else:
            assert expected < 3.5 and out[0] == 3.5

    def test_a_cone_echoes_while_one_of_its_rays_is_within_the_angle(self):
        """The ±12.5° cone at 40° from the normal, critical 30°: the ray at 27.5° echoes."""
        world = parse_world("start 0 0 0\npolygon -1 -5 1.5 -5 1.5 5 -1 5\n")
        sim = Simulator(world)
        out = np.zeros(1)
        a = math.radians(40)
        sonar_scan_specular(0.0, 0.0, a, sim.segs, np.arange(4), 4, np.zeros(1), sim.offsets,
                            RADIUS, 3.5, math.cos(math.radians(30)), out)
        ray = a - math.radians(12.5)
        sx = RADIUS * math.cos(a)
        assert out[0] == pytest.approx((1.5 - sx) / math.cos(ray), abs=1e-9)
        sonar_scan_specular(0.0, 0.0, a, sim.segs, np.arange(4), 4, np.zeros(1), sim.offsets,
                            RADIUS, 3.5, math.cos(math.radians(25)), out)
        assert out[0] == 3.5

    def test_specular_reflection_in_the_compiled_turn(self, tmp_path):
        """A wall straight ahead always echoes; the same wall seen 45° off the normal does not
        with a critical angle of 20°."""
        readings = front_readings(tmp_path, networks=2, sonarcriticalangle="20")
        np.testing.assert_allclose(readings, 1.3, atol=1e-6)
        path = tmp_path / "slant.world"
        path.write_text("start 1 1 45\npolygon 0 0 2.5 0 2.5 2 0 2\n")
        cfg = config(str(path), configs=2, speedlimit="1e-9", sonarcriticalangle="20")
        cfg = cfg.with_senmp(enablenodeoutputlog=True)
        spec = NetworkSpec.from_config(cfg.network)
        turns = NavigationTask(cfg, spec).drive(cruise(spec)[None])
        assert turns.node_outputs is not None
        assert np.all(turns.node_outputs[0, :, 3] == 1.0)  # no echo: the saturated input


class TestMotion:
    def test_latency_delays_a_command_by_exactly_k_periods(self):
        pending = np.zeros((3, 2))
        obeyed = [delay_command(pending, float(c), -float(c)) for c in range(1, 8)]
        assert obeyed == [(0.0, 0.0)] * 3 + [(c, -c) for c in (1.0, 2.0, 3.0, 4.0)]
        assert delay_command(np.zeros((0, 2)), 5.0, 6.0) == (5.0, 6.0)

    @pytest.mark.parametrize("k", [1, 3])
    def test_latency_in_the_drive(self, k):
        cfg = config()
        spec = NetworkSpec.from_config(cfg.network)
        now = drive_world(cfg, cruise(spec), seconds=2.0)
        late = drive_world(cfg.with_system(commandlatency=k), cruise(spec), seconds=2.0)
        start = np.array(load_world().start[:2])
        assert not np.allclose(now.trajectory[1], start)
        np.testing.assert_array_equal(late.trajectory[:k + 1], np.tile(start, (k + 1, 1)))
        np.testing.assert_array_equal(late.trajectory[k + 1:], now.trajectory[1:-k])

    def test_the_speed_cap_holds(self):
        cfg = config()
        spec = NetworkSpec.from_config(cfg.network)
        free = drive_world(cfg, cruise(spec), seconds=5.0)
        capped = drive_world(cfg.with_system(speedlimit=0.3), cruise(spec), seconds=5.0)
        free_steps = np.hypot(*np.diff(free.trajectory, axis=0).T)
        steps = np.hypot(*np.diff(capped.trajectory, axis=0).T)
        assert free_steps.max() == pytest.approx(TOP * 0.1, rel=1e-6)
        assert steps.max() <= 0.3 * 0.1 + 1e-12
        assert steps.max() == pytest.approx(0.03, rel=1e-6)

    def test_the_cap_keeps_the_curvature(self):
        assert cap_speed(0.5, 0.25, 0.3) == pytest.approx((0.3, 0.15))
        assert cap_speed(-0.6, 0.2, 0.3) == pytest.approx((-0.3, 0.1))
        assert cap_speed(0.2, 0.1, 0.3) == (0.2, 0.1)
        assert cap_speed(0.5, 0.5, 0.0) == (0.5, 0.5)

    def test_the_sensor_period_is_the_control_step(self):
        cfg = config()
        spec = NetworkSpec.from_config(cfg.network)
        slow = drive_world(cfg.with_system(sensorperiod=0.25), cruise(spec), seconds=2.0)
        assert slow.trajectory.shape == (9, 2) and slow.period == 0.25
        step = np.hypot(*np.diff(slow.trajectory, axis=0).T)
        np.testing.assert_allclose(step, TOP * 0.25, rtol=1e-9)


class TestModel:
    def test_defaults_are_off_and_draw_nothing(self):
        cfg = config()
        assert sim_to_real(cfg.system) == []
        np.testing.assert_array_equal(NavigationTask(cfg, NetworkSpec.from_config(
            cfg.network)).real, real_parameters())
        assert real_parameters()[2] == 0.0  # no specular reflection at 90°
        rng = np.random.default_rng(3)
        before = rng.bit_generator.state
        task = NavigationTask(cfg, NetworkSpec.from_config(cfg.network))
        assert task.draw(4, rng) is None and rng.bit_generator.state == before

    def test_noise_is_reproducible_and_from_the_generator(self):
        cfg = config(sonarnoise="0.05", sonardropout="0.1", commandlatency="2")
        spec = NetworkSpec.from_config(cfg.network)
        pop = np.random.default_rng(1).random((4, spec.n, 6))

        def fitness(seed):
            task = NavigationTask(cfg, spec)
            return task.evaluate(pop, task.draw(4, np.random.default_rng(seed))).fitness

        np.testing.assert_array_equal(fitness(5), fitness(5))
        assert not np.array_equal(fitness(5), fitness(6))
        with pytest.raises(RunError, match="random numbers of the task.s draw"):
            NavigationTask(cfg, spec).drive(pop)

    def test_check_task_passes_with_the_model_on(self):
        """Draws from the generator alone, exact restore (the pending commands included)."""
        check_task(config(sonarnoise="0.03", sonardropout="0.05", sonarcriticalangle="50",
                          commandlatency="2", speedlimit="0.3", sensorperiod="0.15"))

    def test_pending_commands_are_in_the_checkpoint(self):
        cfg = config(commandlatency="2")
        spec = NetworkSpec.from_config(cfg.network)
        task = NavigationTask(cfg, spec)
        task.evaluate(np.repeat(cruise(spec)[None], 4, axis=0), None)
        state = task.state_dict()
        np.testing.assert_allclose(state["pending"], TOP)
        fresh = NavigationTask(cfg, spec)
        fresh.load_state_dict(state)
        np.testing.assert_array_equal(fresh.pending, task.pending)
        assert "pending" not in NavigationTask(config(), spec).state_dict()

    def test_a_run_with_the_model_resumes_exactly(self, tmp_path):
        """Noise from each generation's generator, the pending commands in the checkpoint."""
        from senmp.run import Hook, Run, load_run

        cfg = config(sonarnoise="0.03", sonardropout="0.05", sonarcriticalangle="50",
                     commandlatency="3", speedlimit="0.3").with_epochs(4)
        Run(cfg, seed=9, out=tmp_path / "a", workers=1).run()

        class Crash(Hook):
            def after_generation(self, run, result):
                if result.generation == 2:
                    raise KeyboardInterrupt

        with pytest.raises(KeyboardInterrupt):
            Run(cfg, seed=9, out=tmp_path / "b", workers=1, hooks=[Crash()]).run()
        Run.resume(tmp_path / "b").run()
        a, b = load_run(tmp_path / "a"), load_run(tmp_path / "b")
        np.testing.assert_array_equal(a.fitness, b.fitness)
        assert np.array_equal(a.log("start_robot"), b.log("start_robot"))
        other = Run(cfg, seed=10, out=tmp_path / "c", workers=1)
        other.run()
        assert not np.array_equal(load_run(tmp_path / "c").fitness, a.fitness)
        Run(cfg, seed=9, out=tmp_path / "d", workers=2).run()  # one process or many: the same
        np.testing.assert_array_equal(load_run(tmp_path / "d").fitness, a.fitness)

    def test_an_exported_controller_says_what_the_model_was(self):
        from senmp.tasks.navigation.task import controller_io

        cfg = config(sensorperiod="0.2", speedlimit="0.3")
        spec = NetworkSpec.from_config(cfg.network)
        io = controller_io(cfg, spec)
        assert io.environment["control_period_s"] == 0.2
        assert io.environment["sim_to_real"] == {"sensorperiod": 0.2, "speedlimit": 0.3}
        assert "one step per 0.2 s" in io.description
        plain = controller_io(config(), spec)
        assert "sim_to_real" not in plain.environment
        assert plain.environment["control_period_s"] == 0.1

    @pytest.mark.parametrize("attribute, value, allowed", [
        ("sonardropout", "1.5", "allowed: a number >= 0 and <= 1"),
        ("sonarnoise", "-0.1", "allowed: a number >= 0 and <= 1"),
        ("sonarcriticalangle", "0", "allowed: a number > 0 and <= 90"),
        ("sensorperiod", "0.001", "allowed: a number >= 0.01 and <= 2"),
        ("commandlatency", "1.5", "allowed: an integer >= 0 and <= 50"),
        ("speedlimit", "fast", "allowed: a number >= 0 and <= 10"),
    ])
    def test_bad_values_are_one_line_errors(self, attribute, value, allowed):
        with pytest.raises(ConfigError) as err:
            config(**{attribute: value})
        message = str(err.value)
        assert "\n" not in message and message.startswith("real-test.xml:2:")
        assert attribute in message and allowed in message

    def test_not_with_a_robot_server(self):
        with pytest.raises(ConfigError) as err:
            config(connect="true", speedlimit="0.3")
        message = str(err.value)
        assert "\n" not in message and "speedlimit" in message and "connect='false'" in message

    def test_declared_once_with_defaults(self):
        defaults = RobotServerConfig()
        assert (defaults.sonarnoise, defaults.sonardropout, defaults.sonarcriticalangle,
                defaults.sensorperiod, defaults.commandlatency, defaults.speedlimit) == (
                    0.0, 0.0, 90.0, 0.1, 0, 0.0)


class TestCorridor80:
    def test_the_world(self):
        w = load_world("corridor-80m")
        x0, _, x1, _ = w.bounds
        assert (x0, x1) == (0.0, 80.0)
        names = [name for name, _ in w.openings]
        assert {"elevators", "stairs", "door-left-end"} <= set(names)
        assert len(names) == len(set(names)) == 12
        assert w.goal is not None and w.in_goal(79.5, 1.2) and not w.in_goal(70, 1.2)
        left_end = dict(w.openings)["door-left-end"]
        assert left_end[1] == left_end[3] == 2.4  # on the left (north) wall, near the end
        assert 78 < left_end[0] < left_end[2] < 80

    def test_a_straight_drive_down_the_middle_meets_only_the_closed_door(self):
        sim = Simulator(load_world("corridor-80m"))
        onsets = [sim.step(0.3, 0.3) for _ in range(2700)]  # 81 m at 0.3 m/s
        assert sim.pose[0] == pytest.approx(80 - RADIUS) and sim.pose[1] == pytest.approx(1.2)
        first = next(t for t, n in enumerate(onsets) if n)
        assert first * 0.03 == pytest.approx(80 - RADIUS - 1.0, abs=0.04)
        assert sum(onsets) == 1

    def test_which_opening_it_took(self):
        w = load_world("corridor-80m")
        # along the corridor, into the last left door, and on into the room
        path = np.array([[1.0, 1.2], [40, 1.2], [79.2, 1.2], [79.25, 2.0], [79.25, 3.0],
                         [79.0, 4.0]])
        r = summarise(w, path, 0.1, np.array([0, 1, 0, 0, 2]))
        assert r.opening == r.ended_behind == "door-left-end"
        assert r.reached_goal and r.goal_time == pytest.approx(0.2)
        assert (r.collisions, r.collisions_before_goal, r.seconds) == (3, 1, 0.5)
        np.testing.assert_array_equal(r.collision_points, path[[2, 5, 5]])
        assert r.distance == pytest.approx(78.25)
        assert [(name, away) for _, name, away in r.crossings] == [("door-left-end", True)]
        # into the elevator hall and back out: taken, but not where it ended
        path = np.array([[1.0, 1.2], [25.5, 1.2], [25.5, 4.0], [25.6, 1.5], [30, 1.2]])
        r = summarise(w, path, 0.1, np.zeros(4, dtype=int))
        assert r.opening == "elevators" and r.ended_behind is None and not r.reached_goal
        assert r.collisions_before_goal is None
        assert [away for _, _, away in r.crossings] == [True, False]

    def test_named_doors_and_a_fifth_number(self):
        w = parse_world("start 1 1 0\npolygon 0 0 4 0 4 2 0 2\npolygon 0 0 4 0 4 -2 0 -2\n"
                        "door 1 0 2 0 front\ndoor 2.5 0 3 0\n")
        assert w.openings == (("front", (1.0, 0.0, 2.0, 0.0)), ("door-5", (2.5, 0.0, 3.0, 0.0)))
        with pytest.raises(Exception, match="door takes x0 y0 x1 y1 \\[name\\], got 5"):
            parse_world("start 1 1 0\npolygon 0 0 4 0 4 2 0 2\ndoor 1 0 2 0 7\n")


class TestDriveWorld:
    def test_the_example_drives_reproducibly(self):
        """The example file's model, a random network, one minute: the same generator gives
        the same journey, another generator another, the ideal simulator a third."""
        from senmp.config import load_config

        cfg = load_config(REAL_WORLD)
        assert sim_to_real(cfg.system) == ["sonarnoise", "sonardropout", "sonarcriticalangle",
                                           "commandlatency", "speedlimit"]
        spec = NetworkSpec.from_config(cfg.network)
        genome = np.random.default_rng(11).random((spec.n, 6))
        a = drive_world(cfg, genome, seconds=60, rng=np.random.default_rng(1))
        b = drive_world(cfg, genome, seconds=60, rng=np.random.default_rng(1))
        c = drive_world(cfg, genome, seconds=60, rng=np.random.default_rng(2))
        assert a.world == "corridor-80m" and a.trajectory.shape == (601, 2)
        np.testing.assert_array_equal(a.trajectory, b.trajectory)
        assert not np.array_equal(a.trajectory, c.trajectory)
        assert np.hypot(*np.diff(a.trajectory, axis=0).T).max() <= 0.03 + 1e-12

    def test_an_ensemble_takes_turns(self):
        cfg = config()
        spec = NetworkSpec.from_config(cfg.network)
        pop = np.repeat(cruise(spec)[None], 3, axis=0)
        one = drive_world(cfg, pop[0], world="corridor-s", seconds=25.0)
        turns = drive_world(cfg, pop, world="corridor-s", seconds=25.0)
        # the same network three times over: the same journey in turns of 100 steps
        np.testing.assert_array_equal(one.trajectory, turns.trajectory)

    @pytest.mark.parametrize("reset", [False, True])
    def test_step_by_step_is_the_turn_loop(self, reset):
        """drive_world steps the compiled turn loop one step at a time: the journey of one
        call of ``time`` steps, the neurons reset (``resetactionpotential``) only at its start."""
        cfg = config(sonarcriticalangle="40", commandlatency="2").with_senmp(
            resetactionpotential=reset)
        spec = NetworkSpec.from_config(cfg.network)
        genome = np.random.default_rng(4).random((spec.n, 6))
        task = NavigationTask(cfg, spec)
        once = task.drive(genome[None], trace=True, steps=300, home=False)
        assert once.trace is not None and once.onsets[0] > 0
        journey = drive_world(cfg, genome, seconds=30.0)
        np.testing.assert_array_equal(journey.trajectory, once.trace[0])
        assert journey.collisions == once.onsets[0]

    def test_a_controller_of_a_run_drives_as_its_genome(self, tmp_path):
        from senmp.run import Run, load_run
        from senmp.run.controller import controller_from_run

        cfg = config(time="50").with_epochs(2)
        Run(cfg, seed=3, out=tmp_path / "run", workers=1).run()
        record = load_run(tmp_path / "run")
        controller = controller_from_run(tmp_path / "run", generation=2)
        genome = record.ensembles[1][int(np.argmax(record.fitness[1]))]
        a = drive_world(record.config, controller, world="corridor-80m", seconds=20)
        b = drive_world(record.config, genome, world="corridor-80m", seconds=20)
        np.testing.assert_array_equal(a.trajectory, b.trajectory)

    def test_bad_genome(self):
        cfg = config()
        with pytest.raises(Exception, match="does not fit this network"):
            drive_world(cfg, np.zeros((3, 6)))
