"""What a robot-middleware node does with a controller, apart from the middleware itself.

:class:`Bridge` takes sonar readings as they arrive (one range per sonar, or a laser scan),
steps the controller once per complete reading (or on a timer) and gives the twist to send; a
watchdog stops the robot when the readings fall silent. ``senmp ros-bridge``'s ROS 1 node
(:mod:`.ros1`) only wires it to topics, so a ROS 2 (``rclpy``) node is the same few lines
around the same object (docs/ros.md).
"""

from __future__ import annotations

import math
import threading

import numpy as np

from senmp.tasks.navigation.controller import NavigationController, sample_scan, twist_of
from senmp.tasks.navigation.robot import RADIUS

Twist = tuple[float, float]
"""``(linear m/s, angular rad/s)`` of a differential drive."""
STOP: Twist = (0.0, 0.0)


def range_reading(value: float, max_range: float) -> float:
    """A ``sensor_msgs/Range`` reading (m) as a sonar distance: +inf, NaN or beyond the
    message's ``max_range`` is no echo (REP 117), −inf (an object too close) 0."""
    if math.isnan(value) or value == math.inf or value > max_range:
        return math.inf
    return max(0.0, value)


class Bridge:
    """Readings in, twists out, for one controller (thread-safe: middleware calls back from
    several threads).

    ``sonars`` is the count of per-sonar range sources (0 for a laser scan). Each
    ``on_*`` call returns the twist to publish now, or None: with ``timed`` False a twist
    follows every complete reading (every sonar read once since the last step, or one scan);
    with ``timed`` True readings are only stored and :meth:`on_timer` steps the network with
    the latest. Once the bridge has sent a command, :meth:`on_watchdog` returns :data:`STOP`
    when a source's readings are more than ``timeout`` seconds old, once until the readings
    return (times are the caller's clock, in seconds).
    """

    def __init__(self, controller: NavigationController, sonars: int, timeout: float,
                 timed: bool = False, scan_offset: float = RADIUS) -> None:
        self.controller = controller
        self.timeout = timeout
        self.timed = timed
        self.scan_offset = scan_offset
        self.ranges = np.full(controller.robot.sonarcount, math.inf)
        self.fresh = np.zeros(max(sonars, 1), dtype=bool)
        self.seen = np.zeros(max(sonars, 1), dtype=bool)
        self.times = np.full(max(sonars, 1), -math.inf)  # each source's last reading
        self.stopped = False
        self.closed = False
        self.steps = 0
        self.lock = threading.Lock()

    def _step(self) -> Twist:
        left, right = self.controller(self.ranges)
        self.steps += 1
        self.stopped = False
        return twist_of(left, right, self.controller.wheel_base)

    def on_range(self, index: int, value: float, max_range: float, now: float) -> Twist | None:
        """Sonar ``index`` (rightmost first) read ``value`` (m)."""
        with self.lock:
            if self.closed:
                return None
            self.ranges[index] = range_reading(value, max_range)
            self.times[index] = now
            self.fresh[index] = self.seen[index] = True
            if self.timed or not self.fresh.all():
                return None
            self.fresh[:] = False
            return self._step()

    def on_scan(self, angle_min: float, angle_increment: float, ranges: np.ndarray,
                range_max: float, now: float) -> Twist | None:
        """A laser scan: each sonar reads as :func:`~.controller.sample_scan` samples it."""
        with self.lock:
            if self.closed:
                return None
            self.ranges[:] = sample_scan(self.controller, angle_min, angle_increment, ranges,
                                         range_max, self.scan_offset)
            self.times[:] = now
            self.seen[:] = True
            if self.timed:
                return None
            return self._step()

    def on_timer(self, now: float) -> Twist | None:
        """With ``timed``: one step on the latest readings, once every sonar has been read
        and while the readings are not stale."""
        with self.lock:
            if self.closed or not (self.timed and self.seen.all()) or self._stale(now):
                return None
            return self._step()

    def on_watchdog(self, now: float) -> Twist | None:
        """:data:`STOP` once a source's last reading is ``timeout`` old after a command was
        sent, then nothing until the readings return (before the first command the robot is
        not moving on the bridge's account: nothing to stop)."""
        with self.lock:
            if self.closed or self.stopped or self.steps == 0 or not self._stale(now):
                return None
            self.stopped = True
            return STOP

    def close(self) -> None:
        """No twist from now on (the node is going; it sends its own last zero twist)."""
        with self.lock:
            self.closed = True

    def _stale(self, now: float) -> bool:
        return bool(now - self.times.min() > self.timeout)
