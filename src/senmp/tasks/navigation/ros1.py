"""``senmp ros-bridge``'s ROS 1 node: every line of senmp that knows ROS (docs/ros.md).

It subscribes to the sonars (``sensor_msgs/Range`` per sonar, or one ``sensor_msgs/LaserScan``)
and publishes ``geometry_msgs/Twist``; what it does with them is :class:`~.bridge.Bridge`'s,
which knows no ROS, so a ROS 2 node is :func:`run_bridge` written with ``rclpy``.

Debian's ROS 1 packages (``apt-get install ros-base python3-rospy python3-sensor-msgs
python3-geometry-msgs``) install ``rospy`` for Debian's own Python, in
``/usr/lib/python3/dist-packages``. When ``rospy`` is not importable and that directory exists
for this Python's version, :func:`import_ros` appends it to ``sys.path`` — after every other
entry, so no package of this environment is shadowed by Debian's — and imports again.
"""

from __future__ import annotations

import http.client
import importlib
import os
import sys
import time
import xmlrpc.client
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from senmp import interrupts
from senmp.errors import SenmpError
from senmp.tasks.navigation.bridge import STOP, Bridge, Twist
from senmp.tasks.navigation.controller import NavigationController

DEBIAN_DIST_PACKAGES = Path("/usr/lib/python3/dist-packages")
INSTALL = ("apt-get install ros-base python3-rospy python3-sensor-msgs "
           "python3-geometry-msgs")
DEFAULT_MASTER = "http://localhost:11311"
MASTER_TIMEOUT = 2.0  # seconds to wait for the master's answer
NODE_NAME = "senmp_ros_bridge"
LOOP_PERIOD = 0.01  # seconds between two looks at the watchdog and the timer


class RosUnavailable(SenmpError):
    """ROS 1's Python packages cannot be imported: what to install, in one line."""


def debian_path() -> Path | None:
    """Debian's ``dist-packages`` if it holds packages for this Python (its minor version is
    Debian's: ``/usr/lib/python3.X`` exists), else None."""
    version = f"python{sys.version_info.major}.{sys.version_info.minor}"
    if DEBIAN_DIST_PACKAGES.is_dir() and (Path("/usr/lib") / version).is_dir():
        return DEBIAN_DIST_PACKAGES
    return None


def import_ros() -> tuple[ModuleType, ModuleType, ModuleType]:
    """``rospy``, ``sensor_msgs.msg`` and ``geometry_msgs.msg``, from this environment or
    Debian's ``dist-packages`` (see the module); :class:`RosUnavailable` naming the packages
    to install otherwise."""
    try:
        return _import()
    except ImportError:
        extra = debian_path()
        if extra is None or str(extra) in sys.path:
            raise RosUnavailable(f"ROS 1 is not installed for this Python: {INSTALL} "
                                 f"(Debian), or a ROS environment's setup.bash; "
                                 f"docs/ros.md") from None
        sys.path.append(str(extra))
    try:
        return _import()
    except ImportError as exc:
        raise RosUnavailable(f"ROS 1 does not import from {extra} ({exc}): {INSTALL}; "
                             "docs/ros.md") from None


def _import() -> tuple[ModuleType, ModuleType, ModuleType]:
    return (importlib.import_module("rospy"), importlib.import_module("sensor_msgs.msg"),
            importlib.import_module("geometry_msgs.msg"))


def master_uri() -> str:
    """The master this node registers with: ``ROS_MASTER_URI``, else ROS's default."""
    return os.environ.get("ROS_MASTER_URI", "").strip() or DEFAULT_MASTER


class _Transport(xmlrpc.client.Transport):
    def __init__(self, timeout: float) -> None:
        super().__init__()
        self.timeout = timeout

    def make_connection(self, host: Any) -> Any:
        connection = super().make_connection(host)
        connection.timeout = self.timeout
        return connection


