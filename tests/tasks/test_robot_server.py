"""The robot server under normal use, garbage, vanishing clients, two clients and timeouts."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from senmp.config import loads_config
from senmp.model.genome import initial_population
from senmp.model.network import NetworkSpec
from senmp.tasks.base import make_task
from senmp.tasks.navigation import Simulator, load_world
from senmp.tasks.navigation.client import RemoteRobot, RobotServerError
from senmp.tasks.navigation.protocol import MAX_LINE, VERSION
from senmp.tasks.navigation.server import RobotServer, ServerError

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
    """``senmp robot-server`` on a free port, and ``senmp run --connect`` against it."""
    port = free_port()
    xml = tmp_path / "nav.xml"
    text = THESIS.read_text().replace("configs='48'", "configs='4'")
    xml.write_text(text.replace("time='200'", "time='30'").replace("port='7020'",
                                                                    f"port='{port}'"))
    server = subprocess.Popen(
        [sys.executable, "-m", "senmp.cli", "robot-server", "--port", str(port), "--world",
         "corridor-obstacles", "--quiet"], stderr=subprocess.PIPE)
    try:
        _wait_for(port, server)
        time.sleep(0.5)  # the probe connection above must have left the server
        run = subprocess.run(
            [sys.executable, "-m", "senmp.cli", "run", str(xml), "--connect", "--epochs", "2",
             "--seed", "1", "--out", str(tmp_path / "run"), "--quiet"],
            capture_output=True, text=True, timeout=300)
        assert run.returncode == 0, run.stderr
        lines = (tmp_path / "run" / "generations.csv").read_text().splitlines()
        assert len(lines) == 3 and "collision_free" in lines[0]
        assert "connect='true'" in (tmp_path / "run" / "config.xml").read_text()
    finally:
        server.terminate()
        server.wait(timeout=10)
    assert server.returncode in (0, -15)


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
        assert hello(c, version=2)["code"] == "version"
        assert hello(c, version=1)["type"] == "hello"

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
