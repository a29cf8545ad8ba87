"""Navigation's part of the ``senmp`` command: ``senmp robot-server`` and the ``--world`` and
``--connect`` options of ``senmp run``."""

from __future__ import annotations

import argparse
import logging
import math
import sys
from pathlib import Path

from senmp import interrupts
from senmp.config.types import Config
from senmp.errors import SenmpError
from senmp.tasks.navigation.spec import RobotServerConfig


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "robot-server", help="serve the simulated robot over TCP (docs/robot-protocol.md)",
        description="Serve the simulated Nomad Super Scout over the senmp robot protocol: one "
                    "JSON object per line. One client at a time; others are refused as busy. "
                    "Beyond loopback a shared token is required (--token-file or "
                    "$SENMP_ROBOT_TOKEN); the protocol is not encrypted.")
    p.add_argument("--world", help="world name, .world file or ROS map .yaml "
                                   "(default: corridor-turns)")
    p.add_argument("--host", default="127.0.0.1", help="address to bind (default: 127.0.0.1)")
    p.add_argument("--port", type=_port, default=7020, help="TCP port (default: 7020)")
    p.add_argument("--idle-timeout", type=_seconds, default=300.0, metavar="S",
                   help="end a session after S seconds without a request (default: 300)")
    p.add_argument("--read-timeout", type=_seconds, default=10.0, metavar="S",
                   help="end a session whose line takes longer than S seconds to arrive "
                        "(default: 10)")
    p.add_argument("--max-session", type=_session_seconds, default=86_400.0, metavar="S",
                   help="end a session S seconds after its client connected, so that no client "
                        "holds the robot for ever (default: 86400, a day)")
    p.add_argument("--token-file", metavar="FILE",
                   help="serve only clients that prove they know the token in FILE (default: "
                        "$SENMP_ROBOT_TOKEN if set; required beyond loopback)")
    p.add_argument("--rays", type=_rays, default=5, help="rays per sonar cone (default: 5)")
    p.add_argument("--quiet", action="store_true",
                   help="no log of sessions (refused clients are still logged)")
    p.set_defaults(func=cmd_robot_server)


def _seconds(text: str, high: float | None = None) -> float:
    """A finite, positive number of seconds of at most a day (argparse type)."""
    from senmp.tasks.navigation.server import MAX_TIMEOUT

    high = MAX_TIMEOUT if high is None else high
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not 0 < value <= high:
        raise argparse.ArgumentTypeError(f"{text[:40]!r} is not a number of seconds in "
                                         f"(0, {high:g}]")
    return value


def _session_seconds(text: str) -> float:
    """A session's longest life: positive seconds, at most 30 days (argparse type)."""
    from senmp.tasks.navigation.server import MAX_SESSION

    return _seconds(text, MAX_SESSION)


def _bounded_int(text: str, low: int, high: int, what: str) -> int:
    if not (text.isascii() and text.isdigit() and len(text) <= 6 and low <= int(text) <= high):
        raise argparse.ArgumentTypeError(f"{text[:40]!r} is not {what} ({low}..{high})")
    return int(text)


def _port(text: str) -> int:
    """A TCP port, 0 for any free one (argparse type)."""
    return _bounded_int(text, 0, 65535, "a TCP port")


def _rays(text: str) -> int:
    """Rays per sonar cone (argparse type)."""
    from senmp.tasks.navigation.server import MAX_RAYS

    return _bounded_int(text, 1, MAX_RAYS, "a number of rays")


def cmd_robot_server(args: argparse.Namespace) -> int:
    """Serve until Ctrl-C or SIGTERM, which end it with 130 or 143 like every command."""
    from senmp.tasks.navigation.protocol import token_from
    from senmp.tasks.navigation.server import RobotServer
    from senmp.tasks.navigation.world import load_world

    world = load_world(args.world)
    token = token_from(args.token_file)
    try:
        server = RobotServer(world, args.host, args.port, idle_timeout=args.idle_timeout,
                             read_timeout=args.read_timeout, rays=args.rays, token=token,
                             max_session=args.max_session)
    except OSError as exc:
        raise SenmpError(f"cannot listen on {args.host}:{args.port}: "
                         f"{exc.strerror or exc}") from None
    logging.basicConfig(level=logging.WARNING if args.quiet else logging.INFO,
                        format="%(asctime)s %(message)s", stream=sys.stderr)
    host, port = server.address
    if not server.loopback:
        print(f"senmp: warning: serving the robot beyond loopback on {host}:{port}: any host "
              f"that reaches the port and holds the token can drive it, and the protocol is "
              f"not encrypted (use an SSH tunnel or a VPN on untrusted networks; "
              f"docs/robot-protocol.md)", file=sys.stderr, flush=True)
    guarded = "with a token" if token is not None else "without a token"
    print(f"senmp robot server: world {world.name} on {host}:{port}, {guarded} (Ctrl-C stops)",
          file=sys.stderr, flush=True)
    try:
        server.serve_forever()
    except KeyboardInterrupt as exc:
        server.close()
        verb = "terminated" if isinstance(exc, interrupts.Terminated) else "interrupted"
        served = server.sessions_served
        print(f"senmp: {verb}; the robot server on {host}:{port} stopped after serving "
              f"{served} session{'' if served == 1 else 's'}", file=sys.stderr)
        return interrupts.exit_code(exc)
    return 0


