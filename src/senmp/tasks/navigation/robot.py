"""The simulated Nomad Super Scout of thesis §7.3: body, wheels, sonar ring and bumpers.

Angles are in radians, counter-clockwise, 0 straight ahead; lengths in metres, times in
seconds. The thesis's configuration speaks Nomad units (speed in 0.1 inch/s); the conversion
lives here and nowhere else.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from senmp.errors import SenmpError
from senmp.tasks.navigation.spec import RobotServerConfig

DIAMETER = 0.40
RADIUS = DIAMETER / 2
WHEEL_BASE = 0.345
RING_SONARS = 16
SONAR_SPACING = 2 * math.pi / RING_SONARS  # 22.5 degrees
SONAR_HALF_CONE = math.radians(12.5)
SONAR_MAX_RANGE = 3.5
IR_RANGE = 0.5  # m; short-range infrared proximity sensors (**D**, docs/decisions.md)
IR_CONTACT = 0.05  # m; an infrared reading is 1 this close to the rim and contact / d beyond
CONTROL_PERIOD = 0.1  # the 10 Hz sonar cycle
NOMAD_UNIT = 0.00254  # one Nomad length unit, 0.1 inch, in metres
DEFAULT_RAYS = 5


class RobotError(SenmpError):
    """A robot description, pose or command that cannot be used."""


def nomad_speed(maxspeed: float) -> float:
    """Wheel rim speed in m/s of a ``maxspeed`` given in Nomad units (0.1 inch/s)."""
    return maxspeed * NOMAD_UNIT


def front_sonar_indices(count: int) -> np.ndarray:
    """Ring indices of the ``count`` front sonars, rightmost first (increasing angle).

    Index 0 looks straight ahead and indices grow counter-clockwise; 7 sonars are −3…3
    (−67.5°…+67.5°), 9 are −4…4 (−90°…+90°). An even count takes the extra sonar on the left
    (**D**): 8 sonars are −3…4.
    """
    if not 1 <= count <= RING_SONARS:
        raise RobotError(f"sonarcount {count} is outside 1..{RING_SONARS}")
    low = -((count - 1) // 2)
    return np.arange(low, low + count, dtype=np.int64)


def sonar_angles(count: int) -> np.ndarray:
    """Mounting angles (rad) of the ``count`` front sonars, rightmost first."""
    return front_sonar_indices(count) * SONAR_SPACING


def infrared_angles(count: int) -> np.ndarray:
    """Angles (rad) of the ``count`` front infrared sensors, rightmost first: the ring's 22.5°
    spacing, laid out as the sonars (9 sensors: −90°…+90°); each reads along one ray."""
    if not 0 <= count <= RING_SONARS:
        raise RobotError(f"infrared {count} is outside 0..{RING_SONARS}")
    if count == 0:
        return np.zeros(0)
    return front_sonar_indices(count) * SONAR_SPACING


def ray_offsets(rays: int) -> np.ndarray:
    """Angles (rad) of the rays sampling one sonar cone, evenly over ±12.5° (one ray: 0)."""
    if rays < 1:
        raise RobotError(f"a sonar cone needs at least one ray, got {rays}")
    if rays == 1:
        return np.zeros(1)
    return np.linspace(-SONAR_HALF_CONE, SONAR_HALF_CONE, rays)


def bumper_sectors(count: int) -> np.ndarray:
    """Closed angular sectors ``(count, 2)`` (rad, low/high) covered by each bumper.

    Two bumpers: front right [−90°, 0°] then front left [0°, 90°]; four: the quadrants front
    right, front left, rear left, rear right. A contact on a shared edge presses both.
    """
    half = math.pi / 2
    if count == 0:
        return np.zeros((0, 2))
    if count == 2:
        return np.array([[-half, 0.0], [0.0, half]])
    if count == 4:
        return np.array([[-half, 0.0], [0.0, half], [half, math.pi], [-math.pi, -half]])
    raise RobotError(f"bumpers must be 0, 2 or 4, got {count}")


@dataclass(frozen=True)
class RobotSpec:
    """What the controller sees of the robot: its sensors and its top wheel speed.

    ``sonarrange`` is the percentage of the 3.5 m sonar range at which readings saturate;
    ``closehighmeasurements`` reports a saturated (no echo) reading as 0 instead of 1 (**D**).
    """

    sonarcount: int = 7
    bumpers: int = 2
    maxspeed: float = 200.0
    sonarrange: float = 100.0
    closehighmeasurements: bool = False
    rays: int = DEFAULT_RAYS
    outputs: int = 2
    infrared: int = 0

    def __post_init__(self) -> None:
        front_sonar_indices(self.sonarcount)
        if self.infrared:
            infrared_angles(self.infrared)
        bumper_sectors(self.bumpers)
        ray_offsets(self.rays)
        if not 0 < self.sonarrange <= 100:
            raise RobotError(f"sonarrange {self.sonarrange} is outside (0, 100]")
        if self.maxspeed <= 0:
            raise RobotError(f"maxspeed {self.maxspeed} must be positive")
        if self.outputs not in (2, 4):
            raise RobotError(f"the network drives the wheels with 2 or 4 outputs, not "
                             f"{self.outputs}")

    @classmethod
    def from_config(cls, system: RobotServerConfig, outputs: int = 2,
                    rays: int = DEFAULT_RAYS) -> RobotSpec:
        """The robot of a ``<robotserver>`` configuration."""
        return cls(sonarcount=system.sonarcount, bumpers=system.bumpers, maxspeed=system.maxspeed,
                   sonarrange=system.sonarrange,
                   closehighmeasurements=system.closehighmeasurements, rays=rays, outputs=outputs,
                   infrared=system.infrared)

    @property
    def max_wheel_speed(self) -> float:
        """Top wheel rim speed in m/s."""
        return nomad_speed(self.maxspeed)

    @property
    def saturation_range(self) -> float:
        """Distance (m) at which a sonar reading saturates."""
        return SONAR_MAX_RANGE * self.sonarrange / 100.0

    @property
    def n_inputs(self) -> int:
        return self.sonarcount + self.infrared + self.bumpers

    def describe(self) -> dict[str, object]:
        """The robot description of the protocol's ``hello`` reply (docs/robot-protocol.md)."""
        return {
            "model": "Nomad Super Scout (simulated)",
            "diameter_m": DIAMETER,
            "wheel_base_m": WHEEL_BASE,
            "control_period_s": CONTROL_PERIOD,
            "max_wheel_speed_mps": self.max_wheel_speed,
            "sonar_angles_rad": [float(a) for a in sonar_angles(self.sonarcount)],
            "sonar_half_cone_rad": SONAR_HALF_CONE,
            "sonar_range_m": self.saturation_range,
            "bumper_sectors_rad": [[float(a), float(b)] for a, b in bumper_sectors(self.bumpers)],
        }
