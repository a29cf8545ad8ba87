"""A navigation run's champion as a controller: the simulator's path from Python, bit for bit,
and ``senmp drive`` against our own robot server over real TCP."""

from __future__ import annotations

import csv
import math
import socket
from pathlib import Path

import numpy as np
import pytest

from senmp.cli import main
from senmp.config import loads_config
from senmp.errors import RunError, SenmpError
from senmp.run import Run
from senmp.run.controller import choose_network, controller_from_run
from senmp.run.records import load_run
from senmp.tasks.navigation import NavigationTask, Simulator, load_world
from senmp.tasks.navigation.controller import (
    NavigationController,
    sample_scan,
    twist_of,
    wheels_of,
)
from senmp.tasks.navigation.robot import RADIUS, RobotError, sonar_angles
from senmp.tasks.navigation.server import RobotServer

EXAMPLES = Path(__file__).parents[2] / "examples"
THESIS = EXAMPLES / "thesis" / "navigation.xml"
STEPS = 2000


def small_navigation(configs: int = 6, time: int = 100) -> str:
    return (THESIS.read_text().replace("configs='48'", f"configs='{configs}'")
            .replace("time='200'", f"time='{time}'"))


@pytest.fixture(scope="module")
def nav_run(tmp_path_factory) -> Path:
    """Three generations of the thesis's navigation experiment, six networks each."""
    out = tmp_path_factory.mktemp("nav") / "run"
    Run(loads_config(small_navigation(), "navigation.xml").with_seed(3), out=out).run(3)
    return out


@pytest.fixture(scope="module")
def xor_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("xor") / "run"
    Run(loads_config((EXAMPLES / "thesis" / "xor.xml").read_text(), "xor.xml").with_seed(1),
        out=out).run(1)
    return out


def compiled_path(controller: NavigationController, world_name: str, steps: int) -> tuple:
    """The task's compiled turn loop driving the controller's network for ``steps`` steps."""
    record = load_run(controller.provenance["run"])
    config = record.config.with_system(time=steps)
    sim = Simulator(load_world(world_name), controller.robot)
    task = NavigationTask(config, record.spec, robot=sim)
    turns = task.drive(controller.genome[None], trace=True)
    return turns.trace[0], int(turns.onsets[0])


def python_path(controller: NavigationController, world_name: str, steps: int) -> tuple:
    sim = Simulator(load_world(world_name), controller.robot)
    controller.reset()
    path = [sim.pose[:2].copy()]
    for _ in range(steps):
        left, right = controller(sim.distances, sim.bumpers)
        sim.step(left, right)
        path.append(sim.pose[:2].copy())
    return np.array(path), sim.onsets


@pytest.mark.parametrize("world", ["corridor-turns", "corridor-obstacles"])
def test_controller_follows_the_compiled_path_bit_for_bit(nav_run, world):
    controller = controller_from_run(nav_run)
    compiled, compiled_onsets = compiled_path(controller, world, STEPS)
    path, onsets = python_path(controller, world, STEPS)
    assert path.shape == (STEPS + 1, 2)
    # the same kernels and the same step: bit for bit, and the robot really went places
    assert np.array_equal(path, compiled)
    assert onsets == compiled_onsets
    assert np.hypot(*np.ptp(path, axis=0)) > 2.0


def test_a_changed_input_mapping_would_leave_the_path(nav_run):
    """The comparison above can fail: saturating the sonars 1 % earlier changes the path."""
    controller = controller_from_run(nav_run)
    compiled, _ = compiled_path(controller, "corridor-turns", 400)
    sim = Simulator(load_world("corridor-turns"), controller.robot)
    controller.reset()
    path = [sim.pose[:2].copy()]
    for _ in range(400):
        left, right = controller(np.minimum(sim.distances * 1.01, 3.5), sim.bumpers)
        sim.step(left, right)
        path.append(sim.pose[:2].copy())
    assert not np.array_equal(np.array(path), compiled)