def add_run_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--world", help="navigation: world name, .world file or ROS map .yaml "
                                        "for the embedded simulator")
    parser.add_argument("--connect", action="store_true",
                        help="navigation: drive the robot server at the file's <robotserver> "
                             "host and port instead of the embedded simulator")
    parser.add_argument("--token-file", metavar="FILE",
                        help="navigation, with --connect: prove the robot server's shared token "
                             "in FILE (default: $SENMP_ROBOT_TOKEN if set)")
    parser.add_argument("--next-world", metavar="W",
                        help="navigation: move to world W after --change-after generations "
                             "(the nextworld attribute)")
    parser.add_argument("--change-after", metavar="G", type=int,
                        help="navigation: generations before the change to --next-world "
                             "(the changeafter attribute)")


def configure_run(args: argparse.Namespace, config: Config) -> Config:
    """The configuration with the navigation flags applied (``--world``, ``--connect``,
    ``--next-world``, ``--change-after``, ``--token-file``)."""
    config = _world_change(args, _configure_world(args, config))
    _configure_token(args, config)
    return config


def _configure_token(args: argparse.Namespace, config: Config) -> None:
    """``--token-file F``: the token the robot client proves (never stored in the run)."""
    path: str | None = getattr(args, "token_file", None)
    if path is None:
        return
    system = config.system
    if not (isinstance(system, RobotServerConfig) and system.connect):
        raise SenmpError("--token-file applies to a navigation run driving a robot server "
                         "(--connect or connect='true')")
    from senmp.tasks.navigation.client import use_token
    from senmp.tasks.navigation.protocol import read_token_file

    use_token(read_token_file(path))


def _world_change(args: argparse.Namespace, config: Config) -> Config:
    """``--next-world W --change-after G``: a world change within the run (docs/navigation.md)."""
    nxt: str | None = getattr(args, "next_world", None)
    after: int | None = getattr(args, "change_after", None)
    if nxt is None and after is None:
        return config
    if not isinstance(config.system, RobotServerConfig):
        raise SenmpError(f"--next-world applies to navigation experiments (<robotserver>), "
                         f"not <{config.system.tag}>")
    if nxt is None or after is None or after < 1:
        raise SenmpError("--next-world and --change-after (a generation count >= 1) come "
                         "together")
    if config.system.connect:
        raise SenmpError("--next-world changes the embedded simulator's world, not the robot "
                         "server's (--connect)")
    from senmp.tasks.navigation.world import load_world, shipped_worlds

    load_world(nxt)  # fails here, before the run directory exists
    name = nxt if nxt in shipped_worlds() else str(Path(nxt).resolve())
    return config.with_system(nextworld=name, changeafter=after)


def _configure_world(args: argparse.Namespace, config: Config) -> Config:
    world: str | None = getattr(args, "world", None)
    connect = getattr(args, "connect", False)
    if not (world or connect):
        return _anchor_world(config)
    if not isinstance(config.system, RobotServerConfig):
        flag = "--world" if world else "--connect"
        raise SenmpError(f"{flag} applies to navigation experiments (<robotserver>), not "
                         f"<{config.system.tag}>")
    if world and connect:
        raise SenmpError("--world chooses the embedded simulator's world; with --connect the "
                         "robot server's world is used (give --world to 'senmp robot-server')")
    if connect or world is None:
        return config.with_system(connect=True)
    from senmp.tasks.navigation.world import load_world, shipped_worlds

    load_world(world)  # a world that cannot be read fails here, before the run directory exists
    name = world if world in shipped_worlds() else str(Path(world).resolve())
    return config.with_system(world=name, connect=False)


def _anchor_world(config: Config) -> Config:
    """World files named in the experiment file (``world``, ``nextworld``), relative to that
    file, as absolute paths (so that the run directory's copy of the configuration finds them)."""
    system = config.system
    if not isinstance(system, RobotServerConfig) or system.connect:
        return config
    from senmp.tasks.navigation.world import shipped_worlds

    base = Path(config.source).parent if config.source else Path.cwd()
    for key in ("world", "nextworld"):
        name = getattr(config.system, key)
        if not name or name in shipped_worlds() or Path(name).is_absolute():
            continue
        candidate = base / name
        if candidate.exists():
            config = config.with_system(**{key: str(candidate.resolve())})
    return config
