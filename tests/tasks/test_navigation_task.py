"""The navigation task: eq. 7.1, hand-over continuity, logs, checkpoints (thesis §7.3)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from senmp.config import loads_config
from senmp.errors import RunError
from senmp.model.genome import FEEDBACK, PHASE, SIGMA, TAU, X, Y, initial_population
from senmp.model.kernel import network_step
from senmp.model.network import NetworkSpec
from senmp.model.weights import lateral_weights
from senmp.run import Hook, Run
from senmp.tasks.base import make_task
from senmp.tasks.navigation import NavigationTask, Simulator, load_world
from senmp.tasks.navigation.robot import WHEEL_BASE, RobotSpec
from senmp.tasks.navigation.task import robot_state

THESIS = Path(__file__).parents[2] / "examples" / "thesis" / "navigation.xml"
SPEED = 200 * 0.00254  # maxspeed='200'


def config(tmp_path: Path | None = None, world: str | None = None, **system: str):
    """The thesis file with a few networks and short turns; ``system`` overrides attributes."""
    text = THESIS.read_text()
    attrs = {"time": "100", **system}
    if world is not None:
        attrs["world"] = world
    for key, value in attrs.items():
        if f"{key}='" in text.split("<senmp")[0]:
            head, rest = text.split(f"{key}='", 1)
            text = head + f"{key}='{value}'" + rest.split("'", 1)[1]
        else:
            text = text.replace("<robotserver ", f"<robotserver {key}='{value}' ", 1)
    text = text.replace("configs='48'", "configs='4'")
    return loads_config(text, "navigation-test.xml")


def with_senmp(cfg, **changes):
    return cfg.with_senmp(**changes)


def cruise_genome(spec: NetworkSpec, left: float = 1.0, right: float = 1.0) -> np.ndarray:
    """A genome whose network drives both wheels at tanh(2)·top speed (or −, with ``left`` or
    ``right`` −1), whatever it senses.

    Phases: bias and hidden neurons 0, sensory neurons π/2, outputs ±π/2; no feedback; τ = 0.
    Bias and outputs sit at the origin, the sensory neurons at (1, 0). The weight from each bias
    neuron into an output is sin(±π/2)·exp(0) = ±1; from a sensory neuron into a cruising output
    sin(0) = 0; the hidden integrate-and-fire neurons receive sin(0) = 0 from the bias and
    −exp(−20) times the (non-negative) inputs, so they never fire. Each output's action
    potential is 2·(±1) every step, its output tanh(±2).
    """
    g = np.zeros((spec.n, 6))
    g[:, SIGMA] = 0.05
    g[: spec.n_sensory, X] = 1.0
    g[: spec.n_sensory, PHASE] = math.pi / 2
    out = spec.output_slice
    g[out.start, PHASE] = math.copysign(math.pi / 2, left)
    g[out.start + 1, PHASE] = math.copysign(math.pi / 2, right)
    assert not g[:, FEEDBACK].any() and not g[:, TAU].any() and not g[:, Y].any()
    return g


def corridor_world(tmp_path: Path, goal: str = "") -> str:
    path = tmp_path / "corridor.world"
    path.write_text(f"start 1.5 1 0\npolygon 0 0 12 0 12 2 0 2\n{goal}")
    return str(path)


class TestFitness:
    def test_eq_7_1_with_hand_over_and_a_collision(self, tmp_path):
        """Four cruising networks of 100 steps in a 12 m corridor: 4.90 m, 4.90 m, then the
        wall at x = 11.8 after 0.504 m and one onset, then nothing."""
        cfg = config(world=corridor_world(tmp_path))
        spec = NetworkSpec.from_config(cfg.network)
        task = make_task(cfg, spec)
        assert isinstance(task, NavigationTask) and not task.parallel_safe
        ev = task.evaluate(np.stack([cruise_genome(spec)] * 4))
        leg = 100 * 0.1 * math.tanh(2.0) * SPEED
        third = 11.8 - (1.5 + 2 * leg)
        assert ev.extras["distance"] == pytest.approx([leg, leg, third, 0.0], abs=1e-9)
        assert list(ev.extras["onsets"]) == [0, 0, 1, 0]
        assert ev.fitness == pytest.approx([leg, leg, third / 1.2, 0.0], abs=1e-9)
        assert ev.extras["start_pose"][:, 0] == pytest.approx(
            [1.5, 1.5 + leg, 1.5 + 2 * leg, 11.8], abs=1e-9)
        m = task.metrics(ev)
        assert m["collision_free"] == 0.75 and m["mean_onsets"] == 0.25
        assert m["mean_fitness_nomad"] == pytest.approx(ev.fitness.mean() / 0.00254)

    def test_collision_penalty_attribute(self, tmp_path):
        cfg = config(world=corridor_world(tmp_path), collisionpenalty="0.5")
        spec = NetworkSpec.from_config(cfg.network)
        ev = make_task(cfg, spec).evaluate(np.stack([cruise_genome(spec)] * 3))
        assert ev.fitness[2] == pytest.approx(ev.extras["distance"][2] / 1.5)

    def test_spin_in_place_scores_nothing(self, tmp_path):
        cfg = config(world=corridor_world(tmp_path))
        spec = NetworkSpec.from_config(cfg.network)
        task = make_task(cfg, spec)
        ev = task.evaluate(cruise_genome(spec, left=-1.0)[None])
        assert ev.fitness[0] == pytest.approx(0.0, abs=1e-12)
        turned = 100 * 2 * math.tanh(2.0) * SPEED * 0.1 / WHEEL_BASE
        assert task.robot.pose[2] == pytest.approx(math.remainder(turned, 2 * math.pi))

    def test_collide_and_die_ends_the_turn(self, tmp_path):
        cfg = config(world=corridor_world(tmp_path), collideanddie="true")
        spec = NetworkSpec.from_config(cfg.network)
        ev = make_task(cfg, spec).evaluate(np.stack([cruise_genome(spec)] * 4))
        leg_steps = 100
        third_steps = math.ceil((11.8 - 1.5 - 2 * leg_steps * 0.1 * math.tanh(2) * SPEED)
                                / (0.1 * math.tanh(2) * SPEED))
        # the third turn reaches the wall after 10.3 steps: far from a whole number, so the
        # step count computed here in CPython cannot differ from the kernel's by rounding
        assert list(ev.extras["steps"]) == [100, 100, third_steps, 100]
        # the fourth network starts against the wall: no new onset, so it drives its turn
        assert list(ev.extras["onsets"]) == [0, 0, 1, 0]

    def test_goal_sends_the_robot_home(self, tmp_path):
        cfg = config(world=corridor_world(tmp_path, goal="goal 6 0 12 2\n"))
        spec = NetworkSpec.from_config(cfg.network)
        ev = make_task(cfg, spec).evaluate(np.stack([cruise_genome(spec)] * 3))
        leg = 100 * 0.1 * math.tanh(2.0) * SPEED
        assert 1.5 + leg > 6  # the first turn ends in the goal
        assert list(ev.extras["homed"]) == [1, 1, 1]
        assert ev.extras["start_pose"][:, 0] == pytest.approx([1.5] * 3)
        assert ev.fitness == pytest.approx([leg] * 3)


def reference_turns(cfg, population, sim: Simulator, v, y):
    """An independent loop: the interpreted network step, the simulator's Python interface,
    the thesis's wheel equation and eq. 7.1."""
    spec = NetworkSpec.from_config(cfg.network)
    wf, wr = lateral_weights(spec, population)
    tau = population[..., TAU]
    system = cfg.system
    out = spec.output_slice
    fitness = []
    for i in range(population.shape[0]):
        if cfg.senmp.resetactionpotential:
            v[:] = 0
            y[:] = 0
        start = sim.pose.copy()
        onsets = 0
        for _ in range(system.time):
            network_step(spec.program, wf[i], wr[i], tau[i], v, y, sim.inputs())
            o = np.clip(y[out], -1, 1)
            left, right = (o[0], o[1]) if o.size == 2 else (o[0] - o[1], o[2] - o[3])
            new = sim.step(left * SPEED, right * SPEED)
            onsets += new
            if system.collideanddie and new:
                break
        s = math.hypot(*(sim.pose[:2] - start[:2]))
        fitness.append(s / (1 + system.collisionpenalty * onsets))
        if sim.world.in_goal(*sim.pose[:2]):
            sim.reset()
    return np.array(fitness)


