"""The robot server: the simulator behind the robot protocol, over TCP.

One robot, one client at a time: a client that connects while another holds the robot is
answered ``busy`` and disconnected. The robot stays where the last client left it. A session
ends with ``bye``, when the client vanishes, when it stays silent for ``idle_timeout`` seconds,
when it takes more than ``read_timeout`` seconds to finish a line it started, or
``max_session`` seconds after it connected; the server then serves the next client. Malformed
or unknown messages are answered with an error and the session carries on.

With a shared ``token`` (required to listen beyond loopback) a client must first ask for a
``challenge`` and answer it in its ``hello`` within ``read_timeout`` seconds of connecting;
anything else before that is answered ``unauthorized`` and the connection closed.
"""

from __future__ import annotations

import contextlib
import ipaddress
import logging
import math
import secrets
import socket
import threading
import time
from typing import Any

import numpy as np

from senmp import __version__
from senmp.errors import SenmpError
from senmp.tasks.navigation import protocol as P
from senmp.tasks.navigation.robot import RobotError, RobotSpec
from senmp.tasks.navigation.simulator import Simulator
from senmp.tasks.navigation.world import World

log = logging.getLogger("senmp.robot_server")

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 7020
HARDWARE_MAXSPEED = 400.0  # Nomad units (≈ 1.0 m/s): the top speed a client may ask for
MAX_RAYS = 64  # rays per sonar cone
MAX_TIMEOUT = 86_400.0  # seconds: the longest idle or read timeout (one day)
DEFAULT_MAX_SESSION = 86_400.0  # seconds: a session's default longest life (one day)
MAX_SESSION = 30 * 86_400.0  # seconds: the longest max_session (30 days)


class ServerError(SenmpError, ValueError):
    """Settings the robot server cannot run with."""

    exit_code = 2


def check_timeout(name: str, seconds: float, high: float = MAX_TIMEOUT) -> float:
    """``seconds`` if it is a number in (0, high]; :class:`ServerError` otherwise."""
    if isinstance(seconds, bool) or not isinstance(seconds, int | float) or not (
            0 < seconds <= high):
        raise ServerError(f"{name} must be a number of seconds in (0, {high:g}], "
                          f"not {seconds!r}")
    return float(seconds)


def is_loopback(host: str) -> bool:
    """Whether every address ``host`` stands for is a loopback one (127.0.0.0/8, ::1): only
    processes on this machine can reach a server bound there. A name is looked up locally
    (``localhost``); one that cannot be resolved, ``0.0.0.0`` and ``::`` are not loopback."""
    def loopback(text: str) -> bool:
        try:
            address = ipaddress.ip_address(text.split("%", 1)[0])
        except ValueError:
            return False
        if isinstance(address, ipaddress.IPv6Address) and address.ipv4_mapped is not None:
            address = address.ipv4_mapped
        return address.is_loopback

    bare = host.strip("[]")
    try:
        ipaddress.ip_address(bare.split("%", 1)[0])
    except ValueError:
        pass
    else:
        return loopback(bare)
    try:
        infos = socket.getaddrinfo(host, None, type=socket.SOCK_STREAM)
    except (OSError, UnicodeError):
        return False
    return bool(infos) and all(loopback(str(info[4][0])) for info in infos)


class _Closed(Exception):
    """The session is over (client gone, timed out or said bye)."""


