"""An evolved navigation network as a controller: sonar ranges in, wheel speeds out.

:class:`NavigationController` is what a robot's own loop needs of a champion (``senmp drive``,
``senmp ros-bridge``, a user's program): it maps ranges to the network's inputs with the
simulator's kernels (:func:`~.geometry.normalise`, :func:`~.geometry.proximity`, the bumpers
as 0/1), steps the network with its compiled step (bit-identical to the step that
:func:`~.turns.run_turns` compiles in) and turns the outputs into wheel speeds with
:func:`~.turns.wheel_commands`. Driven against :class:`~.simulator.Simulator` it follows the
path of the task's compiled evaluation of the same network bit for bit
(tests/tasks/test_navigation_controller.py).
"""

from __future__ import annotations

import csv
import math
import time
from collections.abc import Callable
from typing import IO, Any

import numpy as np

from senmp.model.genome import TAU
from senmp.model.network import NetworkSpec
from senmp.model.weights import lateral_weights
from senmp.tasks.navigation.geometry import normalise, proximity
from senmp.tasks.navigation.robot import (
    CONTROL_PERIOD,
    IR_CONTACT,
    IR_RANGE,
    WHEEL_BASE,
    RobotError,
    RobotSpec,
    infrared_angles,
    ray_offsets,
    sonar_angles,
)
from senmp.tasks.navigation.turns import wheel_commands