class TestAgainstReference:
    @pytest.mark.parametrize("world", ["corridor-turns", "corridor-obstacles", "corridor-rooms"])
    @pytest.mark.parametrize("reset", [False, True])
    def test_random_ensembles_match_the_reference(self, world, reset):
        """Compiled generations against the Python loop over the simulator — onsets included,
        so the compiled kernel's contact rules are the simulator's.

        Pose, onsets and neuron state are compared bit for bit: both sides drive them through
        the same Numba-compiled kernels (drive, sense, normalise; the interpreted and the
        specialised network step do the same operations in the same order, see
        tests/model/test_kernel.py), and the reference's own arithmetic is single IEEE
        operations. The fitness is not: the reference measures it with CPython's math.hypot,
        which differs from the C library's hypot in the kernel by an ulp on some inputs.
        """
        cfg = with_senmp(config(world=world), resetactionpotential=reset)
        spec = NetworkSpec.from_config(cfg.network)
        task = make_task(cfg, spec)
        rng = np.random.default_rng(11)
        sim = Simulator(load_world(world), RobotSpec())
        v, y = np.zeros(spec.n), np.zeros(spec.n)
        onsets = 0
        for _ in range(3):  # three generations, state carried across them
            pop = initial_population(8, spec.n, rng, lambda_=0.05)
            ev = task.evaluate(pop)
            expected = reference_turns(cfg, pop, sim, v, y)
            np.testing.assert_allclose(ev.fitness, expected, rtol=1e-14, atol=1e-15)  # hypot
            assert np.array_equal(task.robot.pose, sim.pose)
            assert np.array_equal(task.v, v) and np.array_equal(task.y, y)
            onsets += int(ev.extras["onsets"].sum())
        assert onsets == sim.onsets and onsets > 0


