"""``<robotserver>``: the navigation system's configuration, sizes and registration (§7.3).

The configuration dataclass declares each XML attribute once (:func:`attribute`); its
:data:`SYSTEM` is what the registry ``senmp.tasks.SYSTEMS`` names for the element.
"""

from __future__ import annotations

from dataclasses import dataclass

from senmp.config.schema import attribute, attrs_of
from senmp.config.systems import Sizes, SystemProblem, SystemSpec
from senmp.config.types import NetworkConfig


@dataclass(frozen=True)
class RobotServerConfig:
    """``<robotserver>``: the navigation system (thesis §7.3); embedded simulator by default."""

    host: str = attribute("str", "localhost")
    port: int = attribute("int", 7020, low=1, high=65535)
    time: int = attribute("int", 200, low=1, high=100_000, doc="control steps per network")
    bumpers: int = attribute("int", 2, low=0, high=4)
    maxspeed: float = attribute("float", 200.0, low=0, low_open=True, high=1000,
                                doc="Nomad units, 0.1 inch/s")
    sonarrange: float = attribute("float", 100.0, low=0, low_open=True, high=100)
    closehighmeasurements: bool = attribute("bool", False)
    enablelog: bool = attribute("bool", False)
    collideanddie: bool = attribute("bool", False)
    sonarcount: int = attribute("int", 7, low=1, high=16)
    world: str | None = attribute("str", None)
    collisionpenalty: float = attribute("float", 0.2, low=0, high=1e6)
    connect: bool = attribute("bool", False,
                              doc="drive the robot server at host:port, not the simulator")
    nextworld: str | None = attribute("str", None, doc="the world the run moves to after "
                                      "changeafter generations")
    changeafter: int = attribute("int", 0, low=0, high=10_000_000,
                                 doc="generations in world before the change to nextworld "
                                     "(0: no change)")
    infrared: int = attribute("int", 0, low=0, high=16,
                              doc="front infrared proximity sensors (0.5 m), inputs after the "
                                  "sonars")
    # the sim-to-real model (thesis §7.3.3; docs/navigation.md): every default leaves the
    # simulator as it is
    sonarnoise: float = attribute("float", 0.0, low=0, high=1,
                                  doc="standard deviation (m) of the noise on every echo")
    sonardropout: float = attribute("float", 0.0, low=0, high=1,
                                    doc="probability that a sonar reading is lost (no echo)")
    sonarcriticalangle: float = attribute("float", 90.0, low=0, low_open=True, high=90,
                                          doc="degrees from a wall's normal beyond which a "
                                              "sonar ray is reflected away (90: never)")
    sensorperiod: float = attribute("float", 0.1, low=0.01, high=2,
                                    doc="seconds between two sonar readings: one control step")
    commandlatency: int = attribute("int", 0, low=0, high=50,
                                    doc="sensor periods between a reading and the wheels "
                                        "obeying the command computed from it")
    speedlimit: float = attribute("float", 0.0, low=0, high=10,
                                  doc="top speed (m/s) of either wheel, the command scaled "
                                      "down keeping its curvature (0: none)")
    enabletau = True
    enablefeedback = True
    stopifoptimal = False
    tag = "robotserver"


SIM_TO_REAL = ("sonarnoise", "sonardropout", "sonarcriticalangle", "sensorperiod",
               "commandlatency", "speedlimit")
"""The attributes of the sim-to-real model, in the order of :func:`sim_to_real`."""


def sim_to_real(system: RobotServerConfig) -> list[str]:
    """The sim-to-real attributes that ``system`` sets away from their defaults."""
    defaults = RobotServerConfig()
    return [a for a in SIM_TO_REAL if getattr(system, a) != getattr(defaults, a)]


def _io(system: RobotServerConfig, network: NetworkConfig) -> Sizes:
    """The sonars, infrared sensors and bumpers in; two wheel speeds (or four) out."""
    if system.bumpers not in (0, 2, 4):
        raise SystemProblem("bumpers", f"{system.bumpers} bumpers", "allowed: 0, 2 or 4")
    if bool(system.nextworld) != (system.changeafter > 0):
        raise SystemProblem("changeafter" if system.nextworld else "nextworld",
                            "a world change needs both nextworld and changeafter",
                            "allowed: both, or neither")
    if system.nextworld and system.connect:
        raise SystemProblem("nextworld", "the robot server's world cannot be changed from here",
                            "allowed: with the embedded simulator (connect='false')")
    if system.infrared and system.connect:
        raise SystemProblem("infrared", "the robot server reports no infrared readings",
                            "allowed: with the embedded simulator (connect='false')")
    if system.connect and sim_to_real(system):
        raise SystemProblem(sim_to_real(system)[0], "the sim-to-real model is the embedded "
                            "simulator's; the robot server is the real thing",
                            "allowed: with the embedded simulator (connect='false')")
    feeds = (f"{system.sonarcount} sonars, {system.infrared} infrared, {system.bumpers} "
             f"bumpers" if system.infrared else "")
    return Sizes(system.sonarcount + system.infrared + system.bumpers, (2, 4), feeds)


SYSTEM = SystemSpec(
    "robotserver", RobotServerConfig, attrs_of(RobotServerConfig),
    "senmp.tasks.navigation.task:NavigationTask", _io,
    name="navigation", generations=(10, 50, 100, 200),  # Figs. 32, 34
    show_sigma=False,  # dozens of clusters; the thesis leaves them out of Fig. 36
    log_steps=lambda system: int(system.time),
    controller="senmp.tasks.navigation.task:controller_io")
"""``<robotserver>``: what senmp knows about the navigation system (its trace and fitness
figures are drawn by ``senmp.viz``, which registers them for this tag)."""