class NavigationController:
    """One network of a navigation run driving a robot, step by step (see the module).

    ``genome`` ``(n, 6)`` is the network's genes, ``robot`` the robot it was evolved for (its
    sonars, bumpers, infrared sensors, sonar range and top speed); an exported controller
    gives ``weights`` instead, ``(forward, recurrent, tau)`` of eq. 6.1 already computed. The
    neurons start at rest; :meth:`reset` puts them back there (the run's
    ``resetactionpotential`` reset them at each network's turn, so a controller driving one
    long turn resets only when asked).
    ``source`` says where the network came from, for messages and logs.
    """

    def __init__(self, spec: NetworkSpec, genome: np.ndarray | None, robot: RobotSpec,
                 source: str = "",
                 weights: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None) -> None:
        if weights is None:
            genome = np.ascontiguousarray(genome, dtype=np.float64)
            if genome.shape != (spec.n, 6):
                raise RobotError(f"a genome of this network has shape ({spec.n}, 6), not "
                                 f"{genome.shape}")
            wf, wr = lateral_weights(spec, genome[None])
            weights = (wf[0], wr[0], genome[:, TAU])
        arrays = [np.ascontiguousarray(a, dtype=np.float64) for a in weights]
        if [a.shape for a in arrays] != [(spec.n, spec.n), (spec.n, spec.n), (spec.n,)]:
            raise RobotError(f"the weights of this network are ({spec.n}, {spec.n}) twice and "
                             f"tau ({spec.n},), got {', '.join(str(a.shape) for a in arrays)}")
        if spec.n_sensory != robot.n_inputs:
            raise RobotError(f"the network has {spec.n_sensory} sensory inputs, the robot "
                             f"{robot.n_inputs} (sonars, infrared sensors, bumpers)")
        if spec.n_outputs != robot.outputs:
            raise RobotError(f"the network has {spec.n_outputs} outputs, the robot's wheels "
                             f"take {robot.outputs}")
        self.spec, self.genome, self.robot, self.source = spec, genome, robot, source
        self.wf, self.wr, self.tau = arrays
        self.step_kernel: Callable[..., None] = spec.step
        self.v = np.zeros(spec.n)
        self.y = np.zeros(spec.n)
        self.x = np.zeros(spec.n_sensory)
        self.out0 = spec.output_slice.start
        #: where the network came from (run directory, generation, network, fitness, seed)
        self.provenance: dict[str, Any] = {}
        #: steps whose outputs were not finite (the robot was stopped and the neurons reset)
        self.nonfinite_steps = 0

    # -- what a robot's driver needs to know ------------------------------------------------

    @property
    def sonar_angles(self) -> np.ndarray:
        """Mounting angles (rad, counter-clockwise, 0 ahead) of the sonars, in the order
        :meth:`__call__` takes their ranges: rightmost first, as the simulator's."""
        return sonar_angles(self.robot.sonarcount)

    @property
    def sonar_ray_offsets(self) -> np.ndarray:
        """Angles (rad) around a sonar's axis at which the simulator samples its cone."""
        return ray_offsets(self.robot.rays)

    @property
    def infrared_angles(self) -> np.ndarray:
        """Angles (rad) of the infrared sensors, rightmost first (none for the thesis robot)."""
        return infrared_angles(self.robot.infrared)

    @property
    def range_limit(self) -> float:
        """Sonar saturation range (m): a reading at or beyond it is "no echo"."""
        return self.robot.saturation_range

    @property
    def max_wheel_speed(self) -> float:
        """Top wheel speed (m/s) of the commands."""
        return self.robot.max_wheel_speed

    wheel_base = WHEEL_BASE
    """Distance (m) between the Super Scout's wheels, for converting to and from a twist."""
    control_period = CONTROL_PERIOD
    """Seconds between two steps in evolution (the thesis's 10 Hz sonar cycle)."""

    # -- driving --------------------------------------------------------------------------

    def reset(self) -> None:
        """Neurons back at rest (action potentials and outputs 0)."""
        self.v[:] = 0.0
        self.y[:] = 0.0

    def warm(self) -> None:
        """Load the compiled kernels now (a step on no echoes, then :meth:`reset`), so the
        robot's first command does not wait for them."""
        self(np.full(self.robot.sonarcount, np.inf))
        self.reset()
        self.nonfinite_steps = 0

    def inputs(self, ranges_m: np.ndarray, bumpers: np.ndarray | None = None,
               infrared_m: np.ndarray | None = None) -> np.ndarray:
        """The network's sensory inputs for sonar ranges (m), bumper readings (0/1, default
        none pressed) and infrared distances (m, default nothing seen), as the simulator's
        turn loop makes them. ``+inf`` is no echo; a negative range counts as 0; NaN is
        refused."""
        r = self.robot
        ranges = self._readings(ranges_m, r.sonarcount, "sonar ranges")
        self.x[:] = 0.0
        normalise(ranges, r.saturation_range, r.closehighmeasurements, self.x, 0)
        if r.infrared:
            ir = (np.full(r.infrared, np.inf) if infrared_m is None
                  else self._readings(infrared_m, r.infrared, "infrared distances"))
            proximity(ir, IR_RANGE, IR_CONTACT, self.x, r.sonarcount)
        if bumpers is not None:
            b = np.asarray(bumpers, dtype=np.float64).reshape(-1)
            if b.shape != (r.bumpers,):
                raise RobotError(f"this controller reads {r.bumpers} bumpers, got {b.size}")
            self.x[r.sonarcount + r.infrared:] = b
        return self.x.copy()

    @staticmethod
    def _readings(values: np.ndarray, count: int, what: str) -> np.ndarray:
        a = np.asarray(values, dtype=np.float64).reshape(-1)
        if a.shape != (count,):
            raise RobotError(f"this controller reads {count} {what}, got {a.size}")
        if np.isnan(a).any():
            raise RobotError(f"{what} hold NaN at index {int(np.flatnonzero(np.isnan(a))[0])}")
        return np.ascontiguousarray(np.maximum(a, 0.0))

    def __call__(self, ranges_m: np.ndarray, bumpers: np.ndarray | None = None,
                 infrared_m: np.ndarray | None = None) -> tuple[float, float]:
        """One control step: wheel speeds ``(left, right)`` in m/s for these readings (see
        :meth:`inputs`). Outputs that are not finite stop the robot, ``(0.0, 0.0)``, and put
        the neurons back at rest, as the simulator ends such a network's turn."""
        self.inputs(ranges_m, bumpers, infrared_m)
        self.step_kernel(self.wf, self.wr, self.tau, self.v, self.y, self.x)
        outputs = self.y[self.out0:self.out0 + self.spec.n_outputs]
        if not np.isfinite(outputs).all():
            self.nonfinite_steps += 1
            self.reset()
            return 0.0, 0.0
        left, right = wheel_commands(self.y, self.out0, self.spec.n_outputs,
                                     self.robot.max_wheel_speed)
        return float(left), float(right)


# -- wheel speeds and twists ----------------------------------------------------------------

def twist_of(left: float, right: float, wheel_base: float = WHEEL_BASE) -> tuple[float, float]:
    """A differential drive's ``(linear m/s, angular rad/s)`` for wheel speeds (m/s)."""
    return 0.5 * (left + right), (right - left) / wheel_base