class TestHandOver:
    def test_one_call_equals_network_by_network(self):
        cfg = config()
        spec = NetworkSpec.from_config(cfg.network)
        pop = initial_population(4, spec.n, np.random.default_rng(5), lambda_=0.05)
        whole = make_task(cfg, spec)
        ev = whole.evaluate(pop)
        single = make_task(cfg, spec)
        parts = [single.evaluate(pop[i:i + 1]) for i in range(4)]
        assert np.array_equal(ev.fitness, np.concatenate([p.fitness for p in parts]))
        for i in range(1, 4):
            assert np.array_equal(parts[i].extras["start_pose"][0],
                                  ev.extras["start_pose"][i])
        assert np.array_equal(whole.robot.pose, single.robot.pose)
        assert np.array_equal(whole.v, single.v)

    def test_neuron_state_is_inherited_without_reset(self):
        """Without the reset, network 1's turn depends on network 0's; with it, it does not."""
        spec = NetworkSpec.from_config(config().network)
        pop = initial_population(2, spec.n, np.random.default_rng(8), lambda_=0.05)
        for reset, same in ((True, True), (False, False)):
            cfg = with_senmp(config(), resetactionpotential=reset)
            a = make_task(cfg, spec)
            a.evaluate(pop[:1])
            pose, state = a.robot.state_dict(), (a.v.copy(), a.y.copy())
            follow = a.evaluate(pop[1:]).fitness
            b = make_task(cfg, spec)  # network 1 from the same pose, neurons at rest
            b.robot.load_state_dict(pose)
            fresh = b.evaluate(pop[1:]).fitness
            assert np.any(state[0] != 0)
            assert bool(follow[0] == fresh[0]) is same

    def test_state_dict_round_trip(self):
        cfg = config()
        spec = NetworkSpec.from_config(cfg.network)
        rng = np.random.default_rng(2)
        pops = [initial_population(4, spec.n, rng, lambda_=0.05) for _ in range(2)]
        a = make_task(cfg, spec)
        a.evaluate(pops[0])
        b = make_task(cfg, spec)
        b.load_state_dict(a.state_dict())
        assert np.array_equal(a.evaluate(pops[1]).fitness, b.evaluate(pops[1]).fitness)

    def test_continue_from_another_world(self):
        cfg = config()
        spec = NetworkSpec.from_config(cfg.network)
        a = make_task(cfg, spec)
        a.evaluate(initial_population(4, spec.n, np.random.default_rng(1), lambda_=0.05))
        state = a.state_dict()
        same = make_task(cfg, spec)
        same.continue_from(state)
        assert np.array_equal(same.robot.pose, a.robot.pose)
        other = make_task(config(world="corridor-obstacles"), spec)
        other.continue_from(state)
        assert tuple(other.robot.pose) == pytest.approx(load_world("corridor-obstacles").start)
        assert np.array_equal(other.v, a.v) and np.array_equal(other.y, a.y)