def test_controller_describes_the_robot(nav_run):
    controller = controller_from_run(nav_run)
    assert np.array_equal(controller.sonar_angles, sonar_angles(7))
    assert controller.sonar_angles[0] < 0 < controller.sonar_angles[-1]  # rightmost first
    assert controller.range_limit == 3.5
    assert controller.max_wheel_speed == pytest.approx(200 * 0.00254)
    record = load_run(nav_run)
    g, i, fit = choose_network(record)
    assert fit == np.nanmax(record.fitness) == controller.provenance["fitness"]
    assert (controller.provenance["generation"], controller.provenance["network"]) == (g, i)
    # a chosen generation and network
    other = controller_from_run(nav_run, generation=1, network=2)
    assert np.array_equal(other.genome, record.ensembles[0, 2])
    # +inf is no echo, as a saturated reading; the bumpers default to not pressed
    x = controller.inputs(np.full(7, np.inf))
    assert np.array_equal(x, np.r_[np.ones(7), 0.0, 0.0])
    with pytest.raises(RobotError, match="reads 7 sonar ranges, got 6"):
        controller(np.ones(6))
    with pytest.raises(RobotError, match="NaN at index 3"):
        controller(np.r_[np.ones(3), np.nan, np.ones(3)])


def test_bad_choices_are_one_line(nav_run, xor_run):
    with pytest.raises(RunError, match=r"--generation 9 is outside the run's generations 1\.\.3"):
        controller_from_run(nav_run, generation=9)
    with pytest.raises(RunError, match=r"--network 6 is outside the ensemble's networks 0\.\.5"):
        controller_from_run(nav_run, network=6)
    with pytest.raises(SenmpError, match=r"a run of <xorsystem>, not a navigation run"):
        controller_from_run(xor_run)


def test_an_exported_policy_file_drives_the_runs_path(nav_run, xor_run, tmp_path):
    """The JSON (and NPZ) file exported from the run drives the robot along the run's own
    compiled path, bit for bit: the controller of senmp drive and senmp ros-bridge given a
    FILE instead of a RUN."""
    from senmp.run.export import export

    run_controller = controller_from_run(nav_run)
    compiled, compiled_onsets = compiled_path(run_controller, "corridor-turns", STEPS)
    for suffix in (".json", ".npz"):
        path, doc = export(nav_run, tmp_path / f"nav{suffix}")
        controller = controller_from_run(path)
        assert controller.genome is None and controller.robot == run_controller.robot
        assert controller.provenance["fitness"] == run_controller.provenance["fitness"]
        assert str(path) in controller.source
        route, onsets = python_path(controller, "corridor-turns", STEPS)
        assert np.array_equal(route, compiled), suffix
        assert onsets == compiled_onsets
    with pytest.raises(SenmpError, match="a policy file is one network already"):
        controller_from_run(path, generation=1)
    xor_path, _ = export(xor_run, tmp_path / "xor.json")
    with pytest.raises(SenmpError, match=r"a policy of <xorsystem>, not of a navigation run"):
        controller_from_run(xor_path)


def test_twists_and_scans():
    assert twist_of(0.2, 0.4) == pytest.approx((0.3, 0.2 / 0.345))
    assert wheels_of(*twist_of(0.2, 0.4)) == pytest.approx((0.2, 0.4))
    # a scan of 360 beams of 1° from -180°: each sonar reads the nearest of its cone's rays,
    # measured from the rim
    from senmp.model.genome import initial_population
    from senmp.model.network import NetworkSpec
    from senmp.tasks.navigation.robot import RobotSpec

    config = loads_config(small_navigation(), "navigation.xml")
    spec = NetworkSpec.from_config(config.network)
    genome = initial_population(1, spec.n, np.random.default_rng(0))[0]
    controller = NavigationController(spec, genome, RobotSpec())
    angles = np.deg2rad(np.arange(-180, 180))
    ranges = np.full(360, 2.0)
    ranges[np.argmin(np.abs(angles - np.deg2rad(12.5)))] = 1.0  # a ray of sonar 3 (0°)
    ranges[np.argmin(np.abs(angles - np.deg2rad(67.5)))] = np.nan  # sonar 6's axis: no echo
    ranges[np.argmin(np.abs(angles + np.deg2rad(67.5)))] = 9.0  # beyond range_max
    out = sample_scan(controller, -math.pi, math.radians(1), ranges, 5.0, RADIUS)
    assert out[3] == pytest.approx(0.8)
    assert np.allclose(np.delete(out, 3), 1.8)
    assert sample_scan(controller, 0.0, math.radians(1), np.ones(10), 5.0)[0] == np.inf


# -- senmp drive -----------------------------------------------------------------------------

@pytest.fixture
def robot_server():
    server = RobotServer(load_world("corridor-turns"), "127.0.0.1", 0, idle_timeout=10,
                         read_timeout=5)
    server.start()
    yield server
    server.close()


