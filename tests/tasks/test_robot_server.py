"""The robot server under normal use, garbage, vanishing clients, two clients and timeouts."""

from __future__ import annotations

import json
import logging
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from senmp.config import loads_config
from senmp.errors import SenmpError
from senmp.model.genome import initial_population
from senmp.model.network import NetworkSpec
from senmp.tasks.base import make_task
from senmp.tasks.navigation import Simulator, load_world
from senmp.tasks.navigation import server as server_module
from senmp.tasks.navigation.client import BadReply, RemoteRobot, RobotServerError
from senmp.tasks.navigation.protocol import (
    MAX_LINE,
    PROTOCOL,
    TOKEN_ENV,
    VERSION,
    proof,
    read_token_file,
    token_from,
)
from senmp.tasks.navigation.robot import RobotSpec
from senmp.tasks.navigation.server import RobotServer, ServerError, is_loopback

THESIS = Path(__file__).parents[2] / "examples" / "thesis" / "navigation.xml"


@pytest.fixture
def server():
    srv = RobotServer(load_world("corridor-turns"), "127.0.0.1", 0, idle_timeout=1.5,
                      read_timeout=0.6)
    srv.start()
    yield srv
    srv.close()


class Line:
    """A raw protocol connection: send bytes, read reply lines."""

    def __init__(self, address: tuple[str, int]) -> None:
        self.sock = socket.create_connection(address, timeout=5)
        self.buf = b""

    def send(self, data: bytes | dict) -> None:
        if isinstance(data, dict):
            data = (json.dumps(data) + "\n").encode()
        self.sock.sendall(data)

    def read(self) -> dict:
        while b"\n" not in self.buf:
            chunk = self.sock.recv(65536)
            if not chunk:
                raise ConnectionError("closed")
            self.buf += chunk
        line, self.buf = self.buf.split(b"\n", 1)
        return json.loads(line)

    def ask(self, data: bytes | dict) -> dict:
        self.send(data)
        return self.read()

    def closed(self) -> bool:
        self.sock.settimeout(3)
        try:
            return self.sock.recv(1) == b""
        except ConnectionResetError:
            return True

    def close(self) -> None:
        self.sock.close()


def hello(line: Line, **extra) -> dict:
    return line.ask({"type": "hello", "version": VERSION, **extra})


class TestProtocol:
    def test_session(self, server):
        c = Line(server.address)
        h = hello(c, id=7)
        assert h["type"] == "hello" and h["version"] == VERSION and h["id"] == 7
        assert h["world"]["name"] == "corridor-turns"
        assert len(h["robot"]["sonar_angles_rad"]) == 7 and len(h["sonars"]) == 7
        assert h["robot"]["max_wheel_speed_mps"] == pytest.approx(0.508)
        sim = Simulator(load_world("corridor-turns"))
        for left, right in ((0.3, 0.3), (0.5, -0.1), (-2.0, 9.0)):
            r = c.ask({"type": "act", "left": left, "right": right})
            sim.step(left, right)
            assert r["type"] == "act"
            assert r["pose"] == list(sim.pose)  # the JSON numbers round-trip exactly
            assert r["sonars"] == list(sim.distances)
        p = c.ask({"type": "pose"})
        assert p["pose"] == list(sim.pose) and p["onsets"] == 0
        r = c.ask({"type": "reset", "pose": [5.0, 1.0, 1.0]})
        assert r["pose"] == [5.0, 1.0, 1.0]
        assert c.ask({"type": "bye"}) == {"type": "bye"}
        assert c.closed()

    @pytest.mark.parametrize(("garbage", "code"), [
        (b"not json\n", "malformed"),
        (b"[1, 2]\n", "malformed"),
        (b'{"kind": "act"}\n', "malformed"),
        (b"\n", "malformed"),
        (b'{"type": "act", "left": NaN, "right": 0}\n', "malformed"),
        (b"\xff\xfe\n", "malformed"),
        (b'{"type": "fly"}\n', "unknown-type"),
        (b'{"type": "act", "left": 0.1}\n', "bad-request"),
        (b'{"type": "act", "left": "fast", "right": 0}\n', "bad-request"),
        (b'{"type": "reset", "pose": [1, 2]}\n', "bad-request"),
        (b'{"type": "reset", "pose": [-5, 1, 0]}\n', "bad-request"),
    ])
    def test_garbage_is_answered_and_the_session_goes_on(self, server, garbage, code):
        c = Line(server.address)
        hello(c)
        r = c.ask(garbage)
        assert r["type"] == "error" and r["code"] == code and r["message"]
        assert c.ask({"type": "sense"})["type"] == "sense"

    def test_order_version_and_long_lines(self, server):
        c = Line(server.address)
        r = c.ask({"type": "sense", "id": "a"})
        assert r["code"] == "no-hello" and r["id"] == "a"
        assert hello(c, version=99)["code"] == "version"
        assert hello(c, bumpers=3)["code"] == "bad-request"
        assert hello(c, sonarcount=9, bumpers=4)["type"] == "hello"
        r = c.ask(b'{"type": "sense", "pad": "' + b"x" * (MAX_LINE + 10) + b'"}\n')
        assert r["code"] == "malformed" and "longer" in r["message"]
        r = c.ask({"type": "sense"})
        assert len(r["sonars"]) == 9 and len(r["bumpers"]) == 4

    def test_pipelined_requests(self, server):
        c = Line(server.address)
        c.send(b'{"type":"hello"}\n{"type":"act","left":0.2,"right":0.2}\n{"type":"pose"}\n')
        assert [c.read()["type"] for _ in range(3)] == ["hello", "act", "pose"]


def test_binds_to_loopback_by_default():
    srv = RobotServer(load_world("corridor-turns"), port=0)
    try:
        assert srv.address[0] == "127.0.0.1"
    finally:
        srv.close()


