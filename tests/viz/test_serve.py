"""``senmp serve``: the live page of runs, sweeps and analyses — in a real browser, and the
watcher's reading of directories being written (whole rows only, damage shown, nothing
written)."""

from __future__ import annotations

import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from senmp.cli import main
from senmp.viz.serve import Watcher

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]


def _env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(ROOT / "src") + os.pathsep + str(HERE)}


def _slow_run(out: Path, epochs: int, pause: float) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, str(HERE / "slow_run.py"), str(out), str(epochs),
                             str(pause)], env=_env(), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _wait_for_generation(proc: subprocess.Popen, g: int) -> None:
    for line in proc.stdout:  # type: ignore[union-attr]
        if int(line) >= g:
            return
    raise AssertionError(f"the run ended before generation {g}: {proc.stderr.read()}")


class Served:
    """``senmp serve PATH --port 0`` in a process of its own; ``url`` the page."""

    def __init__(self, path: Path) -> None:
        self.proc = subprocess.Popen([sys.executable, "-m", "senmp", "serve", str(path),
                                      "--port", "0"], env=_env(), stderr=subprocess.PIPE,
                                     text=True)
        line = self.proc.stderr.readline()  # type: ignore[union-attr]
        found = re.search(r"on (http://\S+/)", line)
        assert found, line
        self.url = found.group(1)

    def stop(self) -> None:
        self.proc.send_signal(signal.SIGINT)
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()


@pytest.fixture
def page(chromium):
    context = chromium.new_context()
    p = context.new_page()
    yield p
    context.close()


def _neurons() -> int:
    """Neurons of the XOR ensemble: networks × neurons per network."""
    import senmp
    from senmp.model import NetworkSpec

    config = senmp.load_config(ROOT / "examples/thesis/xor.xml")
    return config.senmp.configs * NetworkSpec.from_config(config.network).n


def _generation(page) -> int:
    return int(page.text_content("#generation") or 0)


def _until(page, condition, seconds: float = 20.0) -> None:
    """Wait until ``condition(page)`` holds (polled from here: the page's own CSP forbids the
    string evaluation of Playwright's ``wait_for_function``)."""
    end = time.monotonic() + seconds
    while not condition(page):
        if time.monotonic() > end:
            raise AssertionError(f"not within {seconds} s: {page.text_content('header')}")
        page.wait_for_timeout(100)


def test_the_page_follows_a_run_to_its_end(tmp_path, page):
    run = _slow_run(tmp_path / "runs" / "xor", 12, 0.4)
    try:
        _wait_for_generation(run, 1)
        served = Served(tmp_path / "runs")
        try:
            page.goto(served.url)
            _until(page, lambda p: _generation(p) >= 2)
            first = _generation(page)
            points = int(page.get_attribute("#fitness polyline[data-key=best_fitness]",
                                            "data-points"))
            _until(page, lambda p: _generation(p) > first + 1)
            later = int(page.get_attribute("#fitness polyline[data-key=best_fitness]",
                                           "data-points"))
            assert later > points  # the curve grew with the run
            assert page.get_attribute("#status", "data-status") == "running"
            assert page.get_attribute("#distribution", "data-generation") is not None
            assert page.locator("#distribution circle").count() == _neurons()  # N × n
            page.wait_for_selector("#status[data-status=finished]", timeout=30_000)
            assert _generation(page) == 12
            assert page.get_attribute("tr.run", "data-status") == "finished"
        finally:
            served.stop()
    finally:
        run.kill()


def test_the_page_marks_an_interrupted_run(tmp_path, page):
    run = _slow_run(tmp_path / "runs" / "xor", 200, 0.3)
    try:
        _wait_for_generation(run, 2)
        served = Served(tmp_path / "runs")
        try:
            page.goto(served.url)
            page.wait_for_selector("#status[data-status=running]", timeout=20_000)
            run.send_signal(signal.SIGINT)
            assert run.wait(timeout=20) == 130
            page.wait_for_selector("#status[data-status=interrupted]", timeout=20_000)
        finally:
            served.stop()
    finally:
        run.kill()


# -- the watcher, without a browser ------------------------------------------------------------


@pytest.fixture(scope="module")
def finished(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("served") / "xor"
    proc = _slow_run(out, 4, 0.0)
    assert proc.wait(timeout=120) == 0, proc.stderr.read()
    return out


def test_a_row_cut_mid_write_waits_for_its_end(finished, tmp_path):
    run = tmp_path / "xor"
    shutil.copytree(finished, run)
    text = (run / "generations.csv").read_bytes()
    lines = text.split(b"\n")  # header, 4 rows, ""
    cut = b"\n".join(lines[:4]) + b"\n" + lines[4][:7]
    (run / "generations.csv").write_bytes(cut)
    watcher = Watcher(tmp_path)
    watcher.scan()
    watcher.poll()
    (w,) = watcher.runs.values()
    assert len(w.rows) == 3 and w.status == "finished"
    (run / "generations.csv").write_bytes(text)
    watcher.poll()
    assert [r["generation"] for r in w.rows] == [1, 2, 3, 4]
    assert watcher.distribution(w)["generation"] == 4


def test_a_damaged_run_is_shown_and_the_others_still_served(finished, tmp_path):
    for name in ("good", "bad"):
        shutil.copytree(finished, tmp_path / name)
    with open(tmp_path / "bad" / "generations.csv", "ab") as fh:
        fh.write(b"5,not,a,row\n")
    watcher = Watcher(tmp_path)
    watcher.scan()
    watcher.poll()
    runs = {w.label: w for w in watcher.runs.values()}
    assert runs["bad"].status == "damaged" and "4 cells under a header" in runs["bad"].problem
    assert runs["good"].status == "finished" and len(runs["good"].rows) == 4


def test_serving_writes_nothing(finished, tmp_path):
    shutil.copytree(finished, tmp_path / "xor")

    def listing():
        return sorted((str(p.relative_to(tmp_path)), p.stat().st_size, p.stat().st_mtime_ns)
                      for p in tmp_path.rglob("*"))

    before = listing()
    served = Served(tmp_path)
    try:
        import urllib.request

        with urllib.request.urlopen(served.url + "api/state", timeout=10) as r:
            assert b'"finished"' in r.read()
    finally:
        served.stop()
    assert listing() == before


def test_a_path_that_is_no_run_is_one_line(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    for path in (tmp_path / "empty", tmp_path / "missing"):
        assert main(["serve", str(path)]) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"senmp: {path}: ") and len(err.strip().splitlines()) == 1


def test_a_port_in_use_is_one_line(finished, capsys):
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        assert main(["serve", str(finished), "--port", str(port)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"senmp: cannot serve on 127.0.0.1:{port}: ")
    assert len(err.strip().splitlines()) == 1


def test_another_address_than_loopback_is_warned_of(finished):
    proc = subprocess.Popen([sys.executable, "-m", "senmp", "serve", str(finished), "--host",
                             "0.0.0.0", "--port", "0"], env=_env(), stderr=subprocess.PIPE,
                            text=True)
    try:
        first = proc.stderr.readline()  # type: ignore[union-attr]
        assert "no authentication" in first
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=10)