def wheels_of(linear: float, angular: float,
              wheel_base: float = WHEEL_BASE) -> tuple[float, float]:
    """Wheel speeds ``(left, right)`` (m/s) of a twist, the inverse of :func:`twist_of`."""
    half = 0.5 * angular * wheel_base
    return linear - half, linear + half


def sample_scan(controller: NavigationController, angle_min: float, angle_increment: float,
                ranges: np.ndarray, range_max: float, origin_offset: float = 0.0) -> np.ndarray:
    """Sonar ranges (m) from one laser scan, as the simulator reads a sonar: at each sonar's
    angle plus each of its cone's ray offsets the nearest beam, and the least of them.

    ``origin_offset`` (m) is subtracted from every beam (a laser at the robot's centre, the
    sonars on its rim: the robot's radius). A beam that is NaN, infinite, beyond
    ``range_max`` or outside the scan's angles is no echo.
    """
    scan = np.asarray(ranges, dtype=np.float64).reshape(-1)
    limit = controller.range_limit
    out = np.full(controller.robot.sonarcount, math.inf)
    if scan.size == 0 or not (math.isfinite(angle_increment) and angle_increment != 0):
        return out
    for i, axis in enumerate(controller.sonar_angles):
        for offset in controller.sonar_ray_offsets:
            beam = _beam(axis + offset, angle_min, angle_increment, scan.size)
            if beam is None:
                continue
            d = scan[beam]
            if not (math.isfinite(d) and d <= range_max):
                continue
            out[i] = min(out[i], max(0.0, d - origin_offset))
    return np.where(out >= limit, math.inf, out)


def _beam(angle: float, angle_min: float, increment: float, count: int) -> int | None:
    """The index of the beam nearest to ``angle`` (the angle taken modulo a turn), or None
    when no beam of the scan is within half an increment of it."""
    for turn in (0.0, 2 * math.pi, -2 * math.pi):
        k = int(round((angle + turn - angle_min) / increment))
        if 0 <= k < count:
            return k
    return None


# -- a robot server's robot driven by a controller ----------------------------------------

LOG_COLUMNS = ("step", "time_s", "wall_s", "x_m", "y_m", "heading_rad")


def log_header(controller: NavigationController) -> list[str]:
    """The columns of a drive log: step, time, pose, each sonar and bumper, the commands."""
    r = controller.robot
    return [*LOG_COLUMNS, *(f"sonar{i}_m" for i in range(r.sonarcount)),
            *(f"bumper{i}" for i in range(r.bumpers)), "left_mps", "right_mps", "onsets"]


def drive_robot(controller: NavigationController, robot: Any, steps: int,
                log: IO[str] | None = None,
                stop: Callable[[], bool] = lambda: False) -> dict[str, float]:
    """Drive ``robot`` (a :class:`~.simulator.Simulator` or a robot server's
    :class:`~.client.RemoteRobot`) with ``controller`` for ``steps`` control steps.

    Each step reads the robot's sonars and bumpers, asks the controller and sends the wheel
    speeds; ``log`` (a text file) receives a CSV row per step (:func:`log_header`) with the
    readings the command answered and the pose they were taken at. Returns the distance from
    start, the path length, the contact onsets and the steps driven. ``stop()`` is asked
    before every step.
    """
    writer = csv.writer(log, lineterminator="\n") if log is not None else None
    if writer is not None:
        writer.writerow(log_header(controller))
    start = np.array(robot.pose[:2], dtype=np.float64)
    onsets0 = int(robot.onsets)
    began = time.monotonic()
    path = 0.0
    done = 0
    for t in range(steps):
        if stop():
            break
        pose = np.array(robot.pose, dtype=np.float64)
        ranges = np.array(robot.distances, dtype=np.float64)
        bumpers = np.array(robot.bumpers, dtype=np.float64)
        left, right = controller(ranges, bumpers)
        robot.step(left, right)
        path += float(np.hypot(*(np.asarray(robot.pose[:2]) - pose[:2])))
        done = t + 1
        if writer is not None:
            writer.writerow([t, _number(t * controller.control_period),
                             _number(time.monotonic() - began), *map(_number, pose),
                             *map(_number, ranges), *(int(b) for b in bumpers),
                             _number(left), _number(right), int(robot.onsets) - onsets0])
    end = np.asarray(robot.pose[:2], dtype=np.float64)
    return {"steps": done, "distance_m": float(np.hypot(*(end - start))), "path_m": path,
            "onsets": int(robot.onsets) - onsets0}


def _number(value: float) -> str:
    return repr(float(value))