class RobotServer:
    """Serve ``world``'s simulated robot on ``host:port`` (port 0: any free port).

    ``token``: the shared secret a client must prove it knows (docs/robot-protocol.md); without
    one the server refuses to listen on an address beyond loopback, before binding it.
    """

    def __init__(self, world: World, host: str = DEFAULT_HOST, port: int = DEFAULT_PORT, *,
                 idle_timeout: float = 300.0, read_timeout: float = 10.0, rays: int = 5,
                 max_speed: float = HARDWARE_MAXSPEED, token: str | None = None,
                 max_session: float = DEFAULT_MAX_SESSION) -> None:
        self.world = world
        self.idle_timeout = check_timeout("idle_timeout", idle_timeout)
        self.read_timeout = check_timeout("read_timeout", read_timeout)
        self.max_session = check_timeout("max_session", max_session, MAX_SESSION)
        if token is not None and not isinstance(token, str):
            raise ServerError(f"token must be a string, not {type(token).__name__}")
        self.token = None if token is None else P.check_token(token, "token")
        self.loopback = is_loopback(host)
        if not self.loopback and self.token is None:
            raise ServerError(f"refusing to serve the robot on {host!r} without a token: beyond "
                              f"loopback anyone who reaches the port could drive it; give "
                              f"--token-file FILE or set {P.TOKEN_ENV} (docs/robot-protocol.md)")
        if isinstance(rays, bool) or not isinstance(rays, int) or not 1 <= rays <= MAX_RAYS:
            raise ServerError(f"rays must be an integer in 1..{MAX_RAYS}, not {rays!r}")
        if isinstance(max_speed, bool) or not (
                isinstance(max_speed, int | float) and math.isfinite(max_speed) and max_speed > 0):
            raise ServerError(f"max_speed must be a positive number, not {max_speed!r}")
        self.rays = rays
        self.max_speed = float(max_speed)
        self._robot_lock = threading.Lock()
        self._pose = np.array(world.start, dtype=np.float64)
        self._onsets = 0
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self._listener = socket.create_server((host, port), reuse_port=False)
        self._listener.settimeout(0.2)
        self.sessions_served = 0

    @property
    def address(self) -> tuple[str, int]:
        host, port = self._listener.getsockname()[:2]
        return host, port

    # -- lifecycle -----------------------------------------------------------------------------

    def serve_forever(self) -> None:
        """Accept clients until :meth:`close`."""
        try:
            while not self._stop.is_set():
                try:
                    conn, peer = self._listener.accept()
                except TimeoutError:
                    continue
                except OSError:
                    if self._stop.is_set():
                        break
                    raise
                thread = threading.Thread(target=self._connection, args=(conn, peer),
                                          daemon=True, name=f"robot-session-{peer[1]}")
                thread.start()
                self._threads = [t for t in self._threads if t.is_alive()] + [thread]
        finally:
            self._listener.close()

    def start(self) -> threading.Thread:
        """Serve in a background thread (for tests and notebooks)."""
        thread = threading.Thread(target=self.serve_forever, daemon=True, name="robot-server")
        thread.start()
        return thread

    def close(self) -> None:
        self._stop.set()
        with contextlib.suppress(OSError):
            self._listener.close()
        for thread in self._threads:
            thread.join(timeout=2.0)

    # -- one connection ------------------------------------------------------------------------

    def _connection(self, conn: socket.socket, peer: tuple) -> None:
        connected = time.monotonic()
        with conn:
            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            if not self._robot_lock.acquire(blocking=False):
                log.info("refused %s: the robot is busy", peer)
                with contextlib.suppress(OSError):
                    conn.sendall(P.encode(P.error(P.BUSY, "the robot is serving another client; "
                                                          "try again when it has finished")))
                return
            session = _Session(self, conn, peer, connected)
            try:
                log.info("session with %s", peer)
                session.run()
            finally:
                self.sessions_served += 1
                self._robot_lock.release()
                log.info("session with %s ended", peer)
            if session.linger:
                session.close_gently()