def test_drive_follows_the_simulator_over_tcp(nav_run, robot_server, tmp_path, capsys):
    host, port = robot_server.address
    log = tmp_path / "trajectory.csv"
    rc = main(["drive", str(nav_run), "--connect", f"{host}:{port}", "--duration", "60",
               "--log", str(log)])
    out = capsys.readouterr()
    assert rc == 0, out.err
    assert "600 steps" in out.out
    rows = list(csv.DictReader(log.open()))
    assert len(rows) == 600
    assert list(rows[0])[:6] == ["step", "time_s", "wall_s", "x_m", "y_m", "heading_rad"]
    assert {"sonar0_m", "sonar6_m", "bumper0", "bumper1", "left_mps", "right_mps"} <= set(rows[0])
    assert float(rows[-1]["time_s"]) == pytest.approx(59.9)
    # the server's robot went where the controller drives the simulator in Python (the
    # protocol's JSON carries every double exactly: bit for bit)
    controller = controller_from_run(nav_run)
    path, _ = python_path(controller, "corridor-turns", 600)
    logged = np.array([[float(r["x_m"]), float(r["y_m"])] for r in rows])
    assert np.array_equal(logged, path[:600])
    sim = Simulator(load_world("corridor-turns"), controller.robot)
    controller.reset()
    left, right = controller(sim.distances, sim.bumpers)
    assert (float(rows[0]["left_mps"]), float(rows[0]["right_mps"])) == (left, right)
    assert [float(rows[0][f"sonar{i}_m"]) for i in range(7)] == list(sim.distances)
    # the run's exported file drives the server's robot the same way
    from senmp.run.export import export

    policy, _ = export(nav_run, tmp_path / "nav.json")
    fresh = RobotServer(load_world("corridor-turns"), "127.0.0.1", 0, idle_timeout=10,
                        read_timeout=5)
    fresh.start()
    try:
        host, port = fresh.address
        rc = main(["drive", str(policy), "--connect", f"{host}:{port}", "--duration", "10",
                   "--log", str(tmp_path / "file.csv")])
    finally:
        fresh.close()
    assert rc == 0, capsys.readouterr().err
    rows = list(csv.DictReader((tmp_path / "file.csv").open()))
    logged = np.array([[float(r["x_m"]), float(r["y_m"])] for r in rows])
    assert np.array_equal(logged, path[:100])


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_drive_bad_inputs_are_one_line(nav_run, xor_run, tmp_path, capsys):
    port = _free_port()
    cases = [
        (["drive", str(xor_run), "--connect", f"127.0.0.1:{port}"],
         f"senmp: {xor_run}: a run of <xorsystem>, not a navigation run (<robotserver>)"),
        (["drive", str(tmp_path / "missing"), "--connect", f"127.0.0.1:{port}"],
         "missing"),
        (["drive", str(nav_run), "--connect", f"127.0.0.1:{port}", "--wait", "0.5"],
         f"cannot reach the robot server at 127.0.0.1:{port}"),
        (["drive", str(nav_run), "--connect", "no-such-host.invalid:7020", "--wait", "0.5"],
         "cannot reach the robot server at no-such-host.invalid:7020"),
        (["drive", str(nav_run), "--connect", f"127.0.0.1:{port}", "--generation", "7"],
         "--generation 7 is outside"),
    ]
    cases.append((["drive", str(tmp_path / "missing.json"), "--connect", f"127.0.0.1:{port}"],
                  "missing.json"))
    for argv, text in cases:
        rc = main(argv)
        err = capsys.readouterr().err
        assert rc == 2, (argv, err)
        assert text in err, (argv, err)
        assert err.count("\n") == 1, err
    with pytest.raises(SystemExit) as exit_:
        main(["drive", str(nav_run), "--connect", "127.0.0.1"])
    assert exit_.value.code == 2
    assert "argument --connect: '127.0.0.1' is not HOST:PORT" in capsys.readouterr().err


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="needs /dev/full")
def test_drive_a_log_that_cannot_be_written_is_one_line(nav_run, robot_server, capsys):
    host, port = robot_server.address
    rc = main(["drive", str(nav_run), "--connect", f"{host}:{port}", "--duration", "2",
               "--log", "/dev/full"])
    err = capsys.readouterr().err.splitlines()
    assert rc == 2
    assert err[-1] == ("senmp: /dev/full: cannot write the log: No space left on device; the "
                       "robot was sent a stop")