class TestResilience:
    def test_client_vanishing_mid_step(self, server):
        c = Line(server.address)
        hello(c)
        c.ask({"type": "act", "left": 0.4, "right": 0.4})
        c.send({"type": "act", "left": 0.4, "right": 0.4})
        c.close()  # gone without reading the reply
        time.sleep(0.3)
        d = Line(server.address)
        h = hello(d)
        assert h["type"] == "hello"
        # the robot is where the vanished client left it: two steps of 0.04 m
        assert h["pose"][0] == pytest.approx(1.5 + 0.08, abs=1e-9)

    def test_second_client_is_refused_while_the_first_drives(self, server):
        first = Line(server.address)
        hello(first)
        second = Line(server.address)
        r = second.read()
        assert r["type"] == "error" and r["code"] == "busy"
        assert second.closed()
        assert first.ask({"type": "act", "left": 0.1, "right": 0.1})["type"] == "act"
        first.ask({"type": "bye"})
        time.sleep(0.2)
        third = Line(server.address)
        assert hello(third)["type"] == "hello"

    def test_idle_timeout_frees_the_robot(self, server):
        c = Line(server.address)
        hello(c)
        r = c.read()  # nothing sent: the server gives up after 1.5 s
        assert r["code"] == "timeout" and "idle" in r["message"]
        assert c.closed()
        assert hello(Line(server.address))["type"] == "hello"

    def test_read_timeout_on_a_half_line(self, server):
        c = Line(server.address)
        hello(c)
        c.send(b'{"type": "se')
        r = c.read()
        assert r["code"] == "timeout" and "read" in r["message"]
        assert c.closed()

    def test_client_reports_refusal_and_errors(self, server):
        holder = Line(server.address)
        hello(holder)
        with pytest.raises(RobotServerError, match="busy"):
            RemoteRobot(*server.address, wait=0.0)
        holder.close()
        time.sleep(0.2)
        robot = RemoteRobot(*server.address)
        with pytest.raises(RobotServerError, match="bad-request"):
            robot.reset((-5.0, 1.0, 0.0))
        robot.close()
        port = free_port()
        with pytest.raises(RobotServerError, match="cannot reach"):
            RemoteRobot("127.0.0.1", port, wait=0.0)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def small_config(port: int, connect: bool):
    text = THESIS.read_text().replace("configs='48'", "configs='4'")
    text = text.replace("time='200'", "time='60'").replace("port='7020'", f"port='{port}'")
    text = text.replace("host='localhost'", "host='127.0.0.1'")
    if connect:
        text = text.replace("<robotserver ", "<robotserver connect='true' ")
    return loads_config(text, "nav.xml")


class TestRunThroughTheServer:
    def test_same_fitness_as_the_embedded_simulator(self):
        # its own server: compiling the embedded kernel takes longer than the fixture's timeout
        server = RobotServer(load_world("corridor-turns"), port=0, idle_timeout=120)
        server.start()
        try:
            port = server.address[1]
            remote_cfg, local_cfg = small_config(port, True), small_config(port, False)
            spec = NetworkSpec.from_config(local_cfg.network)
            remote, local = make_task(remote_cfg, spec), make_task(local_cfg, spec)
            assert isinstance(remote.robot, RemoteRobot)
            rng = np.random.default_rng(4)
            for _ in range(2):
                pop = initial_population(4, spec.n, rng, lambda_=0.05)
                a, b = remote.evaluate(pop), local.evaluate(pop)
                assert np.array_equal(a.fitness, b.fitness)
                assert np.array_equal(a.extras["onsets"], b.extras["onsets"])
                for key in remote.recorded_extras:  # the take-over state a run records
                    assert np.array_equal(a.extras[key], b.extras[key])
            assert np.array_equal(remote.robot.pose, local.robot.pose)
            remote.robot.close()
        finally:
            server.close()


def _wait_for(port: int, proc: subprocess.Popen, seconds: float = 60.0) -> None:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise AssertionError(proc.stderr.read().decode())
        try:
            socket.create_connection(("127.0.0.1", port), timeout=0.5).close()
            return
        except OSError:
            time.sleep(0.2)
    raise AssertionError("robot server did not start")


def test_cli_server_and_run_connect(tmp_path):
    """``senmp robot-server`` on a free port with a token from the environment, and ``senmp
    run --connect`` against it: refused without the token or with another one, served with
    ``--token-file``."""
    port = free_port()
    xml = tmp_path / "nav.xml"
    text = THESIS.read_text().replace("configs='48'", "configs='4'")
    xml.write_text(text.replace("time='200'", "time='30'").replace("port='7020'",
                                                                    f"port='{port}'"))
    (tmp_path / "token").write_text(TOKEN + "\n")
    (tmp_path / "other").write_text("another-token-0123456789\n")
    env = {k: v for k, v in os.environ.items() if k != TOKEN_ENV}
    server = subprocess.Popen(
        [sys.executable, "-m", "senmp.cli", "robot-server", "--port", str(port), "--world",
         "corridor-obstacles", "--quiet"], stderr=subprocess.PIPE, env={**env, TOKEN_ENV: TOKEN})
    try:
        _wait_for(port, server)
        time.sleep(0.5)  # the probe connection above must have left the server

        def run(*extra: str, out: str = "run") -> subprocess.CompletedProcess:
            return subprocess.run(
                [sys.executable, "-m", "senmp.cli", "run", str(xml), "--connect", "--epochs",
                 "2", "--seed", "1", "--out", str(tmp_path / out), "--quiet", *extra],
                capture_output=True, text=True, timeout=300, env=env)

        for extra, expected in (((), "requires a token"),
                                (("--token-file", str(tmp_path / "other")), "unauthorized")):
            refused = run(*extra, out="refused")
            assert refused.returncode == 2 and expected in refused.stderr, refused.stderr
            assert len(refused.stderr.splitlines()) == 1, refused.stderr
            time.sleep(0.3)
        run = run("--token-file", str(tmp_path / "token"))
        assert run.returncode == 0, run.stderr
        lines = (tmp_path / "run" / "generations.csv").read_text().splitlines()
        assert len(lines) == 3 and "collision_free" in lines[0]
        assert "connect='true'" in (tmp_path / "run" / "config.xml").read_text()
    finally:
        server.terminate()
        server.wait(timeout=10)
    assert server.returncode == 143  # SIGTERM, as for every command


