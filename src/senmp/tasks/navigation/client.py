"""The client side of the robot protocol: a robot behind a TCP connection.

:class:`RemoteRobot` offers the interface of :class:`~.simulator.Simulator` (``pose``,
``distances``, ``bumpers``, ``onsets``, ``step``, ``reset``, ``inputs``), so the navigation task
drives a robot server — the embedded simulator served by ``senmp robot-server``, or a bridge to
a real robot — exactly as it drives the simulator.
"""

from __future__ import annotations

import hashlib
import json
import math
import socket
import time
from dataclasses import dataclass
from typing import Any, NoReturn

import numpy as np

from senmp import __version__
from senmp.errors import SenmpError
from senmp.tasks.navigation import protocol as P
from senmp.tasks.navigation.geometry import in_rectangle, normalise
from senmp.tasks.navigation.robot import RobotSpec


class RobotServerError(SenmpError):
    """The robot server cannot be reached, refused us, or broke the protocol; ``code`` is the
    error code of the server's error reply, if it sent one."""

    def __init__(self, message: str, code: str | None = None) -> None:
        self.code = code
        super().__init__(message)


class BadReply(RobotServerError):
    """A reply that breaks the protocol (a field of the wrong type or out of range, a counter
    that went down, a line too long): the session is over."""


#: the token ``senmp run --token-file`` read, used before ``SENMP_ROBOT_TOKEN``
_configured_token: str | None = None


def use_token(token: str | None) -> None:
    """Make ``token`` the one :class:`RemoteRobot` proves by default (``--token-file``)."""
    global _configured_token
    _configured_token = token


def configured_token() -> str | None:
    """The token of ``--token-file``, else of ``SENMP_ROBOT_TOKEN``, else None."""
    return _configured_token if _configured_token is not None else P.token_from(None)


def printable(value: object, limit: int = 160) -> str:
    """``value`` for a one-line message: control characters escaped, cut to ``limit``."""
    text = value if isinstance(value, str) else repr(value)
    text = "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)
    return P.shorten(text, limit)


class RobotClient:
    """One connection to a robot server; :meth:`request` sends a message and returns the reply.

    Connecting retries for ``wait`` seconds while the server is not up yet or busy with another
    client; every reply must arrive within ``timeout`` seconds.
    """

    def __init__(self, host: str, port: int, *, timeout: float = 30.0, wait: float = 10.0) -> None:
        self.host, self.port = host, port
        self.timeout = timeout
        self._buffer = b""
        self._next_id = 0
        deadline = time.monotonic() + wait
        while True:
            try:
                self.sock = socket.create_connection((host, port), timeout=timeout)
                self.sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                return
            except OSError as exc:
                if time.monotonic() >= deadline:
                    raise RobotServerError(f"cannot reach the robot server at {host}:{port}: "
                                           f"{exc.strerror or exc}") from None
                time.sleep(0.2)

    @property
    def name(self) -> str:
        return f"robot server {self.host}:{self.port}"

    def request(self, message: dict[str, Any]) -> dict[str, Any]:
        """Send ``message`` and return its reply; an ``error`` reply raises (its code and
        message shown on one line), a reply of another type is a :class:`BadReply`."""
        reply = self.exchange(message)
        if reply["type"] == "error":
            code, text = reply.get("code"), reply.get("message")
            if not (isinstance(code, str) and len(code) <= 40
                    and code.replace("-", "").isalpha() and code.isascii()):
                raise BadReply(f"{self.name} broke the protocol: 'code' of its error reply "
                               f"must be an error code, got {printable(code, 40)}")
            raise RobotServerError(f"{self.name}: {code}: {printable(text, 300)}", code)
        if reply["type"] != message["type"]:
            raise BadReply(f"{self.name} broke the protocol: 'type' of its reply to "
                           f"{message['type']!r} must be {message['type']!r}, got "
                           f"{printable(reply['type'], 40)}")
        return reply

    def exchange(self, message: dict[str, Any]) -> dict[str, Any]:
        """Send ``message``, return whatever reply line comes back (errors included)."""
        try:
            self.sock.settimeout(self.timeout)
            self.sock.sendall(P.encode(message))
        except OSError as exc:  # the server may have said why it closed (e.g. busy): read it
            try:
                return P.decode(self._readline())
            except (OSError, RobotServerError, P.ProtocolError):
                raise RobotServerError(f"lost the {self.name}: "
                                       f"{exc.strerror or exc}") from None
        try:
            return P.decode(self._readline())
        except P.ProtocolError as exc:
            raise BadReply(f"{self.name} sent a malformed line: {printable(str(exc))}") from None
        except OSError as exc:
            raise RobotServerError(f"lost the {self.name}: {exc.strerror or exc}") from None

    def _readline(self, seconds: float | None = None) -> bytes:
        """The next reply line: whole within ``seconds`` (default: ``timeout``) and at most
        ``MAX_LINE`` bytes, however slowly the server sends it."""
        seconds = self.timeout if seconds is None else seconds
        deadline = time.monotonic() + seconds
        while b"\n" not in self._buffer:
            if len(self._buffer) >= P.MAX_LINE:
                raise BadReply(f"{self.name} sent a line longer than {P.MAX_LINE} bytes")
            left = deadline - time.monotonic()
            if left <= 0:
                raise RobotServerError(f"robot server {self.host}:{self.port} did not finish "
                                       f"a reply within {seconds:g} s")
            self.sock.settimeout(left)
            try:
                chunk = self.sock.recv(65536)
            except TimeoutError:
                continue
            if not chunk:
                raise RobotServerError(f"the robot server {self.host}:{self.port} closed the "
                                       "connection")
            self._buffer += chunk
        line, self._buffer = self._buffer.split(b"\n", 1)
        if len(line) >= P.MAX_LINE:
            raise BadReply(f"{self.name} sent a line longer than {P.MAX_LINE} bytes")
        return line

    def close(self) -> None:
        try:
            self.sock.sendall(P.encode({"type": "bye"}))
            self._readline(1.0)
        except (OSError, RobotServerError):
            pass
        finally:
            self.sock.close()