def check_master(uri: str, timeout: float = MASTER_TIMEOUT) -> None:
    """One line when no ROS master answers at ``uri`` within ``timeout`` seconds (rospy's
    ``init_node`` would wait for it for ever)."""
    try:
        proxy = xmlrpc.client.ServerProxy(uri, transport=_Transport(timeout))
        answer: Any = proxy.getPid(f"/{NODE_NAME}")
        code = answer[0]
    except (OSError, http.client.HTTPException, xmlrpc.client.Error, ValueError) as exc:
        reason = getattr(exc, "strerror", None) or str(exc) or type(exc).__name__
        raise SenmpError(f"no ROS master at {uri} (ROS_MASTER_URI): {reason}; start one "
                         "(roscore) or point ROS_MASTER_URI at the robot's") from None
    if code != 1:
        raise SenmpError(f"the ROS master at {uri} (ROS_MASTER_URI) did not answer getPid")


def run_bridge(controller: NavigationController, *, ranges: list[str] | None,
               scan: str | None, cmd_vel: str, rate: float | None, timeout: float) -> int:
    """Run the node until Ctrl-C or SIGTERM (exit 130 or 143), the robot stopped on the way
    out. ``ranges``: one Range topic per sonar, rightmost first; else ``scan``."""
    rospy, sensor_msgs, geometry_msgs = import_ros()
    names = importlib.import_module("rosgraph.names")
    for option, topic in [*(("--ranges", t) for t in ranges or ()),
                          *((("--scan", scan),) if scan else ()), ("--cmd-vel", cmd_vel)]:
        if not names.is_legal_name(topic):
            raise SenmpError(f"{option}: {topic!r} is not a ROS topic name (letters, digits, "
                             "'_' and '/', not starting with a digit)")
    uri = master_uri()
    check_master(uri)
    controller.warm()
    rospy.init_node(NODE_NAME, anonymous=True, disable_signals=True)
    publisher = rospy.Publisher(cmd_vel, geometry_msgs.Twist, queue_size=10)
    bridge = Bridge(controller, len(ranges) if ranges else 0, timeout, timed=rate is not None)

    def send(twist: Twist | None) -> None:
        if twist is None:
            return
        message = geometry_msgs.Twist()
        message.linear.x, message.angular.z = float(twist[0]), float(twist[1])
        publisher.publish(message)

    def on_range(index: int) -> Any:
        def callback(message: Any) -> None:
            send(bridge.on_range(index, float(message.range), float(message.max_range),
                                 time.monotonic()))
        return callback

    def on_scan(message: Any) -> None:
        send(bridge.on_scan(float(message.angle_min), float(message.angle_increment),
                            np.asarray(message.ranges, dtype=np.float64),
                            float(message.range_max), time.monotonic()))

    subscribers = ([rospy.Subscriber(t, sensor_msgs.Range, on_range(i), queue_size=100)
                    for i, t in enumerate(ranges)] if ranges else
                   [rospy.Subscriber(scan, sensor_msgs.LaserScan, on_scan, queue_size=10)])
    sources = ",".join(ranges) if ranges else scan
    pace = f"{rate:g} Hz" if rate is not None else "the sensor rate"
    print(f"senmp ros-bridge: {controller.source} on {uri}: {sources} -> {cmd_vel} at {pace}, "
          f"stopping after {timeout:g} s without readings (Ctrl-C stops)", file=sys.stderr,
          flush=True)
    period = 1.0 / rate if rate is not None else None
    next_step = time.monotonic()
    try:
        while not rospy.is_shutdown():
            now = time.monotonic()
            stop = bridge.on_watchdog(now)
            if stop is not None:
                send(stop)
                print(f"senmp ros-bridge: no readings for {timeout:g} s: robot stopped",
                      file=sys.stderr, flush=True)
            if period is not None and now >= next_step:
                send(bridge.on_timer(now))
                next_step = max(next_step + period, now)
            time.sleep(LOOP_PERIOD)
    except KeyboardInterrupt as exc:
        with interrupts.deferred():
            bridge.close()  # no callback sends after this
            for subscriber in subscribers:
                subscriber.unregister()
            send(STOP)
            time.sleep(0.3)  # the zero twist on its way before the node goes
        rospy.signal_shutdown("senmp ros-bridge stopped")
        verb = "terminated" if isinstance(exc, interrupts.Terminated) else "interrupted"
        print(f"senmp: {verb}; the robot was sent a zero twist after {bridge.steps} steps",
              file=sys.stderr)
        return interrupts.exit_code(exc)
    send(STOP)
    return 0