class _Session:
    def __init__(self, server: RobotServer, conn: socket.socket, peer: tuple = ("?", 0),
                 connected: float | None = None) -> None:
        self.server = server
        self.conn = conn
        self.peer = peer
        self.connected = time.monotonic() if connected is None else connected
        self.buffer = bytearray()
        self.sim: Simulator | None = None
        self.linger = False  # the session was closed by the server, the client may still send
        self.authenticated = server.token is None
        self.nonce: str | None = None  # of the last challenge, until a hello used it

    def run(self) -> None:
        try:
            while not self.server._stop.is_set():
                line = self._readline()
                if line is None:  # an over-long line, answered
                    if not self.authenticated:
                        log.warning("refused %s: a line longer than %d bytes", self.peer,
                                    P.MAX_LINE)
                        self.linger = True
                        break
                    continue
                reply, done = self._handle(line)
                self._send(reply)
                if done:
                    break
        except _Closed:
            pass
        finally:
            if self.sim is not None:  # the robot stays where this client left it
                self.server._pose[:] = self.sim.pose
                self.server._onsets = self.sim.onsets

    # -- lines ---------------------------------------------------------------------------------

    def _send(self, message: dict[str, Any]) -> None:
        """Send one line; a client that does not read it within the read timeout is dropped."""
        try:
            self.conn.settimeout(self.server.read_timeout)
            self.conn.sendall(P.encode(message))
        except OSError:
            raise _Closed from None

    def _readline(self) -> bytes | None:
        """The next line; None after answering an over-long one. Raises :class:`_Closed`.

        Before a line's first byte the idle timeout runs; from its first byte the whole line,
        however slowly it drips in, must arrive within the read timeout. An over-long line is
        answered at once and the rest of it discarded, still within the same deadline.
        """
        idle_since = time.monotonic()
        began = idle_since if self.buffer else None
        overlong = False
        scanned = 0  # bytes of the buffer known to hold no newline
        while True:
            self._check_deadlines()
            end = self.buffer.find(b"\n", scanned)
            if end >= 0:
                line = bytes(self.buffer[:end])
                del self.buffer[:end + 1]
                if overlong or len(line) >= P.MAX_LINE:
                    if not overlong:
                        self._send(P.error(P.MALFORMED, f"line longer than {P.MAX_LINE} bytes"))
                    return None
                return line
            if len(self.buffer) >= P.MAX_LINE:  # no room left for the newline
                if not overlong:
                    self._send(P.error(P.MALFORMED, f"line longer than {P.MAX_LINE} bytes"))
                    overlong = True
                self.buffer.clear()
            scanned = len(self.buffer)
            now = time.monotonic()
            if began is None:
                kind, limit, left = "idle", self.server.idle_timeout, (
                    idle_since + self.server.idle_timeout - now)
            else:
                kind, limit, left = "read", self.server.read_timeout, (
                    began + self.server.read_timeout - now)
            if left <= 0:
                self._timeout(kind, limit)
            left = min(left, *(end - now for end, _, _ in self._deadlines()))
            if left <= 0:
                continue  # a session deadline: answered at the top of the loop
            chunk = self._recv(min(left, 0.5))  # wake up now and then to notice close()
            if chunk and began is None:
                began = time.monotonic()
            self.buffer += chunk

    def _recv(self, seconds: float) -> bytes:
        """Bytes that arrive within ``seconds`` (maybe none). Raises :class:`_Closed`."""
        self.conn.settimeout(seconds)
        try:
            chunk = self.conn.recv(65536)
        except TimeoutError:
            if self.server._stop.is_set():
                raise _Closed from None
            return b""
        except OSError:
            raise _Closed from None
        if not chunk:
            raise _Closed
        return chunk

    def _deadlines(self) -> list[tuple[float, str, float]]:
        """The session's own deadlines as (monotonic time, kind, seconds): its maximum length,
        and with a token, the handshake until a hello proved it."""
        out = [(self.connected + self.server.max_session, "session", self.server.max_session)]
        if not self.authenticated:
            out.append((self.connected + self.server.read_timeout, "handshake",
                        self.server.read_timeout))
        return out

    def _check_deadlines(self) -> None:
        now = time.monotonic()
        for end, kind, seconds in self._deadlines():
            if now >= end:
                self._timeout(kind, seconds)

    def _timeout(self, what: str, seconds: float) -> None:
        message = {
            "idle": f"idle timeout: no request for {seconds:g} s",
            "read": f"read timeout: a line took longer than {seconds:g} s",
            "session": f"session limit: the session reached the server's maximum of "
                       f"{seconds:g} s (--max-session)",
            "handshake": f"handshake timeout: no hello with the token's proof within "
                         f"{seconds:g} s of connecting",
        }[what]
        if what in ("session", "handshake"):
            log.warning("ended the session with %s: %s", self.peer, message)
        with contextlib.suppress(_Closed):
            self._send(P.error(P.TIMEOUT, message + "; closing the session"))
            self.linger = True
        raise _Closed

    def close_gently(self, seconds: float = 0.5) -> None:
        """Half-close and read away what the client still sends, for at most ``seconds``:
        closing with unread bytes would reset the connection and lose the last reply."""
        with contextlib.suppress(OSError):
            self.conn.shutdown(socket.SHUT_WR)
        deadline = time.monotonic() + seconds
        with contextlib.suppress(_Closed):
            while (left := deadline - time.monotonic()) > 0:
                self._recv(left)

    # -- messages ------------------------------------------------------------------------------

    def _handle(self, line: bytes) -> tuple[dict[str, Any], bool]:
        """The reply to ``line`` and whether the session ends with it. Before a server with a
        token has seen a proven hello, every error ends the session."""
        reply, done = self._answer(line)
        if not self.authenticated and reply["type"] == "error":
            log.warning("refused %s: %s: %s", self.peer, reply["code"], reply["message"])
            self.linger = True
            return reply, True
        return reply, done

    def _answer(self, line: bytes) -> tuple[dict[str, Any], bool]:
        request: dict[str, Any] | None = None
        try:
            if not line.strip():
                raise P.ProtocolError(P.MALFORMED, "empty line")
            request = P.decode(line)
            kind = request["type"]
            if kind not in P.REQUESTS:
                raise P.ProtocolError(P.UNKNOWN_TYPE, f"unknown message type "
                                                      f"{P.shorten(repr(kind))} (known: "
                                                      f"{', '.join(P.REQUESTS)})")
            if kind == "bye":
                return self._reply(request, {"type": "bye"}), True
            if kind == "challenge":
                return self._reply(request, self._challenge()), False
            if kind == "hello":
                return self._reply(request, self._hello(request)), False
            if not self.authenticated:
                raise P.ProtocolError(P.UNAUTHORIZED, f"this server needs a token: ask for a "
                                                      f"'challenge', then send 'hello' with "
                                                      f"its 'proof' before '{kind}'")
            if self.sim is None:
                raise P.ProtocolError(P.NO_HELLO, f"send 'hello' before '{kind}'")
            body = getattr(self, f"_{kind}")(request)
            return self._reply(request, body), False
        except P.ProtocolError as exc:
            return P.error(exc.code, str(exc), request), False
        except RobotError as exc:
            return P.error(P.BAD_REQUEST, str(exc), request), False

    @staticmethod
    def _reply(request: dict[str, Any], body: dict[str, Any]) -> dict[str, Any]:
        if "id" in request:
            body["id"] = request["id"]
        return body

    def _readings(self) -> dict[str, Any]:
        sim = self.sim
        assert sim is not None
        return {"pose": [float(v) for v in sim.pose],
                "sonars": [float(d) for d in sim.distances],
                "bumpers": [int(b) for b in sim.bumpers],
                "touching": sim.touching, "onsets": sim.onsets}

    def _hello(self, request: dict[str, Any]) -> dict[str, Any]:
        version = request.get("version", P.VERSION)
        shown = P.shorten(repr(version))
        if isinstance(version, bool) or not isinstance(version, int):
            raise P.ProtocolError(P.BAD_REQUEST, f"'version' must be an integer (this server "
                                                 f"speaks {P.VERSION}), not {shown}")
        if version != P.VERSION:
            raise P.ProtocolError(P.BAD_VERSION, f"this server speaks version {P.VERSION}, "
                                                 f"not {shown} (version 2 added the "
                                                 "'challenge' handshake; docs/robot-protocol.md)")
        if not self.authenticated:
            self._authenticate(request)
        sonarcount = P.integer(request, "sonarcount", 7, 1, 16)
        bumpers = P.integer(request, "bumpers", 2, 0, 4)
        if bumpers not in (0, 2, 4):
            raise P.ProtocolError(P.BAD_REQUEST, f"'bumpers' must be 0, 2 or 4, got {bumpers}")
        maxspeed = P.number(request, "maxspeed", 200.0)
        if maxspeed <= 0:
            raise P.ProtocolError(P.BAD_REQUEST, f"'maxspeed' must be positive, got {maxspeed}")
        spec = RobotSpec(sonarcount=sonarcount, bumpers=bumpers,
                         maxspeed=min(maxspeed, self.server.max_speed), rays=self.server.rays)
        if self.sim is not None:
            self.server._pose[:] = self.sim.pose
            self.server._onsets = self.sim.onsets
        sim = Simulator(self.server.world, spec, pose=tuple(self.server._pose))
        sim.flags[1] = self.server._onsets
        self.sim = sim
        return {"type": "hello", "protocol": P.PROTOCOL, "version": P.VERSION,
                "server": f"senmp {__version__}", "robot": spec.describe(),
                "world": self.server.world.describe(), "can_reset": True,
                **self._readings()}

    def _challenge(self) -> dict[str, Any]:
        self.nonce = secrets.token_hex(P.NONCE_BYTES)
        return {"type": "challenge", "protocol": P.PROTOCOL, "version": P.VERSION,
                "nonce": self.nonce, "auth": self.server.token is not None}

    def _authenticate(self, request: dict[str, Any]) -> None:
        """Accept the hello's ``proof`` of the last challenge's nonce (used once) or refuse."""
        token, nonce, self.nonce = self.server.token, self.nonce, None
        assert token is not None
        if nonce is None:
            raise P.ProtocolError(P.UNAUTHORIZED, "this server needs a token: ask for a "
                                                  "'challenge' before 'hello'")
        if "proof" not in request:
            raise P.ProtocolError(P.UNAUTHORIZED, "this server needs a token: 'hello' lacks "
                                                  "the 'proof' of the challenge")
        if not P.proof_matches(token, nonce, request["proof"]):
            raise P.ProtocolError(P.UNAUTHORIZED, "wrong token: the 'proof' does not match "
                                                  "the challenge")
        self.authenticated = True

    def _reset(self, request: dict[str, Any]) -> dict[str, Any]:
        assert self.sim is not None
        pose = P.pose_field(request)
        self.sim.reset(pose)
        return {"type": "reset", **self._readings()}

    def _sense(self, request: dict[str, Any]) -> dict[str, Any]:
        return {"type": "sense", **self._readings()}

    def _pose(self, request: dict[str, Any]) -> dict[str, Any]:
        return {"type": "pose", **self._readings()}

    def _act(self, request: dict[str, Any]) -> dict[str, Any]:
        assert self.sim is not None
        left = P.number(request, "left")
        right = P.number(request, "right")
        new = self.sim.step(left, right)
        return {"type": "act", "new_onsets": new, **self._readings()}