@dataclass(frozen=True)
class RemoteWorld:
    """What the server tells of its world: name, start pose, goal rectangle, bounds."""

    name: str
    start: tuple[float, float, float]
    goal: tuple[float, float, float, float] | None
    bounds: tuple[float, float, float, float] | None

    def in_goal(self, x: float, y: float) -> bool:
        return in_rectangle(self.goal, x, y)

    @property
    def fingerprint(self) -> str:
        text = json.dumps([self.name, self.start, self.goal, self.bounds])
        return hashlib.sha256(text.encode()).hexdigest()[:16]


class Fields:
    """Checks of the fields of one reply; a violation is a :class:`BadReply` naming the field
    and the value (``robot.sonar_range_m`` for a field of a nested object)."""

    def __init__(self, client: RobotClient, reply: dict[str, Any], prefix: str = "",
                 kind: str | None = None) -> None:
        self.client, self.reply, self.prefix = client, reply, prefix
        self.kind = kind if kind is not None else printable(reply.get("type"), 40)

    def fail(self, key: str, what: str, value: object) -> NoReturn:
        raise BadReply(f"{self.client.name} broke the protocol: '{self.prefix}{key}' of its "
                       f"'{self.kind}' reply {what}, got {printable(value, 80)}; session ended")

    def get(self, key: str) -> Any:
        if key not in self.reply:
            self.fail(key, "is missing", "nothing")
        return self.reply[key]

    def number(self, key: str, low: float, high: float, value: Any = None,
               shown: str | None = None) -> float:
        value = self.get(key) if shown is None else value
        ok = not isinstance(value, bool) and isinstance(value, int | float)
        if not (ok and math.isfinite(value) and low <= value <= high):
            self.fail(shown or key, f"must be a number in [{low:g}, {high:g}]", value)
        return float(value)

    def numbers(self, key: str, count: int, low: float, high: float, value: Any = None,
                shown: str | None = None) -> list[float]:
        value = self.get(key) if shown is None else value
        shown = shown or key
        if not isinstance(value, list) or len(value) != count:
            self.fail(shown, f"must be a list of {count} numbers", value)
        return [self.number(key, low, high, v, f"{shown}[{i}]") for i, v in enumerate(value)]

    def integer(self, key: str, low: int, high: int) -> int:
        value = self.get(key)
        if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
            self.fail(key, f"must be an integer in {low}..{high}", value)
        return value

    def boolean(self, key: str) -> bool:
        value = self.get(key)
        if not isinstance(value, bool):
            self.fail(key, "must be true or false", value)
        return value

    def text(self, key: str, limit: int = 200) -> str:
        value = self.get(key)
        if not (isinstance(value, str) and 0 < len(value) <= limit and value.isprintable()):
            self.fail(key, f"must be printable text of 1 to {limit} characters", value)
        return value

    def pose(self, key: str) -> tuple[float, float, float]:
        x, y, heading = self.numbers(key, 3, -P.MAX_COORDINATE, P.MAX_COORDINATE)
        return x, y, heading

    def rectangle(self, key: str) -> tuple[float, float, float, float] | None:
        if self.get(key) is None:
            return None
        x0, y0, x1, y1 = self.numbers(key, 4, -P.MAX_COORDINATE, P.MAX_COORDINATE)
        if x0 > x1 or y0 > y1:
            self.fail(key, "must be [x0, y0, x1, y1] with x0 <= x1 and y0 <= y1",
                      self.reply[key])
        return x0, y0, x1, y1

    def inner(self, key: str) -> Fields:
        value = self.get(key)
        if not isinstance(value, dict):
            self.fail(key, "must be an object", value)
        return Fields(self.client, value, f"{self.prefix}{key}.", self.kind)