class TestLogs:
    def test_node_outputs_every_step(self, tmp_path):
        cfg = with_senmp(config(world=corridor_world(tmp_path), collideanddie="true"),
                         enablenodeoutputlog=True, enablenodeactionpotentiallog=True)
        spec = NetworkSpec.from_config(cfg.network)
        ev = make_task(cfg, spec).evaluate(np.stack([cruise_genome(spec)] * 3))
        log = ev.extras["node_outputs"]
        assert log.shape == (3, 100, spec.n)
        out = spec.output_slice
        steps = ev.extras["steps"].astype(int)
        # CPython's math.tanh against the compiled kernel's C library tanh: within an ulp
        np.testing.assert_allclose(log[0, :, out], math.tanh(2.0), rtol=1e-15, atol=0)
        assert np.all(log[0, :, spec.n_sensory:spec.n_sensory + spec.n_bias] == 1.0)
        assert np.all(log[:2, :, spec.n_sensory + spec.n_bias:out.start] == 0.0)  # never fire
        assert steps[2] < 100 and np.all(np.isnan(log[2, steps[2]:]))
        assert not np.any(np.isnan(log[2, :steps[2]]))
        pot = ev.extras["action_potentials"]
        assert pot.shape == log.shape and np.all(pot[0, :, out] == 0.0)  # τ = 0

    def test_logs_reach_the_run_directory(self, tmp_path):
        cfg = with_senmp(config(), enablenodeoutputlog=True).with_epochs(2)
        run = Run(cfg, seed=3, out=tmp_path / "run")
        run.run()
        from senmp.run import load_run

        record = load_run(tmp_path / "run")
        log = record.log("node_outputs")
        assert log.shape == (2, 4, 100, record.spec.n)
        assert "collision_free" in record.generations

    def test_take_over_state_is_recorded_every_generation(self, tmp_path):
        """The neuron and robot state each generation took over is in the run directory, and
        driving a generation's ensemble again from it repeats the generation exactly and leaves
        the state the next generation took over."""
        cfg = config().with_epochs(5)
        Run(cfg, seed=4, out=tmp_path / "run").run()
        from senmp.run import load_run

        record = load_run(tmp_path / "run")
        n = record.spec.n
        v, y, robot = (record.log(k) for k in ("start_v", "start_y", "start_robot"))
        assert v.shape == (5, n) and y.shape == (5, n) and robot.shape == (5, 4 + 2)
        world = load_world(None)
        assert np.array_equal(v[0], np.zeros(n)) and np.array_equal(y[0], np.zeros(n))
        assert np.array_equal(robot[0], [*world.start, 0, 0, 0])
        cols = record.generations
        np.testing.assert_array_equal(robot[:, :3], np.c_[cols["start_x"], cols["start_y"],
                                                          cols["start_heading"]])
        spec = NetworkSpec.from_config(cfg.network)
        task = make_task(cfg, spec)
        differs = False
        for g in range(1, 5):
            task.take_over(v[g], y[g], robot[g])
            fitness = task.evaluate(np.array(record.ensembles[g])).fitness
            assert np.array_equal(fitness, record.fitness[g])
            if g < 4:
                assert np.array_equal(task.v, v[g + 1]) and np.array_equal(task.y, y[g + 1])
                assert np.array_equal(task.robot.pose, robot[g + 1, :3])
            task.take_over(np.zeros(n), np.zeros(n), robot[g])  # the same pose, neurons at rest
            differs |= not np.array_equal(task.evaluate(np.array(record.ensembles[g])).fitness,
                                          record.fitness[g])
        assert differs  # the inherited neuron state matters, so the test can tell

    def test_take_over_restores_contact_and_bumpers(self):
        """A robot state recorded against a wall: touching (no new onset while it stays) and
        the bumper reading the first network step sees."""
        cfg = config()
        spec = NetworkSpec.from_config(cfg.network)
        task = make_task(cfg, spec)
        task.robot.reset((5.0, 1.0, math.radians(60)))
        for _ in range(20):  # into the corridor's north wall, a little left of straight ahead
            task.robot.step(SPEED, SPEED)
        state = robot_state(task.robot)
        assert state[1] == pytest.approx(1.8)
        assert state[3] == 1.0 and state[4:].tolist() == [0.0, 1.0]  # front-left bumper
        other = make_task(cfg, spec)
        other.take_over(np.zeros(spec.n), np.zeros(spec.n), state)
        assert other.robot.touching and np.array_equal(other.robot.bumpers, [0.0, 1.0])
        assert np.array_equal(other.robot.inputs(), task.robot.inputs())
        with pytest.raises(RunError, match="has 5 values.*needs 6"):
            other.take_over(np.zeros(spec.n), np.zeros(spec.n), state[:5])


