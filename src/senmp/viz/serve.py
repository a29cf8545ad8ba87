"""``senmp serve PATH``: a live web page of run directories, sweeps and analyses as they run.

The server watches every run directory under ``PATH`` (a run, a sweep's ``seed-S/``, an
analysis's ``runs/``, or a folder of any of them) and pushes to the page what each run appended
since the last look, as server-sent events: rows of ``generations.csv`` (only complete lines: a
row cut mid-write waits for its end), the run's status — running (a live owner holds the
directory's lock), finished (``summary.json``), interrupted (neither), or damaged (with what is
wrong) — and the neuron distribution of the latest recorded generation, read from the end of
``ensembles.f64``. Nothing is re-read whole: each file is read from the offset the server
reached. A sweep or analysis directory also shows its table (``runs.csv``, ``table.md``).

The server never writes into what it serves. It is the standard library's threading HTTP
server: one thread watches the files (every :data:`POLL_SECONDS`), one thread per open page
streams the changes; the page and its script ship in the package (no CDN, works offline).
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources
from pathlib import Path
from typing import Any
from urllib.parse import parse_qs, urlparse

import numpy as np

from senmp.errors import RunError, SenmpError
from senmp.run.lock import owner_alive
from senmp.run.records import CONFIG, ENSEMBLES, GENERATIONS, SUMMARY

POLL_SECONDS = 0.5
"""How often the watcher looks at the files (seconds)."""
SCAN_SECONDS = 2.0
"""How often it looks for run directories that appeared (a sweep's next seed)."""
DEPTH = 4
"""How deep under ``PATH`` run directories are looked for."""
LOOPBACK = ("127.0.0.1", "localhost", "::1")


def is_run(path: Path) -> bool:
    return (path / CONFIG).is_file() and (path / GENERATIONS).exists()


def kind_of(path: Path) -> str | None:
    """``run``, ``sweep``, ``analysis`` or ``folder`` (holding any of them), else ``None``."""
    if not path.is_dir():
        return None
    if is_run(path):
        return "run"
    if (path / "analysis.json").is_file():
        return "analysis"
    if (path / "sweep.json").is_file() or any(path.glob("seed-*/" + CONFIG)):
        return "sweep"
    return "folder" if any(True for _ in _runs_under(path)) else None


def _runs_under(root: Path, depth: int = DEPTH) -> Iterator[Path]:
    """The run directories under ``root`` (itself included), nearest first, sorted."""
    level = [root]
    for _ in range(depth + 1):
        nxt: list[Path] = []
        for d in level:
            if is_run(d):
                yield d
                continue
            try:
                nxt.extend(sorted(p for p in d.iterdir() if p.is_dir()
                                  and not p.name.startswith(".")))
            except OSError:
                continue
        level = nxt


@dataclass
class Watched:
    """One run directory and what the server has read of it."""

    id: int
    path: Path
    label: str
    offset: int = 0                  # bytes of generations.csv read (whole lines)
    header: list[str] = field(default_factory=list)
    rows: list[dict[str, float]] = field(default_factory=list)
    status: str = "running"
    problem: str | None = None
    epochs: int | None = None
    summary: dict[str, Any] | None = None
    distribution: dict[str, Any] | None = None
    layers: list[int] | None = None
    shape: tuple[int, int] | None = None   # (networks, neurons)
    version: int = 0                 # bumped at every change

    def snapshot(self) -> dict[str, Any]:
        return {"id": self.id, "label": self.label, "path": str(self.path),
                "status": self.status, "problem": self.problem, "epochs": self.epochs,
                "generation": len(self.rows), "columns": self.header[1:],
                "summary": _public_summary(self.summary)}


def _public_summary(summary: dict[str, Any] | None) -> dict[str, Any] | None:
    if summary is None:
        return None
    keys = ("solved", "solved_generation", "generations", "evaluations", "best_fitness")
    return {k: summary.get(k) for k in keys}


def _number(text: str) -> float | None:
    try:
        v = float(text)
    except ValueError:
        return None
    return v if math.isfinite(v) else None


class Watcher:
    """Every run under ``root``, read as it grows (:meth:`poll`), thread-safe."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self.runs: dict[int, Watched] = {}
        self._by_path: dict[Path, Watched] = {}
        self.lock = threading.Lock()
        self.changed = threading.Condition(self.lock)
        self.version = 0
        self._scanned = 0.0
        self.tables: dict[str, Any] = {}

    def _label(self, path: Path) -> str:
        try:
            rel = path.relative_to(self.root)
        except ValueError:
            rel = Path(path.name)
        return str(rel) if str(rel) != "." else path.name

    def scan(self) -> None:
        for path in _runs_under(self.root):
            if path not in self._by_path:
                w = Watched(len(self.runs) + 1, path, self._label(path))
                self._read_config(w)
                self.runs[w.id] = w
                self._by_path[path] = w
        self.tables = self._tables()

    def _read_config(self, w: Watched) -> None:
        from senmp.config import load_config
        from senmp.model.network import NetworkSpec

        try:
            config = load_config(w.path / CONFIG)
            spec = NetworkSpec.from_config(config.network)
        except (SenmpError, OSError) as exc:
            w.status, w.problem = "damaged", str(exc)
            return
        w.epochs = config.epochs
        w.shape = (config.senmp.configs, spec.n)
        layer = np.searchsorted(np.asarray(spec.layer_stop), np.arange(spec.n), side="right")
        w.layers = [int(x) for x in layer]

    def _tables(self) -> dict[str, Any]:
        """The tables of the sweeps and analyses under the root: ``runs.csv`` rows and the
        text of ``table.md``, by directory label."""
        out: dict[str, Any] = {}
        candidates = [self.root, *(p for p in self.root.rglob("*") if p.is_dir()
                                   and len(p.relative_to(self.root).parts) <= DEPTH)]
        for d in candidates:
            entry: dict[str, Any] = {}
            with contextlib.suppress(OSError, csv.Error, UnicodeDecodeError):
                if (d / "runs.csv").is_file():
                    with open(d / "runs.csv", newline="", encoding="utf-8") as fh:
                        entry["runs"] = list(csv.DictReader(fh))
            with contextlib.suppress(OSError, UnicodeDecodeError):
                if (d / "table.md").is_file():
                    entry["table"] = (d / "table.md").read_text(encoding="utf-8")
            if entry:
                out[self._label(d)] = entry
        return out

    def poll(self) -> None:
        """Read what every run appended, and look for new runs now and then."""
        now = time.monotonic()
        with self.lock:
            if now - self._scanned >= SCAN_SECONDS:
                self._scanned = now
                self.scan()
            changed = False
            for w in self.runs.values():
                before = (len(w.rows), w.status, w.problem)
                try:
                    self._poll_one(w)
                except (OSError, ValueError, UnicodeDecodeError) as exc:
                    w.status, w.problem = "damaged", f"{type(exc).__name__}: {exc}"
                if (len(w.rows), w.status, w.problem) != before:
                    w.version += 1
                    changed = True
            if changed:
                self.version += 1
                self.changed.notify_all()

    def _poll_one(self, w: Watched) -> None:
        if w.problem is not None and w.status == "damaged":
            return
        path = w.path / GENERATIONS
        size = path.stat().st_size
        if size < w.offset:  # cut back by a resume: read again from the start
            w.offset, w.rows, w.header = 0, [], []
        if size > w.offset:
            with open(path, "rb") as fh:
                fh.seek(w.offset)
                data = fh.read(size - w.offset)
            end = data.rfind(b"\n")
            if end >= 0:
                w.offset += end + 1
                for line in data[:end].decode("utf-8").split("\n"):
                    self._row(w, path, line)
        alive = owner_alive(w.path)
        if (w.path / SUMMARY).is_file() and not alive:
            if w.summary is None:
                try:
                    w.summary = json.loads((w.path / SUMMARY).read_text(encoding="utf-8"))
                except ValueError:
                    w.status, w.problem = "damaged", f"{w.path / SUMMARY}: not JSON"
                    return
            w.status = "finished"
        else:
            w.summary = None
            w.status = "running" if alive else "interrupted"

    def _row(self, w: Watched, path: Path, line: str) -> None:
        cells = next(csv.reader(io.StringIO(line)))
        if not w.header:
            if not cells or cells[0] != "generation":
                raise ValueError(f"{path}: line 1 is not the header of generations.csv")
            w.header = cells
            return
        if len(cells) != len(w.header):
            raise ValueError(f"{path}: a row of {len(cells)} cells under a header of "
                             f"{len(w.header)}")
        row = {k: _number(v) for k, v in zip(w.header, cells, strict=True)}
        w.rows.append({k: v for k, v in row.items() if v is not None})

    def distribution(self, w: Watched) -> dict[str, Any] | None:
        """The neurons of the latest generation recorded: x, y, layer (a read of one block at
        the end of ``ensembles.f64``, once per new generation)."""
        g = len(w.rows)
        if g == 0 or w.shape is None or w.layers is None:
            return None
        if w.distribution is not None and w.distribution["generation"] == g:
            return w.distribution
        networks, neurons = w.shape
        block = networks * neurons * 6
        try:
            with open(w.path / ENSEMBLES, "rb") as fh:
                fh.seek((g - 1) * block * 8)
                raw = fh.read(block * 8)
        except OSError:
            return w.distribution
        if len(raw) < block * 8:
            return w.distribution
        genes = np.frombuffer(raw, dtype=np.float64).reshape(networks, neurons, 6)
        xy = np.round(genes[:, :, :2].reshape(-1, 2), 4)
        ok = np.isfinite(xy).all(axis=1)
        w.distribution = {"generation": g, "x": xy[ok, 0].tolist(), "y": xy[ok, 1].tolist(),
                          "layer": [w.layers[i % neurons] for i in np.flatnonzero(ok)]}
        return w.distribution

    def state(self) -> dict[str, Any]:
        with self.lock:
            return {"root": str(self.root), "kind": kind_of(self.root),
                    "runs": [w.snapshot() for w in self.runs.values()], "tables": self.tables}


def _page(name: str) -> bytes:
    return resources.files("senmp.viz").joinpath("static", name).read_bytes()


class _Handler(BaseHTTPRequestHandler):
    server: SenmpServer
    protocol_version = "HTTP/1.1"

    def log_message(self, format: str, *args: Any) -> None:  # noqa: A002 - the base's name
        pass  # no line per request on the terminal

    def _send(self, code: int, body: bytes, ctype: str) -> None:
        self.send_response(code)
        self.send_header("Content-Type", ctype)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        self.send_header("Content-Security-Policy",
                         "default-src 'self'; style-src 'self' 'unsafe-inline'")
        self.end_headers()
        self.wfile.write(body)

    def do_GET(self) -> None:  # noqa: N802 - the base's name
        url = urlparse(self.path)
        try:
            if url.path in ("/", "/index.html"):
                self._send(200, _page("serve.html"), "text/html; charset=utf-8")
            elif url.path == "/serve.js":
                self._send(200, _page("serve.js"), "text/javascript; charset=utf-8")
            elif url.path == "/api/state":
                self._send(200, json.dumps(self.server.watcher.state()).encode(),
                           "application/json")
            elif url.path == "/api/rows":
                self._rows(parse_qs(url.query))
            elif url.path == "/events":
                self._events()
            else:
                self._send(404, b"not found\n", "text/plain")
        except (BrokenPipeError, ConnectionResetError):
            pass

    def _rows(self, query: dict[str, list[str]]) -> None:
        try:
            run_id, after = int(query["run"][0]), int(query.get("after", ["0"])[0])
        except (KeyError, ValueError):
            self._send(400, b"run=ID&after=G\n", "text/plain")
            return
        watcher = self.server.watcher
        with watcher.lock:
            w = watcher.runs.get(run_id)
            if w is None:
                self._send(404, b"no such run\n", "text/plain")
                return
            body = {"rows": w.rows[after:], "after": after,
                    "distribution": watcher.distribution(w)}
        self._send(200, json.dumps(body).encode(), "application/json")

    def _events(self) -> None:
        """Server-sent events: ``update`` with what changed since this page's last one."""
        self.send_response(200)
        self.send_header("Content-Type", "text/event-stream")
        self.send_header("Cache-Control", "no-store")
        self.send_header("Connection", "close")
        self.end_headers()
        watcher = self.server.watcher
        sent: dict[int, int] = {}
        last_beat = time.monotonic()
        while not self.server.stopping.is_set():
            with watcher.lock:
                updates = []
                for w in watcher.runs.values():
                    if sent.get(w.id) != w.version:
                        done = 0 if w.id not in sent else self._sent_rows.get(w.id, 0)
                        updates.append({**w.snapshot(), "rows": w.rows[done:], "after": done,
                                        "distribution": watcher.distribution(w)})
                        sent[w.id] = w.version
                        self._sent_rows[w.id] = len(w.rows)
                tables = watcher.tables if updates else None
                if not updates:
                    watcher.changed.wait(timeout=1.0)
            if updates:
                payload = json.dumps({"runs": updates, "tables": tables})
                self.wfile.write(f"event: update\ndata: {payload}\n\n".encode())
                self.wfile.flush()
            elif time.monotonic() - last_beat > 10:
                self.wfile.write(b": beat\n\n")
                self.wfile.flush()
                last_beat = time.monotonic()

    def setup(self) -> None:
        super().setup()
        self._sent_rows: dict[int, int] = {}


class SenmpServer(ThreadingHTTPServer):
    daemon_threads = True

    def __init__(self, address: tuple[str, int], watcher: Watcher) -> None:
        self.watcher = watcher
        self.stopping = threading.Event()
        super().__init__(address, _Handler)


def check_path(path: str | Path) -> Path:
    """``path`` if it is a run, sweep, analysis or a folder holding any; else one line."""
    p = Path(path)
    if not p.exists():
        raise RunError(f"{p}: no such directory")
    if kind_of(p) is None:
        raise RunError(f"{p}: not a run directory, sweep, analysis or a folder holding any "
                       f"(no config.xml with generations.csv under it)")
    return p


def make_server(path: str | Path, host: str = "127.0.0.1", port: int = 8765) -> SenmpServer:
    """A server for ``path`` bound to ``host:port`` (one line for a port in use)."""
    root = check_path(path).resolve()
    watcher = Watcher(root)
    watcher.scan()
    try:
        server = SenmpServer((host, port), watcher)
    except OSError as exc:
        raise SenmpError(f"cannot serve on {host}:{port}: "
                         f"{exc.strerror or exc}") from None
    return server


def serve(path: str | Path, host: str = "127.0.0.1", port: int = 8765,
          ready: Any = None) -> None:
    """Serve ``path`` until interrupted: the watcher in a thread, the server in this one."""
    server = make_server(path, host, port)
    if host not in LOOPBACK:
        print(f"senmp: warning: serving on {host}, reachable from other machines; the page "
              f"has no authentication", file=sys.stderr)

    def watch() -> None:
        while not server.stopping.is_set():
            server.watcher.poll()
            server.stopping.wait(POLL_SECONDS)

    thread = threading.Thread(target=watch, name="senmp-serve-watch", daemon=True)
    thread.start()
    print(f"senmp: serving {server.watcher.root} on {url_of(server)} (Ctrl-C to stop)",
          file=sys.stderr, flush=True)
    if ready is not None:
        ready(server)
    try:
        server.serve_forever(poll_interval=0.2)
    finally:
        server.stopping.set()
        with server.watcher.lock:
            server.watcher.changed.notify_all()
        server.server_close()


def url_of(server: SenmpServer) -> str:
    """The page's address."""
    host, port = server.server_address[:2]
    shown = host.decode() if isinstance(host, bytes) else str(host)
    return f"http://{'[' + shown + ']' if ':' in shown else shown}:{port}/"