#: the largest sonar range, wheel speed, body size or control period a server may describe
MAX_DESCRIBED = 1000.0
ANGLE = 2 * math.pi


class RemoteRobot:
    """A robot server driven like the simulator (see the module docstring).

    Every field of every reply is checked (types, ranges, the onset counter never going down);
    a reply that breaks the protocol ends the session with a :class:`BadReply`. ``token``:
    the shared token to prove (default: :func:`configured_token`).
    """

    def __init__(self, host: str, port: int, robot: RobotSpec | None = None, *,
                 timeout: float = 30.0, wait: float = 10.0, token: str | None = None) -> None:
        self.robot = robot if robot is not None else RobotSpec()
        self.token = token if token is not None else configured_token()
        self.pose = np.zeros(3)
        self.distances = np.zeros(self.robot.sonarcount)
        self.bumpers = np.zeros(self.robot.bumpers)
        self._onsets = 0
        self._touching = False
        self.sonar_range = 0.0
        deadline = time.monotonic() + wait
        while True:  # a busy server is asked again until ``wait`` runs out
            self.client = RobotClient(host, port, timeout=timeout,
                                      wait=max(0.0, deadline - time.monotonic()))
            try:
                reply = self._handshake()
                break
            except RobotServerError as exc:
                self.client.sock.close()
                if exc.code != P.BUSY or time.monotonic() >= deadline:
                    raise
                time.sleep(0.5)
        self.description = reply

    def _handshake(self) -> dict[str, Any]:
        """``challenge``, then ``hello`` with the token's proof if the server asks for one; the
        hello reply checked and taken."""
        name = self.client.name
        try:
            challenge = self.client.request({"type": "challenge"})
        except RobotServerError as exc:
            if exc.code == P.UNKNOWN_TYPE:
                raise RobotServerError(f"{name} does not know the 'challenge' request: it speaks "
                                       f"protocol version 1, this senmp speaks version "
                                       f"{P.VERSION} (docs/robot-protocol.md)") from None
            raise
        fields = Fields(self.client, challenge)
        nonce = fields.text("nonce", 256)
        if not (16 <= len(nonce) and all(c in "0123456789abcdef" for c in nonce)):
            fields.fail("nonce", "must be 16 to 256 lowercase hex digits", nonce)
        hello: dict[str, Any] = {"type": "hello", "version": P.VERSION,
                                 "client": f"senmp {__version__}",
                                 "sonarcount": self.robot.sonarcount,
                                 "bumpers": self.robot.bumpers, "maxspeed": self.robot.maxspeed}
        if fields.boolean("auth"):
            if self.token is None:
                raise RobotServerError(f"{name} requires a token: give --token-file FILE or set "
                                       f"{P.TOKEN_ENV} (docs/robot-protocol.md)")
            hello["proof"] = P.proof(self.token, nonce)
        reply = self.client.request(hello)
        self._describe(reply)
        return reply

    def _describe(self, reply: dict[str, Any]) -> None:
        """Check and take the hello reply: protocol, robot, world and the first readings."""
        fields = Fields(self.client, reply)
        if reply.get("protocol") != P.PROTOCOL:
            fields.fail("protocol", f"must be {P.PROTOCOL!r}", reply.get("protocol"))
        fields.integer("version", P.VERSION, P.VERSION)
        fields.text("server")
        robot = fields.inner("robot")
        robot.text("model")
        for key in ("diameter_m", "wheel_base_m", "control_period_s"):
            robot.number(key, 0.0, MAX_DESCRIBED)
        robot.number("max_wheel_speed_mps", 0.0, self.robot.max_wheel_speed * (1 + 1e-9))
        robot.numbers("sonar_angles_rad", self.robot.sonarcount, -ANGLE, ANGLE)
        robot.number("sonar_half_cone_rad", 0.0, math.pi)
        self.sonar_range = robot.number("sonar_range_m", 0.0, MAX_DESCRIBED)
        sectors = robot.get("bumper_sectors_rad")
        if not isinstance(sectors, list) or len(sectors) != self.robot.bumpers:
            robot.fail("bumper_sectors_rad", f"must be a list of {self.robot.bumpers} pairs",
                       sectors)
        for i, pair in enumerate(sectors):
            robot.numbers("bumper_sectors_rad", 2, -ANGLE, ANGLE, pair, f"bumper_sectors_rad[{i}]")
        world = fields.inner("world")
        self.world = RemoteWorld(name=world.text("name"), start=world.pose("start"),
                                 goal=world.rectangle("goal"), bounds=world.rectangle("bounds"))
        world.integer("segments", 0, 10**15 - 1)
        self.can_reset = fields.boolean("can_reset")
        self._take(reply, first=True)

    def _take(self, reply: dict[str, Any], first: bool = False) -> int:
        """Check and take the readings of a reply; the new onsets since the previous one."""
        fields = Fields(self.client, reply)
        pose = fields.pose("pose")
        sonars = fields.numbers("sonars", self.robot.sonarcount, 0.0, self.sonar_range)
        bumpers = fields.get("bumpers")
        if not (isinstance(bumpers, list) and len(bumpers) == self.robot.bumpers and all(
                type(b) is int and b in (0, 1) for b in bumpers)):
            fields.fail("bumpers", f"must be a list of {self.robot.bumpers} values 0 or 1",
                        bumpers)
        touching = fields.boolean("touching")
        onsets = fields.integer("onsets", 0, 10**15 - 1)
        if not first and onsets < self._onsets:
            fields.fail("onsets", f"counts contact onsets since the server started and cannot "
                                  f"go down from {self._onsets}", onsets)
        new = onsets - (onsets if first else self._onsets)
        if reply["type"] == "act" and fields.integer("new_onsets", 0, 10**15 - 1) != new:
            fields.fail("new_onsets", f"must be the rise of 'onsets', {new}",
                        reply["new_onsets"])
        self.pose[:] = pose
        self.distances[:] = sonars
        self.bumpers[:] = bumpers
        self._onsets = onsets
        self._touching = touching
        return new

    def _request(self, message: dict[str, Any]) -> int:
        """Send a request, check and take its reply; a bad reply closes the connection."""
        try:
            return self._take(self.client.request(message))
        except BadReply:
            self.client.sock.close()
            raise

    @property
    def onsets(self) -> int:
        return self._onsets

    @property
    def touching(self) -> bool:
        return self._touching

    def inputs(self) -> np.ndarray:
        out = np.zeros(self.robot.n_inputs)
        normalise(np.ascontiguousarray(self.distances, dtype=np.float64),
                  self.robot.saturation_range, self.robot.closehighmeasurements, out, 0)
        out[self.robot.sonarcount:] = self.bumpers
        return out

    def step(self, left: float, right: float) -> int:
        return self._request({"type": "act", "left": float(left), "right": float(right)})

    def reset(self, pose: tuple[float, float, float] | None = None) -> None:
        message: dict[str, Any] = {"type": "reset"}
        if pose is not None:
            message["pose"] = [float(v) for v in pose]
        self._request(message)

    def state_dict(self) -> dict[str, np.ndarray]:
        return {"pose": self.pose.copy(), "bumpers": self.bumpers.copy()}

    def load_state_dict(self, state: dict[str, np.ndarray]) -> None:
        """Move the robot to the recorded pose (a server that can place it)."""
        if self.can_reset:
            self.reset(tuple(np.asarray(state["pose"], dtype=np.float64)))

    def close(self) -> None:
        self.client.close()