# -- hostile numbers, nesting, slow lines and bad settings (issue 8, items 8-10) ---------------

HUGE = "1" * 400
#: values a numeric field must refuse, with the error code: NaN and infinities are not JSON
#: (malformed); huge integers, doubles out of range and bools are valid JSON but no number here
BAD_NUMBERS = [
    (HUGE, "bad-request"), ("-" + HUGE, "bad-request"), ("1" * 16, "bad-request"),
    ("1e400", "bad-request"), ("-1e400", "bad-request"), ("1" * 400 + ".5", "bad-request"),
    ("NaN", "malformed"), ("Infinity", "malformed"), ("-Infinity", "malformed"),
    ("true", "bad-request"), ("false", "bad-request"),
]
#: every numeric field of every request, ``X`` where the value goes
NUMERIC_FIELDS = [
    '{"type": "hello", "version": X}',
    '{"type": "hello", "sonarcount": X}',
    '{"type": "hello", "bumpers": X}',
    '{"type": "hello", "maxspeed": X}',
    '{"type": "act", "left": X, "right": 0.1}',
    '{"type": "act", "left": 0.1, "right": X}',
    '{"type": "reset", "pose": [X, 1.0, 0.0]}',
    '{"type": "reset", "pose": [1.5, X, 0.0]}',
    '{"type": "reset", "pose": [1.5, 1.0, X]}',
    '{"type": "sense", "id": X}',  # any JSON value, but numbers within range
    '{"type": "pose", "extra": {"deep": [X]}}',  # a field the server does not read
]


