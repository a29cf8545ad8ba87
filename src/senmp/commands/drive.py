"""``senmp drive`` and ``senmp ros-bridge``: a navigation run's network (or its exported policy
file) drives a robot, without evolution — a robot server (docs/robot-protocol.md) or a ROS
robot (docs/ros.md)."""

from __future__ import annotations

import argparse
import contextlib
import math
import sys

from senmp import interrupts
from senmp.arguments import generation_choice, network_choice, positive_float
from senmp.config.schema import comma_items
from senmp.errors import SenmpError
from senmp.run.controller import BEST, CHAMPION, controller_from_run

DEFAULT_DURATION = 60.0
DEFAULT_TIMEOUT = 1.0


def _address(text: str) -> tuple[str, int]:
    """``HOST:PORT`` (``[::1]:PORT`` for an IPv6 address) (argparse type)."""
    host, sep, port = text.rpartition(":")
    host = host.strip("[]")
    if not (sep and host and port.isascii() and port.isdigit() and 1 <= int(port) <= 65535):
        raise argparse.ArgumentTypeError(f"{text[:80]!r} is not HOST:PORT (e.g. "
                                         "127.0.0.1:7020)")
    return host, int(port)


def _topics(text: str) -> list[str]:
    """Comma-separated ROS topic names (argparse type)."""
    try:
        return comma_items(text)
    except SenmpError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _choice_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("run", metavar="RUN|FILE",
                   help="a navigation run directory, or a policy file exported from one "
                        "(senmp export)")
    p.add_argument("--generation", type=generation_choice, default=BEST, metavar="G|best",
                   help="the generation whose network drives (default: best, the generation "
                        "of the run's best fitness)")
    p.add_argument("--network", type=network_choice, default=CHAMPION, metavar="I|champion",
                   help="the network of that generation, 0-based (default: champion, its "
                        "fittest)")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "drive", help="drive a robot server with a navigation run's network (no evolution)",
        description="Drive the robot of a robot server (senmp robot-server, or a bridge "
                    "speaking docs/robot-protocol.md) with one network of a navigation run, "
                    "step by step at the control period, without evolving.")
    _choice_arguments(p)
    p.add_argument("--connect", type=_address, required=True, metavar="HOST:PORT",
                   help="the robot server")
    p.add_argument("--duration", type=positive_float, default=DEFAULT_DURATION, metavar="S",
                   help=f"seconds of robot time, in control periods of 0.1 s (default: "
                        f"{DEFAULT_DURATION:g})")
    p.add_argument("--log", metavar="FILE",
                   help="CSV trajectory: step, time, pose, sonars, bumpers, wheel speeds, "
                        "contact onsets")
    p.add_argument("--token-file", metavar="FILE",
                   help="prove the robot server's shared token in FILE (default: "
                        "$SENMP_ROBOT_TOKEN if set)")
    p.add_argument("--wait", type=positive_float, default=5.0, metavar="S",
                   help="seconds to keep trying to reach a server that is not up or busy "
                        "(default: 5)")
    p.set_defaults(func=cmd_drive)

    p = sub.add_parser(
        "ros-bridge", help="a ROS 1 node: sonar ranges in, a navigation network's twist out",
        description="A ROS 1 node driving a robot with one network of a navigation run: it "
                    "reads the sonars (sensor_msgs/Range per sonar, or one "
                    "sensor_msgs/LaserScan sampled at the sonars' angles), maps them to the "
                    "network's inputs as the simulator does and publishes "
                    "geometry_msgs/Twist, a zero twist when the sensors fall silent and on "
                    "exit (docs/ros.md).")
    _choice_arguments(p)
    source = p.add_mutually_exclusive_group(required=True)
    source.add_argument("--ranges", type=_topics, metavar="TOPIC[,TOPIC…]",
                        help="one sensor_msgs/Range topic per sonar, rightmost first")
    source.add_argument("--scan", metavar="TOPIC", help="a sensor_msgs/LaserScan topic")
    p.add_argument("--cmd-vel", required=True, metavar="TOPIC",
                   help="the geometry_msgs/Twist command topic")
    p.add_argument("--rate", type=positive_float, metavar="HZ",
                   help="step the network at HZ with the latest readings (default: once per "
                        "complete reading, at the sensor rate)")
    p.add_argument("--timeout", type=positive_float, default=DEFAULT_TIMEOUT, metavar="S",
                   help=f"stop the robot (zero twist) when no sensor message came for S "
                        f"seconds (default: {DEFAULT_TIMEOUT:g})")
    p.set_defaults(func=cmd_ros_bridge)


