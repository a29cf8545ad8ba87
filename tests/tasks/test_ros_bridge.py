"""``senmp ros-bridge`` against a real ROS 1 master and a simulated Super Scout node (no mocks).

Each test starts ``rosmaster --core`` on a free loopback port of its own, the simulated robot
(tests/tasks/ros_scout.py: the simulator publishing one Range per sonar and stepping on each
Twist, in lockstep) and the bridge, each in its own process.
"""

from __future__ import annotations

import importlib.util
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from senmp.config import loads_config
from senmp.run import Run
from senmp.run.controller import controller_from_run
from senmp.tasks.navigation import Simulator, load_world
from senmp.tasks.navigation.controller import twist_of, wheels_of
from senmp.tasks.navigation.robot import RADIUS
from senmp.tasks.navigation.ros1 import INSTALL, check_master, debian_path

ROOT = Path(__file__).parents[2]
SCOUT = Path(__file__).with_name("ros_scout.py")
THESIS = ROOT / "examples" / "thesis" / "navigation.xml"
TOPICS = ",".join(f"/scout/sonar{i}" for i in range(7))
STEPS = 600


def ros_installed() -> bool:
    extra = debian_path()
    return bool(shutil.which("rosmaster")) and (
        importlib.util.find_spec("rospy") is not None
        or (extra is not None and (extra / "rospy").is_dir()))


needs_ros = pytest.mark.skipif(not ros_installed(),
                               reason=f"ROS 1 is not installed ({INSTALL})")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _env(tmp_path: Path, port: int) -> dict[str, str]:
    env = dict(os.environ, ROS_MASTER_URI=f"http://127.0.0.1:{port}", ROS_IP="127.0.0.1",
               ROS_HOME=str(tmp_path / "ros"), ROS_LOG_DIR=str(tmp_path / "ros" / "log"),
               PYTHONPATH=os.pathsep.join([str(ROOT / "src"),
                                           *filter(None, [os.environ.get("PYTHONPATH")])]))
    env.pop("ROS_HOSTNAME", None)
    return env