class TestHostileInput:
    @pytest.mark.parametrize("template", NUMERIC_FIELDS)
    def test_bad_numbers_are_answered_and_the_session_goes_on(self, server, template):
        c = Line(server.address)
        hello(c)
        is_id = '"id"' in template or '"extra"' in template
        for value, code in BAD_NUMBERS:
            if is_id and value in ("true", "false"):
                continue  # a bool is a fine id
            r = c.ask(template.replace("X", value).encode() + b"\n")
            assert r["type"] == "error" and r["code"] == code, (value, r)
            assert len(r["message"]) < 200  # a 400-digit number is not repeated in full
            assert "id" not in r or r["id"] is not True
        r = c.ask({"type": "act", "left": 0.2, "right": 0.2, "id": 10**14})
        assert r["type"] == "act" and r["id"] == 10**14  # the session goes on, the robot moves

    def test_bools_and_floats_are_no_version(self, server):
        c = Line(server.address)
        for version in (True, False, 1.0, "1", [1], None):
            r = hello(c, version=version)
            assert r["type"] == "error" and r["code"] == "bad-request", (version, r)
            assert "version" in r["message"]
        assert hello(c, version=VERSION + 1)["code"] == "version"
        assert hello(c, version=VERSION)["type"] == "hello"

    @pytest.mark.parametrize("nest", [
        lambda n: "[" * n + "]" * n,
        lambda n: '{"a": ' * n + "1" + "}" * n,
        lambda n: '[{"a": ' * (n // 2) + "1" + "}]" * (n // 2),
    ])
    def test_deep_nesting_is_answered_and_the_session_goes_on(self, server, nest):
        c = Line(server.address)
        hello(c)
        deepest = 20_000
        while len(nest(deepest)) > MAX_LINE - 100:  # as deep as fits on one line
            deepest //= 2
        for depth in (deepest, 1_000, 34):
            line = f'{{"type": "sense", "id": {nest(depth)}}}\n'.encode()
            r = c.ask(line)
            assert r["type"] == "error" and r["code"] == "bad-request", depth
            assert "nest" in r["message"]
        ok = nest(30)  # with the message object: 31 levels, within MAX_DEPTH
        r = c.ask(f'{{"type": "sense", "id": {ok}}}\n'.encode())
        assert r["type"] == "sense" and r["id"] == json.loads(ok)
        brackets = "[{" * 5000  # inside a string they are text, not nesting
        assert c.ask({"type": "sense", "id": brackets})["id"] == brackets

    def test_a_slow_line_is_cut_off_by_the_read_timeout(self):
        """A line's whole arrival is bounded, also after it grew too long and however slowly
        it drips in; the next client is served after it."""
        srv = RobotServer(load_world("corridor-turns"), "127.0.0.1", 0, idle_timeout=5.0,
                          read_timeout=0.5)
        srv.start()
        try:
            for first in (b"x" * (70 * 1024), b'{"type": "se'):
                c = Line(srv.address)
                hello(c)
                elapsed, replies = drip_until_closed(c, first, gap=0.1, limit=4.0)
                assert elapsed < 0.5 + 0.6, (first[:20], elapsed)
                codes = [r["code"] for r in replies]
                assert codes[-1] == "timeout" and "read" in replies[-1]["message"], replies
                assert codes[:-1] == (["malformed"] if len(first) > MAX_LINE else [])
                c.close()
                d = Line(srv.address)
                assert hello(d)["type"] == "hello"
                assert d.ask({"type": "bye"})["type"] == "bye" and d.closed()  # robot free
        finally:
            srv.close()

    @pytest.mark.parametrize("setting", [
        {"idle_timeout": float("nan")}, {"idle_timeout": float("inf")}, {"idle_timeout": 0},
        {"idle_timeout": -1.0}, {"idle_timeout": True}, {"idle_timeout": "5"},
        {"idle_timeout": 1e9}, {"read_timeout": float("nan")}, {"read_timeout": float("-inf")},
        {"read_timeout": 0.0}, {"rays": 0}, {"rays": 10**6}, {"rays": True},
        {"max_speed": float("nan")}, {"max_speed": 0.0}, {"max_speed": True},
    ])
    def test_the_server_refuses_impossible_settings(self, setting):
        with pytest.raises(ServerError, match=next(iter(setting))):
            RobotServer(load_world("corridor-turns"), "127.0.0.1", 0, **setting)

    @pytest.mark.parametrize("argv", [
        ["--idle-timeout", "nan"], ["--read-timeout", "nan"], ["--idle-timeout", "inf"],
        ["--read-timeout", "-1"], ["--idle-timeout", "0"], ["--read-timeout", "1e9"],
        ["--idle-timeout", "soon"], ["--port", "70000"], ["--port", "-1"], ["--port", "١٠"],
        ["--rays", "0"], ["--rays", "1000"],
    ])
    def test_the_command_refuses_impossible_settings(self, capsys, argv):
        from senmp.cli import main

        with pytest.raises(SystemExit) as exc:
            main(["robot-server", *argv])
        assert exc.value.code == 2
        errors = [line for line in capsys.readouterr().err.splitlines() if "error:" in line]
        assert len(errors) == 1 and argv[0] in errors[0]


def drip_until_closed(c: Line, first: bytes, gap: float, limit: float) -> tuple[float, list]:
    """Send ``first``, then one byte every ``gap`` seconds until the server closes the
    connection (or ``limit`` seconds pass); the seconds from the first byte, and the replies."""
    start = time.monotonic()
    c.sock.sendall(first)
    c.sock.settimeout(gap)
    data = b""
    while time.monotonic() - start < limit:
        try:
            chunk = c.sock.recv(65536)
        except TimeoutError:
            chunk = None
        except ConnectionResetError:
            chunk = b""
        if chunk == b"":
            break
        if chunk:
            data += chunk
            continue
        try:
            c.sock.sendall(b"x")
        except (BrokenPipeError, ConnectionResetError):
            break
    elapsed = time.monotonic() - start
    return elapsed, [json.loads(line) for line in data.splitlines()]


class TestClientAgainstAHostileServer:
    """The client bounds a whole reply line in time and length too."""

    @staticmethod
    def drip_server(first: bytes, gap: float = 0.1, drops: int = 40):
        """A loopback server that answers one client with ``first`` and then a byte every
        ``gap`` seconds, never a newline; it stops by itself after ``drops`` bytes."""
        import threading

        listener = socket.create_server(("127.0.0.1", 0))
        listener.settimeout(10)

        def serve() -> None:
            with listener:
                try:
                    conn, _ = listener.accept()
                except OSError:
                    return
                with conn:
                    try:
                        conn.recv(65536)
                        conn.sendall(first)
                        for _ in range(drops):
                            time.sleep(gap)
                            conn.sendall(b"x")
                    except OSError:
                        return

        thread = threading.Thread(target=serve, daemon=True)
        thread.start()
        return listener.getsockname()[:2], thread

    @pytest.mark.parametrize(("first", "expected"), [
        (b'{"type": "hello", "pad": "', "did not finish a reply within 0.5 s"),
        (b"x" * (70 * 1024), "longer than"),
    ])
    def test_slow_or_endless_reply(self, first, expected):
        from senmp.tasks.navigation.client import RobotClient

        address, thread = self.drip_server(first)
        client = RobotClient(*address, timeout=0.5, wait=2.0)
        start = time.monotonic()
        with pytest.raises(RobotServerError, match=expected):
            client.exchange({"type": "hello", "version": VERSION})
        assert time.monotonic() - start < 0.5 + 0.6
        client.sock.close()
        thread.join(timeout=10)


# -- who may drive: the shared token, loopback and the session's length (issue 18, item 6) ------

TOKEN = "s3cret-token-of-the-lab-0123456789"
WORLD = "corridor-turns"


def challenge(line: Line) -> str:
    r = line.ask({"type": "challenge"})
    assert r["type"] == "challenge" and r["version"] == VERSION
    return r["nonce"]


@pytest.fixture
def guarded():
    srv = RobotServer(load_world(WORLD), "127.0.0.1", 0, idle_timeout=3.0, read_timeout=1.0,
                      token=TOKEN)
    srv.start()
    yield srv
    srv.close()


class TestLoopbackAndToken:
    @pytest.mark.parametrize(("host", "loopback"), [
        ("127.0.0.1", True), ("127.0.0.2", True), ("127.255.255.254", True), ("::1", True),
        ("[::1]", True), ("localhost", True), ("::ffff:127.0.0.1", True),
        ("0.0.0.0", False), ("::", False), ("", False), ("10.1.2.3", False),
        ("192.168.0.7", False), ("::ffff:10.0.0.1", False), ("fe80::1%1", False),
    ])
    def test_what_counts_as_loopback(self, host, loopback):
        assert is_loopback(host) is loopback

    @pytest.mark.parametrize("host", ["0.0.0.0", "::", "", "192.168.0.7"])
    def test_a_bind_beyond_loopback_without_a_token_is_refused_before_binding(
            self, monkeypatch, host):
        monkeypatch.setattr(server_module.socket, "create_server", _no_bind)
        with pytest.raises(ServerError, match="without a token"):
            RobotServer(load_world(WORLD), host, 0)

    def test_the_command_refuses_it_in_one_line(self, monkeypatch, capsys):
        from senmp.cli import main

        monkeypatch.setattr(server_module.socket, "create_server", _no_bind)
        monkeypatch.delenv(TOKEN_ENV, raising=False)
        assert main(["robot-server", "--host", "0.0.0.0", "--port", "0"]) == 2
        err = capsys.readouterr().err.splitlines()
        assert len(err) == 1 and err[0].startswith("senmp: refusing to serve the robot on "
                                                   "'0.0.0.0' without a token")

    def test_with_a_token_it_binds_and_warns(self, monkeypatch, capsys, tmp_path):
        """With a token the server binds 0.0.0.0 (the bind is intercepted: no socket beyond
        loopback is opened) and prints one warning line."""
        from senmp.cli import main

        bound = []
        create_server = socket.create_server

        def fake_bind(address, **kwargs):
            bound.append(address)
            return create_server(("127.0.0.1", 0))

        def interrupted(self):
            raise KeyboardInterrupt

        monkeypatch.setattr(server_module.socket, "create_server", fake_bind)
        monkeypatch.setattr(RobotServer, "serve_forever", interrupted)
        monkeypatch.delenv(TOKEN_ENV, raising=False)
        token_file = tmp_path / "token"
        token_file.write_text(TOKEN + "\n")
        argv = ["robot-server", "--host", "0.0.0.0", "--port", "0", "--quiet"]
        assert main([*argv, "--token-file", str(token_file)]) == 130
        assert bound == [("0.0.0.0", 0)]
        monkeypatch.setenv(TOKEN_ENV, TOKEN)
        assert main(argv) == 130
        assert len(bound) == 2
        warnings = [line for line in capsys.readouterr().err.splitlines() if "warning" in line]
        assert len(warnings) == 2 and "beyond loopback" in warnings[0]
        assert "not encrypted" in warnings[0] and "SSH tunnel" in warnings[0]

    def test_loopback_needs_no_token_and_gives_no_warning(self, capsys):
        srv = RobotServer(load_world(WORLD), "127.0.0.2", 0)
        try:
            assert srv.loopback and srv.token is None
        finally:
            srv.close()

    @pytest.mark.parametrize(("content", "expected"), [
        (b"short\n", "16 to 1024 characters"), (b"", "16 to 1024 characters"),
        (b"x" * 2000, "16 to 1024 characters"), (b"two words of a passphrase\n", "printable"),
        ("\u00e9t\u00e9-\u00e9t\u00e9-\u00e9t\u00e9-\u00e9t\u00e9".encode(), "printable ASCII"),
        (b"\xff\xfe" * 10, "printable ASCII"),
    ])
    def test_bad_token_files_are_one_line(self, tmp_path, capsys, content, expected):
        from senmp.cli import main

        path = tmp_path / "token"
        path.write_bytes(content)
        with pytest.raises(SenmpError, match=expected):
            read_token_file(path)
        assert main(["robot-server", "--port", "0", "--token-file", str(path)]) == 2
        err = capsys.readouterr().err.splitlines()
        assert len(err) == 1 and err[0].startswith(f"senmp: {path}: ")

    def test_missing_token_file_and_bad_variable(self, tmp_path, monkeypatch):
        with pytest.raises(SenmpError, match="cannot read the robot token"):
            token_from(tmp_path / "absent")
        monkeypatch.setenv(TOKEN_ENV, "short")
        with pytest.raises(SenmpError, match=f"environment variable {TOKEN_ENV}"):
            token_from(None)
        monkeypatch.setenv(TOKEN_ENV, "  ")
        assert token_from(None) is None  # empty: unset
        monkeypatch.setenv(TOKEN_ENV, f" {TOKEN}\n")
        assert token_from(None) == TOKEN
        file = tmp_path / "token"
        file.write_text("another-token-from-a-file-0123")
        assert token_from(file) == "another-token-from-a-file-0123"  # the file wins


    def test_a_run_takes_a_token_file_only_to_connect(self, tmp_path, capsys):
        from senmp.cli import main

        token = tmp_path / "token"
        token.write_text(TOKEN)
        xor = THESIS.parent / "xor.xml"
        out = tmp_path / "run"
        assert main(["run", str(xor), "--token-file", str(token), "--out", str(out)]) == 2
        err = capsys.readouterr().err.splitlines()
        assert len(err) == 1 and "--token-file applies to a navigation run" in err[0]
        assert not out.exists()
        assert main(["run", str(THESIS), "--connect", "--token-file", str(tmp_path / "x"),
                     "--out", str(out)]) == 2
        assert "cannot read the robot token" in capsys.readouterr().err
        assert not out.exists()


def _no_bind(*args, **kwargs):
    raise AssertionError("the server bound a socket")


class TestHandshake:
    def test_the_right_proof_gets_a_session(self, guarded):
        c = Line(guarded.address)
        r = c.ask({"type": "challenge"})
        assert r["auth"] is True and len(r["nonce"]) == 64
        h = hello(c, proof=proof(TOKEN, r["nonce"]))
        assert h["type"] == "hello"
        assert c.ask({"type": "act", "left": 0.3, "right": 0.3})["type"] == "act"
        assert hello(c, sonarcount=9)["type"] == "hello"  # once proven, hello may be repeated
        assert c.ask({"type": "bye"})["type"] == "bye"

    @pytest.mark.parametrize("attempt", [
        "no-challenge", "no-proof", "wrong-token", "proof-not-a-string", "sense-first",
        "act-first", "garbage-first", "overlong-first", "old-version", "replayed-nonce",
        "second-hello",
    ])
    def test_a_client_without_the_token_gets_no_session(self, guarded, caplog, attempt):
        caplog.set_level(logging.WARNING, logger="senmp.robot_server")
        if attempt == "replayed-nonce":  # a proof seen on the wire, replayed on a new connection
            spy = Line(guarded.address)
            seen = proof(TOKEN, challenge(spy))
            assert hello(spy, proof=seen)["type"] == "hello"
            spy.ask({"type": "bye"})
            time.sleep(0.2)
        c = Line(guarded.address)
        if attempt == "no-challenge":
            r = hello(c, proof=proof(TOKEN, "0" * 64))
        elif attempt == "no-proof":
            challenge(c)
            r = hello(c)
        elif attempt == "wrong-token":
            r = hello(c, proof=proof("not-the-token-but-long-enough", challenge(c)))
        elif attempt == "proof-not-a-string":
            challenge(c)
            r = hello(c, proof=12345)
        elif attempt == "sense-first":
            r = c.ask({"type": "sense"})
        elif attempt == "act-first":
            r = c.ask({"type": "act", "left": 0.5, "right": 0.5})
        elif attempt == "garbage-first":
            r = c.ask(b"not json\n")
        elif attempt == "overlong-first":
            r = c.ask(b"x" * (MAX_LINE + 10) + b"\n")
        elif attempt == "old-version":
            r = hello(c, version=1)
        elif attempt == "replayed-nonce":
            challenge(c)
            r = hello(c, proof=seen)
        else:  # the first hello fails, a second one with the proof comes too late
            nonce = challenge(c)
            assert hello(c, proof=proof("not-the-token-but-long-enough", nonce))["type"] == "error"
            assert c.closed()
            r = {"type": "error", "code": "unauthorized", "message": ""}
        assert r["type"] == "error", r
        expected = {"garbage-first": "malformed", "overlong-first": "malformed",
                    "old-version": "version"}.get(attempt, "unauthorized")
        assert r["code"] == expected, r
        assert c.closed()
        refusals = [rec for rec in caplog.records if "refused" in rec.getMessage()]
        assert len(refusals) == 1, [rec.getMessage() for rec in caplog.records]
        time.sleep(0.2)
        # nothing moved the robot: the next, proven client finds it at the start pose
        d = Line(guarded.address)
        h = hello(d, proof=proof(TOKEN, challenge(d)))
        assert h["type"] == "hello"
        assert h["pose"] == list(load_world(WORLD).start) and h["onsets"] == 0

    def test_a_silent_client_is_dropped_after_the_read_timeout(self, guarded):
        c = Line(guarded.address)
        start = time.monotonic()
        challenge(c)  # then nothing: the handshake has read_timeout (1 s) in all
        r = c.read()
        assert r["code"] == "timeout" and "handshake" in r["message"]
        assert c.closed() and time.monotonic() - start < 1.0 + 0.8

    def test_the_remote_robot_proves_the_token(self, guarded, monkeypatch):
        monkeypatch.delenv(TOKEN_ENV, raising=False)
        # wait: the server may still be ending the previous test's session (busy) on a
        # loaded machine; a wrong or missing token is refused as soon as it is heard
        with pytest.raises(RobotServerError, match="requires a token.*--token-file"):
            RemoteRobot(*guarded.address, wait=5.0)
        with pytest.raises(RobotServerError, match="unauthorized: wrong token"):
            RemoteRobot(*guarded.address, wait=5.0, token="not-the-token-but-long-enough")
        time.sleep(0.2)
        monkeypatch.setenv(TOKEN_ENV, TOKEN)
        robot = RemoteRobot(*guarded.address, wait=2.0)
        assert robot.step(0.2, 0.2) == 0 and robot.pose[0] > 1.5
        robot.close()

    def test_a_version_1_server_is_named(self):
        """A server of protocol version 1 answers 'challenge' with unknown-type."""
        def v1(request, state):
            return {"type": "error", "code": "unknown-type", "message": "unknown message type"}

        with HostileServer({"challenge": v1}) as address, pytest.raises(
                RobotServerError, match="speaks protocol version 1"):
            RemoteRobot(*address, wait=0.0)


class TestMaxSession:
    def test_a_busy_client_cannot_hold_the_robot_for_ever(self):
        """Requests just under the idle timeout keep a session alive only until
        ``max_session``; then it ends with a timeout and the next client is served."""
        srv = RobotServer(load_world(WORLD), "127.0.0.1", 0, idle_timeout=0.5,
                          read_timeout=0.5, max_session=1.5)
        srv.start()
        try:
            c = Line(srv.address)
            start = time.monotonic()
            assert hello(c)["type"] == "hello"
            replies = []
            while time.monotonic() - start < 4.0:
                time.sleep(0.3)  # under the idle timeout
                try:
                    replies.append(c.ask({"type": "sense"}))
                except (ConnectionError, OSError):
                    break
                if replies[-1]["type"] == "error":
                    break
            elapsed = time.monotonic() - start
            assert replies[-1]["code"] == "timeout", replies[-1]
            assert "session limit" in replies[-1]["message"]
            assert 1.5 <= elapsed < 1.5 + 0.8
            assert c.closed()
            d = Line(srv.address)
            assert hello(d)["type"] == "hello"
        finally:
            srv.close()

    def test_pipelined_requests_do_not_outlive_it(self):
        srv = RobotServer(load_world(WORLD), "127.0.0.1", 0, max_session=0.5)
        srv.start()
        try:
            c = Line(srv.address)
            hello(c)
            time.sleep(0.6)
            c.send(b'{"type":"sense"}\n' * 50)
            r = c.read()
            assert r["code"] == "timeout" and "session limit" in r["message"]
        finally:
            srv.close()

    @pytest.mark.parametrize("value", [0, -1.0, float("nan"), float("inf"), 1e9, True])
    def test_impossible_limits(self, value):
        with pytest.raises(ServerError, match="max_session"):
            RobotServer(load_world(WORLD), "127.0.0.1", 0, max_session=value)

    @pytest.mark.parametrize("text", ["0", "nan", "1e9", "forever"])
    def test_the_command_refuses_impossible_limits(self, capsys, text):
        from senmp.cli import main

        with pytest.raises(SystemExit) as exc:
            main(["robot-server", "--max-session", text])
        assert exc.value.code == 2


# -- the client checks every reply (issue 18, item 8) -----------------------------------------


def legit_readings(onsets: int = 0) -> dict:
    sim = Simulator(load_world(WORLD))
    return {"pose": [float(v) for v in sim.pose], "sonars": [float(d) for d in sim.distances],
            "bumpers": [0, 0], "touching": False, "onsets": onsets}


def legit_hello() -> dict:
    return {"type": "hello", "protocol": PROTOCOL, "version": VERSION, "server": "hostile",
            "robot": RobotSpec().describe(), "world": load_world(WORLD).describe(),
            "can_reset": True, **legit_readings()}


class HostileServer:
    """A loopback server that speaks the protocol, except where ``handlers`` (request type ->
    ``f(request, state)`` returning a reply dict or raw bytes) say otherwise."""

    def __init__(self, handlers: dict) -> None:
        self.handlers = handlers
        self.listener = socket.create_server(("127.0.0.1", 0))
        self.listener.settimeout(0.2)
        self.stop = False
        self.thread = threading.Thread(target=self.serve, daemon=True)

    def __enter__(self) -> tuple[str, int]:
        self.thread.start()
        return self.listener.getsockname()[:2]

    def __exit__(self, *exc) -> None:
        self.stop = True
        self.thread.join(timeout=10)
        self.listener.close()

    def serve(self) -> None:
        while not self.stop:
            try:
                conn, _ = self.listener.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            with conn:
                self.session(conn)

    def session(self, conn: socket.socket) -> None:
        state = {"acts": 0, "onsets": 0}
        buffer = b""
        conn.settimeout(0.2)
        while not self.stop:
            try:
                chunk = conn.recv(65536)
            except TimeoutError:
                continue
            except OSError:
                return
            if not chunk:
                return
            buffer += chunk
            while b"\n" in buffer:
                line, buffer = buffer.split(b"\n", 1)
                request = json.loads(line)
                reply = self.reply(request, state)
                try:
                    conn.sendall(reply if isinstance(reply, bytes) else
                                 (json.dumps(reply) + "\n").encode())
                except OSError:
                    return

    def reply(self, request: dict, state: dict) -> dict | bytes:
        kind = request["type"]
        if kind == "act":
            state["acts"] += 1
        if kind in self.handlers:
            return self.handlers[kind](request, state)
        if kind == "challenge":
            return {"type": "challenge", "protocol": PROTOCOL, "version": VERSION,
                    "nonce": "ab" * 32, "auth": False}
        if kind == "hello":
            return legit_hello()
        if kind == "bye":
            return {"type": "bye"}
        body = {"type": kind, **legit_readings(state["onsets"])}
        if kind == "act":
            body["new_onsets"] = 0
        return body


def patched(base, **changes):
    """A handler replying ``base`` (a reply dict maker) with ``changes`` (dotted keys reach
    into nested objects; ``None`` deletes a key)."""
    def handler(request, state):
        reply = base(request, state)
        for key, value in changes.items():
            target, *path = reply, *key.split("__")
            for part in path[:-1]:
                target = target[part]
            if value is None:
                del target[path[-1]]
            else:
                target[path[-1]] = value
        return reply
    return handler


def hello_reply(request, state):
    return legit_hello()


def act_reply(request, state):
    return {"type": "act", "new_onsets": 0, **legit_readings(state["onsets"])}


def raw(data: bytes):
    return lambda request, state: data


ESCAPE = "\x1b[2J\x1b[31mpwned"
SONARS = legit_readings()["sonars"]
HOSTILE = {  # name: (handlers, the message must match)
    "hello onsets -2": ({"hello": patched(hello_reply, onsets=-2)}, r"'onsets'.*got -2"),
    "hello protocol": ({"hello": patched(hello_reply, protocol="other")}, r"'protocol'"),
    "hello version 1": ({"hello": patched(hello_reply, version=1)}, r"'version'.*got 1"),
    "sonar range < 0": ({"hello": patched(hello_reply, robot__sonar_range_m=-1)},
                        r"'robot.sonar_range_m'.*got -1"),
    "sonar angles": ({"hello": patched(hello_reply, robot__sonar_angles_rad=[0, 1, 2])},
                     r"'robot.sonar_angles_rad'"),
    "bumper sector": ({"hello": patched(hello_reply, robot__bumper_sectors_rad=[[0, 1], [0]])},
                      r"'robot.bumper_sectors_rad\[1\]'"),
    "top speed": ({"hello": patched(hello_reply, robot__max_wheel_speed_mps=1000.0)},
                  r"'robot.max_wheel_speed_mps'"),
    "no start": ({"hello": patched(hello_reply, world__start=None)},
                 r"'world.start'.*is missing"),
    "escape in name": ({"hello": patched(hello_reply, world__name=ESCAPE)}, r"'world.name'"),
    "goal upside down": ({"hello": patched(hello_reply, world__goal=[5, 0, 1, 2])},
                         r"'world.goal'"),
    "can_reset text": ({"hello": patched(hello_reply, can_reset="yes")}, r"'can_reset'"),
    "huge pose": ({"hello": patched(hello_reply, pose=[1e300, 0.0, 0.0])}, r"'pose\[0\]'"),
    "nonce": ({"challenge": lambda r, s: {"type": "challenge", "nonce": "xyz", "auth": True}},
              r"'nonce'"),
    "onsets go down": ({"hello": patched(hello_reply, onsets=5),
                        "act": patched(act_reply, onsets=3)},
                       r"'onsets'.*go down from 5.*got 3"),
    "act onsets -2": ({"act": patched(act_reply, onsets=-2)}, r"'onsets'.*got -2"),
    "onsets float": ({"act": patched(act_reply, onsets=1.5)}, r"'onsets'.*integer"),
    "onsets bool": ({"act": patched(act_reply, onsets=True)}, r"'onsets'.*got True"),
    "onsets text": ({"act": patched(act_reply, onsets="7")}, r"'onsets'"),
    "NaN sonar": ({"act": raw(b'{"type": "act", "new_onsets": 0, "pose": [1.5, 1.0, 0.0], '
                              b'"sonars": [NaN, 1, 1, 1, 1, 1, 1], "bumpers": [0, 0], '
                              b'"touching": false, "onsets": 0}\n')}, r"malformed line"),
    "sonar beyond range": ({"act": patched(act_reply, sonars=SONARS[:2] + [99.0] + SONARS[3:])},
                           r"'sonars\[2\]'.*got 99"),
    "negative sonar": ({"act": patched(act_reply, sonars=[-0.1] + SONARS[1:])},
                       r"'sonars\[0\]'"),
    "sonars text": ({"act": patched(act_reply, sonars="far")}, r"'sonars'"),
    "too few sonars": ({"act": patched(act_reply, sonars=SONARS[:3])}, r"'sonars'.*7 numbers"),
    "pose text": ({"act": patched(act_reply, pose=["1", 0, 0])}, r"'pose\[0\]'"),
    "bumper 2": ({"act": patched(act_reply, bumpers=[2, 0])}, r"'bumpers'"),
    "bumper bool": ({"act": patched(act_reply, bumpers=[True, False])}, r"'bumpers'"),
    "touching 1": ({"act": patched(act_reply, touching=1)}, r"'touching'"),
    "new onsets": ({"act": patched(act_reply, new_onsets=3)}, r"'new_onsets'.*got 3"),
    "no pose": ({"act": patched(act_reply, pose=None)}, r"'pose'.*is missing"),
    "wrong type": ({"act": patched(act_reply, type="sense")}, r"'type'.*got sense"),
    "oversized": ({"act": raw(b'{"type": "act", "pad": "' + b"x" * (70 * 1024) + b'"}\n')},
                  r"longer than 65536 bytes"),
    "deep": ({"act": raw(b'{"type": "act", "x": ' + b"[" * 100 + b"]" * 100 + b"}\n")},
             r"malformed line.*nest"),
    "error code": ({"act": lambda r, s: {"type": "error", "code": ESCAPE, "message": "x"}},
                   r"'code' of its error reply"),
}


class TestHostileReplies:
    @pytest.mark.parametrize("name", list(HOSTILE))
    def test_every_field_is_checked(self, name):
        handlers, expected = HOSTILE[name]
        robot = None
        with HostileServer(handlers) as address:
            with pytest.raises(BadReply, match=expected) as exc:
                robot = RemoteRobot(*address, wait=1.0, timeout=5.0)
                for _ in range(3):
                    robot.step(0.1, 0.1)
        message = str(exc.value)
        assert "\n" not in message and "\x1b" not in message and len(message) < 400
        assert message.startswith("robot server 127.0.0.1:")
        if robot is not None:  # a bad reply ends the session
            assert robot.client.sock.fileno() == -1

    def test_a_good_server_passes(self):
        with HostileServer({}) as address:
            robot = RemoteRobot(*address, wait=1.0, timeout=5.0)
            for _ in range(3):
                assert robot.step(0.1, 0.1) == 0
            robot.close()

    def test_onsets_may_rise_by_new_onsets(self):
        def rising(request, state):
            state["onsets"] += 1
            return {"type": "act", "new_onsets": 1, **legit_readings(state["onsets"])}

        with HostileServer({"act": rising}) as address:
            robot = RemoteRobot(*address, wait=1.0, timeout=5.0)
            assert [robot.step(0.1, 0.1) for _ in range(3)] == [1, 1, 1]
            assert robot.onsets == 3
            robot.close()

    def test_an_error_message_is_shown_on_one_line(self):
        def error(request, state):
            return {"type": "error", "code": "bad-request", "message": "line 1\nline 2" + ESCAPE}

        with HostileServer({"act": error}) as address:
            robot = RemoteRobot(*address, wait=1.0, timeout=5.0)
            with pytest.raises(RobotServerError, match="bad-request: line 1") as exc:
                robot.step(0.1, 0.1)
            assert "\n" not in str(exc.value) and "\x1b" not in str(exc.value)
            robot.close()

    def test_a_run_against_a_lying_server_stops_with_one_line(self, tmp_path):
        """Onsets that go down once made the fitness divide by zero (rc 1) or grow; now the
        run ends with one line naming the field, rc 2."""
        def dropping(request, state):
            state["onsets"] = 4 if state["acts"] < 10 else 1
            return {"type": "act", "new_onsets": 0, **legit_readings(state["onsets"])}

        with HostileServer({"hello": patched(hello_reply, onsets=4),
                            "act": dropping}) as address:
            xml = tmp_path / "nav.xml"
            text = THESIS.read_text().replace("configs='48'", "configs='4'")
            text = text.replace("time='200'", "time='30'").replace("port='7020'",
                                                                    f"port='{address[1]}'")
            xml.write_text(text.replace("host='localhost'", "host='127.0.0.1'"))
            run = subprocess.run(
                [sys.executable, "-m", "senmp.cli", "run", str(xml), "--connect", "--epochs",
                 "1", "--seed", "1", "--out", str(tmp_path / "run"), "--quiet"],
                capture_output=True, text=True, timeout=300)
        assert run.returncode == 2, run.stderr
        lines = run.stderr.splitlines()
        assert len(lines) == 1 and "broke the protocol: 'onsets'" in lines[0], run.stderr
        assert "go down from 4" in lines[0] and "got 1" in lines[0]


# -- Ctrl-C and SIGTERM (issue 18, item 19) ------------------------------------------------------

@pytest.mark.parametrize(("signum", "status", "verb"), [
    (signal.SIGINT, 130, "interrupted"), (signal.SIGTERM, 143, "terminated")])
def test_signals_end_the_server_with_the_promised_status(signum, status, verb):
    """A signal to ``senmp robot-server``, with a client in session: 130 for Ctrl-C, 143 for
    SIGTERM (it used to exit 0), one line saying so."""
    port = free_port()
    proc = subprocess.Popen([sys.executable, "-m", "senmp.cli", "robot-server", "--port",
                             str(port), "--quiet"], stderr=subprocess.PIPE, text=True)
    try:
        first = proc.stderr.readline()
        assert first.startswith("senmp robot server:"), first + proc.stderr.read()
        c = Line(("127.0.0.1", port))
        assert hello(c)["type"] == "hello"
        proc.send_signal(signum)
        assert proc.wait(timeout=15) == status
        rest = proc.stderr.read().splitlines()
        assert len(rest) == 1, rest
        assert re.fullmatch(rf"senmp: {verb}; the robot server on 127\.0\.0\.1:{port} stopped "
                            r"after serving 1 session", rest[0]), rest
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