def cmd_drive(args: argparse.Namespace) -> int:
    from senmp.tasks.navigation.client import RemoteRobot
    from senmp.tasks.navigation.controller import drive_robot
    from senmp.tasks.navigation.protocol import token_from

    controller = controller_from_run(args.run, args.generation, args.network)
    token = token_from(args.token_file)
    host, port = args.connect
    steps = max(1, int(round(args.duration / controller.control_period)))
    controller.warm()
    log = None
    if args.log is not None:
        try:
            log = open(args.log, "w", encoding="utf-8", newline="")  # noqa: SIM115
        except OSError as exc:
            raise SenmpError(f"{args.log}: cannot write the log: {exc.strerror or exc}") from None
    robot = None
    try:
        robot = RemoteRobot(host, port, controller.robot, wait=args.wait, timeout=10.0,
                            token=token)
        print(f"senmp drive: {controller.source} drives {host}:{port} for {steps} steps",
              file=sys.stderr, flush=True)
        try:
            result = drive_robot(controller, robot, steps, log)
            if log is not None:
                log.close()  # the last rows written out (or the write's error) before the stop
        except OSError as exc:  # the log (the robot's connection fails as RobotServerError)
            _stop(robot)
            raise SenmpError(f"{args.log}: cannot write the log: {exc.strerror or exc}; the "
                             "robot was sent a stop") from None
        except KeyboardInterrupt as exc:
            _stop(robot)
            verb = "terminated" if isinstance(exc, interrupts.Terminated) else "interrupted"
            print(f"senmp: {verb}; the robot was sent a stop", file=sys.stderr)
            return interrupts.exit_code(exc)
        _stop(robot)
    finally:
        if log is not None:
            with contextlib.suppress(OSError):  # already reported, or closed above
                log.close()
        if robot is not None:
            robot.close()
    print(f"drove {result['steps']} steps ({result['steps'] * controller.control_period:g} s): "
          f"{result['distance_m']:.3f} m from the start, a path of {result['path_m']:.3f} m, "
          f"{result['onsets']} contact onsets" + (f"; log {args.log}" if log else ""))
    return 0


def _stop(robot) -> None:  # noqa: ANN001 - a RemoteRobot
    """Leave the robot standing (a last zero command); a lost server is not worth a second
    error."""
    try:
        robot.step(0.0, 0.0)
    except SenmpError:
        pass


def cmd_ros_bridge(args: argparse.Namespace) -> int:
    from senmp.tasks.navigation import ros1

    ros1.import_ros()  # without ROS: what to install, before reading the run
    controller = controller_from_run(args.run, args.generation, args.network)
    if args.ranges is not None and len(args.ranges) != controller.robot.sonarcount:
        raise SenmpError(f"--ranges names {len(args.ranges)} topics, the network reads "
                         f"{controller.robot.sonarcount} sonars (rightmost first)")
    if args.rate is not None and not math.isfinite(args.rate):
        raise SenmpError("--rate must be a finite number of steps per second")
    return ros1.run_bridge(controller, ranges=args.ranges, scan=args.scan, cmd_vel=args.cmd_vel,
                           rate=args.rate, timeout=args.timeout)