@pytest.fixture
def master(tmp_path):
    """A real ROS master on a free loopback port; the environment that points at it."""
    port = _free_port()
    env = _env(tmp_path, port)
    proc = subprocess.Popen(["rosmaster", "--core", "-p", str(port)], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 20
    while True:
        try:
            check_master(env["ROS_MASTER_URI"], 1.0)
            break
        except Exception:
            if time.monotonic() > deadline or proc.poll() is not None:
                proc.kill()
                pytest.fail("rosmaster did not come up")
            time.sleep(0.1)
    yield env
    proc.send_signal(signal.SIGINT)
    try:
        proc.wait(10)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


@pytest.fixture(scope="module")
def nav_run(tmp_path_factory) -> Path:
    text = (THESIS.read_text().replace("configs='48'", "configs='6'")
            .replace("time='200'", "time='100'"))
    out = tmp_path_factory.mktemp("nav") / "run"
    Run(loads_config(text, "navigation.xml").with_seed(3), out=out).run(3)
    return out


def _start(tmp_path: Path, env: dict[str, str], nav_run: Path, steps: int, linger: float,
           timeout: float, scan: bool = False) -> tuple[subprocess.Popen, subprocess.Popen, Path]:
    out = tmp_path / "scout.json"
    scout = subprocess.Popen([sys.executable, str(SCOUT), "--steps", str(steps), "--linger",
                              str(linger), "--out", str(out), *(["--scan"] if scan else [])],
                             env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    source = ["--scan", "/scout/scan"] if scan else ["--ranges", TOPICS]
    bridge = subprocess.Popen([sys.executable, "-m", "senmp.cli", "ros-bridge", str(nav_run),
                               *source, "--cmd-vel", "/scout/cmd_vel", "--timeout",
                               str(timeout)], env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True)
    return scout, bridge, out


def _stop(bridge: subprocess.Popen, sig: int = signal.SIGINT) -> tuple[int, str]:
    bridge.send_signal(sig)
    try:
        _, err = bridge.communicate(timeout=20)
    except subprocess.TimeoutExpired:
        bridge.kill()
        _, err = bridge.communicate()
    return bridge.returncode, err


def reference_path(nav_run: Path, steps: int, ros: bool, scan: bool = False) -> np.ndarray:
    """The Python controller of ``senmp drive`` in the simulator; with ``ros``, through what the
    ROS messages carry: ranges as float32 (``sensor_msgs/Range.range``; with ``scan``, the
    range plus the robot's radius as a float32 beam, the radius taken off again), no bumpers
    (the bridge reads none), wheel speeds as a twist and back."""
    controller = controller_from_run(nav_run)
    sim = Simulator(load_world("corridor-turns"), controller.robot)
    controller.reset()
    poses = [sim.pose.copy()]
    for _ in range(steps):
        if ros and scan:
            beams = (sim.distances + RADIUS).astype(np.float32).astype(np.float64)
            ranges = np.maximum(beams - RADIUS, 0.0)
            ranges[ranges >= controller.range_limit] = np.inf
            left, right = wheels_of(*twist_of(*controller(ranges)))
        elif ros:
            ranges = sim.distances.astype(np.float32).astype(np.float64)
            left, right = wheels_of(*twist_of(*controller(ranges)))
        else:
            left, right = controller(sim.distances, sim.bumpers)
        sim.step(left, right)
        poses.append(sim.pose.copy())
    return np.array(poses)


@needs_ros
@pytest.mark.parametrize("exported", [False, True], ids=["run", "policy-file"])
def test_bridge_drives_the_simulated_scout_along_the_controllers_path(master, nav_run, tmp_path,
                                                                     exported):
    """The bridge given the run, or the policy file exported from it, drives the scout along
    the path of the run's controller."""
    source = nav_run
    if exported:
        from senmp.run.export import export

        source, _ = export(nav_run, tmp_path / "nav.json")
    scout, bridge, out = _start(tmp_path, master, source, STEPS, 0.0, 30.0)
    try:
        _, scout_err = scout.communicate(timeout=120)
    finally:
        rc, err = _stop(bridge)
        if scout.poll() is None:
            scout.kill()
    assert scout.returncode == 0, scout_err
    assert rc == 130, err
    assert err.splitlines()[-1] == (f"senmp: interrupted; the robot was sent a zero twist "
                                    f"after {STEPS} steps")
    data = json.loads(out.read_text())
    poses = np.array(data["poses"])
    assert poses.shape == (STEPS + 1, 3)
    assert np.hypot(*np.ptp(poses[:, :2], axis=0)) > 2.0  # it went places
    # through ROS exactly as the Python controller fed what the messages carry: bit for bit
    assert np.array_equal(poses, reference_path(nav_run, STEPS, ros=True))
    # and within a millimetre of the controller fed the simulator's doubles (``senmp drive``'s
    # path): float32 ranges and the twist's round trip part them by 4.8e-8 m after 300 steps,
    # 3.7e-4 m after 600 (the recurrent network amplifies it); no contact on the way
    assert data["onsets"] == 0
    plain = reference_path(nav_run, STEPS, ros=False)
    assert 0 < np.abs(poses[:, :2] - plain[:, :2]).max() < 1e-3


@needs_ros
def test_bridge_reads_a_laser_scan_at_the_sonars_angles(master, nav_run, tmp_path):
    """One LaserScan whose beams along each sonar's cone rays carry that sonar's reading (from
    the robot's centre): the bridge samples it back into the sonars, and drives the path."""
    steps = 300
    scout, bridge, out = _start(tmp_path, master, nav_run, steps, 0.0, 30.0, scan=True)
    try:
        _, scout_err = scout.communicate(timeout=120)
    finally:
        rc, err = _stop(bridge)
        if scout.poll() is None:
            scout.kill()
    assert scout.returncode == 0, scout_err
    assert rc == 130, err
    poses = np.array(json.loads(out.read_text())["poses"])
    assert np.hypot(*np.ptp(poses[:, :2], axis=0)) > 1.0
    assert np.array_equal(poses, reference_path(nav_run, steps, ros=True, scan=True))


@needs_ros
def test_bridge_stops_the_robot_when_the_ranges_stop_and_on_exit(master, nav_run, tmp_path):
    timeout = 0.5
    scout, bridge, out = _start(tmp_path, master, nav_run, 30, 4.0, timeout)
    try:
        assert scout.stdout is not None
        line = scout.stdout.readline()  # "silent": the scout published its last ranges
        assert line.strip() == "silent", scout.stderr.read() if scout.stderr else ""
        time.sleep(2.0)
        rc, err = _stop(bridge, signal.SIGTERM)
        _, scout_err = scout.communicate(timeout=30)
    finally:
        if bridge.poll() is None:
            bridge.kill()
        if scout.poll() is None:
            scout.kill()
    assert scout.returncode == 0, scout_err
    assert rc == 143, err
    assert "no readings for 0.5 s: robot stopped" in err
    data = json.loads(out.read_text())
    assert any(a != [0.0, 0.0] for a in data["answers"])  # it drove before
    after = data["after"]
    # the watchdog's stop within the timeout (and its period of checking), then nothing until
    # the bridge's own zero twist on SIGTERM
    assert len(after) == 2, after
    (t_stop, *stop), (t_exit, *last) = after
    assert stop == [0.0, 0.0] and last == [0.0, 0.0]
    assert timeout <= t_stop < timeout + 0.5
    assert t_exit > 2.0


@needs_ros
def test_no_master_is_one_line(nav_run, tmp_path):
    env = _env(tmp_path, _free_port())
    proc = subprocess.run([sys.executable, "-m", "senmp.cli", "ros-bridge", str(nav_run),
                           "--scan", "/scan", "--cmd-vel", "/cmd_vel"], env=env,
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count("\n") == 1, proc.stderr
    assert proc.stderr.startswith(f"senmp: no ROS master at {env['ROS_MASTER_URI']} "
                                  "(ROS_MASTER_URI): "), proc.stderr


def test_without_ros_the_command_says_what_to_install(nav_run, tmp_path):
    code = ("import sys, pathlib\n"
            "sys.modules['rospy'] = None  # as if not installed\n"
            "from senmp.tasks.navigation import ros1\n"
            "ros1.DEBIAN_DIST_PACKAGES = pathlib.Path(sys.argv[1])\n"
            "from senmp.cli import main\n"
            "sys.exit(main(['ros-bridge', sys.argv[2], '--scan', '/scan', '--cmd-vel', "
            "'/cmd_vel']))\n")
    proc = subprocess.run([sys.executable, "-c", code, str(tmp_path / "none"), str(nav_run)],
                          env=_env(tmp_path, _free_port()), capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr == (f"senmp: ROS 1 is not installed for this Python: {INSTALL} "
                           "(Debian), or a ROS environment's setup.bash; docs/ros.md\n")


@needs_ros
def test_bad_ranges_are_one_line(nav_run, tmp_path):
    proc = subprocess.run([sys.executable, "-m", "senmp.cli", "ros-bridge", str(nav_run),
                           "--ranges", "/a,/b", "--cmd-vel", "/c"],
                          env=_env(tmp_path, _free_port()), capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr == ("senmp: --ranges names 2 topics, the network reads 7 sonars "
                           "(rightmost first)\n")
    proc = subprocess.run([sys.executable, "-m", "senmp.cli", "ros-bridge", str(nav_run),
                           "--scan", "/scan", "--cmd-vel", "cmd vel"],
                          env=_env(tmp_path, _free_port()), capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr == ("senmp: --cmd-vel: 'cmd vel' is not a ROS topic name (letters, "
                           "digits, '_' and '/', not starting with a digit)\n")


def test_bridge_steps_once_per_complete_reading_and_stops_on_silence(nav_run):
    """The middleware-free part of the node: one twist per full set of sonars, the stop once a
    source falls silent after the first command, readings by REP 117."""
    from senmp.tasks.navigation.bridge import STOP, Bridge, range_reading

    controller = controller_from_run(nav_run)
    bridge = Bridge(controller, 7, timeout=0.5)
    assert bridge.on_watchdog(10.0) is None  # nothing commanded yet: nothing to stop
    twists = [bridge.on_range(i, 1.0 + i / 10, 3.5, 0.0) for i in range(7)]
    assert twists[:6] == [None] * 6 and twists[6] is not None
    assert bridge.on_range(3, 1.0, 3.5, 0.1) is None  # a new set begins
    for i in (0, 1, 2, 4, 5):
        assert bridge.on_range(i, 1.0, 3.5, 0.1) is None
    assert bridge.on_watchdog(0.55) == STOP  # sonar 6 read last at 0.0
    assert bridge.on_watchdog(0.6) is None  # once
    assert bridge.on_range(6, 1.0, 3.5, 0.7) is not None  # readings back: steps again
    assert bridge.steps == 2 and not bridge.stopped
    bridge.close()
    assert bridge.on_range(0, 1.0, 3.5, 0.8) is None and bridge.on_watchdog(9.0) is None
    assert range_reading(float("inf"), 3.5) == float("inf")
    assert range_reading(float("nan"), 3.5) == float("inf")
    assert range_reading(4.0, 3.5) == float("inf")
    assert range_reading(float("-inf"), 3.5) == 0.0
    assert range_reading(1.25, 3.5) == 1.25
    # the commands are the controller's, as a twist
    controller.reset()
    expected = twist_of(*controller(np.array([1.0 + i / 10 for i in range(7)])))
    assert twists[6] == expected


def test_a_timed_bridge_steps_on_the_latest_readings(nav_run):
    from senmp.tasks.navigation.bridge import Bridge

    controller = controller_from_run(nav_run)
    bridge = Bridge(controller, 0, timeout=0.5, timed=True)
    assert bridge.on_timer(0.0) is None  # no scan yet
    scan = np.full(360, 2.2)
    assert bridge.on_scan(-np.pi, np.deg2rad(1), scan, 10.0, 0.0) is None  # stored only
    first = bridge.on_timer(0.1)
    second = bridge.on_timer(0.2)  # the same readings again: the network steps on
    assert first is not None and second is not None and bridge.steps == 2
    controller.reset()
    assert first == twist_of(*controller(np.full(7, 2.0)))
    assert second == twist_of(*controller(np.full(7, 2.0)))
    assert bridge.on_timer(0.6) is None  # stale readings drive nothing
