"""The client side of the robot protocol: a robot behind a TCP connection.

:class:`RemoteRobot` offers the interface of :class:`~.simulator.Simulator` (``pose``,
``distances``, ``bumpers``, ``onsets``, ``step``, ``reset``, ``inputs``), so the navigation task
drives a robot server — the embedded simulator served by ``senmp robot-server``, or a bridge to
a real robot — exactly as it drives the simulator.
"""

from __future__ import annotations

import hashlib
import json
import socket
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from senmp import __version__
from senmp.errors import SenmpError
from senmp.tasks.navigation import protocol as P
from senmp.tasks.navigation.geometry import in_rectangle, normalise
from senmp.tasks.navigation.robot import RobotSpec


class RobotServerError(SenmpError):
    """The robot server cannot be reached, refused us, or broke the protocol."""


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

    def request(self, message: dict[str, Any]) -> dict[str, Any]:
        """Send ``message`` and return its reply; an ``error`` reply raises."""
        reply = self.exchange(message)
        if reply.get("type") == "error":
            raise RobotServerError(f"robot server {self.host}:{self.port}: "
                                   f"{reply.get('code')}: {reply.get('message')}")
        if reply.get("type") != message["type"]:
            raise RobotServerError(f"robot server {self.host}:{self.port} answered "
                                   f"{reply.get('type')!r} to {message['type']!r}")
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
                raise RobotServerError(f"lost the robot server {self.host}:{self.port}: "
                                       f"{exc.strerror or exc}") from None
        try:
            return P.decode(self._readline())
        except P.ProtocolError as exc:
            raise RobotServerError(f"robot server {self.host}:{self.port} sent a malformed "
                                   f"line: {exc}") from None
        except OSError as exc:
            raise RobotServerError(f"lost the robot server {self.host}:{self.port}: "
                                   f"{exc.strerror or exc}") from None

    def _readline(self, seconds: float | None = None) -> bytes:
        """The next reply line: whole within ``seconds`` (default: ``timeout``) and at most
        ``MAX_LINE`` bytes, however slowly the server sends it."""
        seconds = self.timeout if seconds is None else seconds
        deadline = time.monotonic() + seconds
        while b"\n" not in self._buffer:
            if len(self._buffer) >= P.MAX_LINE:
                raise RobotServerError(f"robot server {self.host}:{self.port} sent a line "
                                       f"longer than {P.MAX_LINE} bytes")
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


class RemoteRobot:
    """A robot server driven like the simulator (see the module docstring)."""

    def __init__(self, host: str, port: int, robot: RobotSpec | None = None, *,
                 timeout: float = 30.0, wait: float = 10.0) -> None:
        self.robot = robot if robot is not None else RobotSpec()
        hello = {"type": "hello", "version": P.VERSION, "client": f"senmp {__version__}",
                 "sonarcount": self.robot.sonarcount, "bumpers": self.robot.bumpers,
                 "maxspeed": self.robot.maxspeed}
        deadline = time.monotonic() + wait
        while True:  # a busy server is asked again until ``wait`` runs out
            self.client = RobotClient(host, port, timeout=timeout,
                                      wait=max(0.0, deadline - time.monotonic()))
            try:
                reply = self.client.request(hello)
                break
            except RobotServerError as exc:
                self.client.sock.close()
                if "busy" not in str(exc) or time.monotonic() >= deadline:
                    raise
                time.sleep(0.5)
        self.description = reply
        world = reply.get("world") or {}
        try:
            start = tuple(float(v) for v in world["start"])
            goal = world.get("goal")
            bounds = world.get("bounds")
            self.world = RemoteWorld(
                name=str(world.get("name", f"{host}:{port}")), start=start,  # type: ignore[arg-type]
                goal=tuple(float(v) for v in goal) if goal else None,  # type: ignore[arg-type]
                bounds=tuple(float(v) for v in bounds) if bounds else None,  # type: ignore[arg-type]
            )
        except (KeyError, TypeError, ValueError):
            raise RobotServerError(f"robot server {host}:{port}: the hello reply lacks the "
                                   "world's start pose") from None
        self.can_reset = bool(reply.get("can_reset", False))
        self.pose = np.zeros(3)
        self.distances = np.zeros(self.robot.sonarcount)
        self.bumpers = np.zeros(self.robot.bumpers)
        self._onsets = 0
        self._touching = False
        self._take(reply)

    def _take(self, reply: dict[str, Any]) -> None:
        try:
            pose = np.asarray(reply["pose"], dtype=np.float64)
            sonars = np.asarray(reply["sonars"], dtype=np.float64)
            bumpers = np.asarray(reply["bumpers"], dtype=np.float64)
            onsets = int(reply["onsets"])
        except (KeyError, TypeError, ValueError):
            raise RobotServerError("robot server: a reply lacks pose, sonars, bumpers or "
                                   "onsets") from None
        if pose.shape != (3,) or sonars.shape != self.distances.shape or (
                bumpers.shape != self.bumpers.shape):
            raise RobotServerError(f"robot server: expected {self.distances.size} sonars and "
                                   f"{self.bumpers.size} bumpers, got {sonars.size} and "
                                   f"{bumpers.size}")
        self.pose[:] = pose
        self.distances[:] = sonars
        self.bumpers[:] = bumpers
        self._onsets = onsets
        self._touching = bool(reply.get("touching", False))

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
        before = self._onsets
        self._take(self.client.request({"type": "act", "left": float(left),
                                        "right": float(right)}))
        return self._onsets - before

    def reset(self, pose: tuple[float, float, float] | None = None) -> None:
        message: dict[str, Any] = {"type": "reset"}
        if pose is not None:
            message["pose"] = [float(v) for v in pose]
        self._take(self.client.request(message))

    def refresh(self) -> None:
        self._take(self.client.request({"type": "sense"}))

    def state_dict(self) -> dict[str, np.ndarray]:
        return {"pose": self.pose.copy(), "bumpers": self.bumpers.copy()}

    def load_state_dict(self, state: dict[str, np.ndarray]) -> None:
        """Move the robot to the recorded pose (a server that can place it)."""
        if self.can_reset:
            self.reset(tuple(np.asarray(state["pose"], dtype=np.float64)))

    def close(self) -> None:
        self.client.close()