class TestRun:
    def test_resume_is_exact(self, tmp_path):
        cfg = config().with_epochs(4)
        straight = Run(cfg, seed=9, out=tmp_path / "a")
        straight.run()

        class Crash(Hook):
            def after_generation(self, run, result):
                if result.generation == 2:
                    raise KeyboardInterrupt

        with pytest.raises(KeyboardInterrupt):
            Run(cfg, seed=9, out=tmp_path / "b", hooks=[Crash()]).run()
        resumed = Run.resume(tmp_path / "b")
        assert resumed.generation == 2
        resumed.run()
        from senmp.run import load_run

        a, b = load_run(tmp_path / "a"), load_run(tmp_path / "b")
        assert np.array_equal(a.fitness, b.fitness)
        assert np.array_equal(a.generations["start_x"], b.generations["start_x"])
        for key in ("start_v", "start_y", "start_robot"):
            assert np.array_equal(a.log(key), b.log(key))


class TestCommandLine:
    def test_world_option_and_relative_world_files(self, tmp_path, capsys):
        from senmp.cli import main

        exp = tmp_path / "exp" / "nav.xml"
        exp.parent.mkdir()
        text = THESIS.read_text().replace("configs='48'", "configs='4'")
        exp.write_text(text.replace("time='200'", "time='20' world='lab.world'"))
        (exp.parent / "lab.world").write_text("start 1 1 0\npolygon 0 0 4 0 4 3 0 3\n")
        assert main(["run", str(exp), "--epochs", "1", "--out", str(tmp_path / "a"),
                     "--quiet"]) == 0
        saved = (tmp_path / "a" / "config.xml").read_text()
        assert f"world='{(exp.parent / 'lab.world').resolve()}'" in saved
        assert main(["run", str(exp), "--epochs", "1", "--world", "corridor-rooms",
                     "--out", str(tmp_path / "b"), "--quiet"]) == 0
        assert "world='corridor-rooms'" in (tmp_path / "b" / "config.xml").read_text()

    def test_options_on_other_systems(self, tmp_path, capsys):
        from senmp.cli import main

        xor = THESIS.parent / "xor.xml"
        for flag in (["--world", "corridor-turns"], ["--connect"]):
            assert main(["run", str(xor), *flag, "--out", str(tmp_path / "x"), "--quiet"]) != 0
            assert "applies to navigation experiments" in capsys.readouterr().err
        assert not (tmp_path / "x").exists()

    def test_bad_worlds_are_one_line_errors(self, tmp_path, capsys):
        from senmp.cli import main

        bad = tmp_path / "bad.world"
        bad.write_text("start 3.9 1 0\npolygon 0 0 4 0 4 3 0 3\n")
        for args in (["--world", str(bad)], ["--world", "nowhere"],
                     ["--world", "corridor-turns", "--connect"]):
            code = main(["run", str(THESIS), *args, "--out", str(tmp_path / "r"), "--quiet"])
            err = capsys.readouterr().err
            assert code in (1, 2)
            assert err.count("\n") == 1 and "Traceback" not in err
        assert not (tmp_path / "r").exists()
