"""``senmp serve`` under load: RUNS runs being written in one folder, the page's event stream
open, the server's CPU and memory.

Each run is a copy of one finished XOR run whose ``generations.csv`` and ``ensembles.f64`` are
written again, generation by generation, at RATE generations a second per run (what a fast
system's runs on a cluster look like to a watcher), while a client holds ``/events`` open and
counts the updates. Reported: the server's CPU seconds per wall second (1.0 = one core busy),
its peak resident memory, the updates received, and the lag from a row's write to its arrival.

    python bench/serve.py [--runs 50] [--seconds 30] [--rate 2]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import threading
import time
import urllib.request
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def source_run(where: Path, generations: int) -> Path:
    """A finished XOR run of exactly ``generations`` generations (not stopped when solved)."""
    sys.path.insert(0, str(ROOT / "src"))
    import senmp
    from senmp.run import Run

    out = where / "source"
    config = senmp.load_config(ROOT / "examples/thesis/xor.xml").with_system(
        stopifoptimal=False).with_epochs(generations)
    Run(config, seed=1, out=out).run()
    return out


def writer(src: Path, dst: Path, rate: float, stop: threading.Event,
           written: dict[tuple[str, int], float]) -> None:
    """Write ``src``'s records into ``dst`` again, one generation every 1/rate seconds."""
    lines = (src / "generations.csv").read_bytes().split(b"\n")
    blocks = (src / "ensembles.f64").read_bytes()
    per = len(blocks) // (len(lines) - 2)
    dst.mkdir(parents=True)
    for name in ("config.xml", "records.json"):
        shutil.copy(src / name, dst / name)
    with open(dst / "generations.csv", "wb") as gen, open(dst / "ensembles.f64", "wb") as ens:
        gen.write(lines[0] + b"\n")
        gen.flush()
        for g in range(1, len(lines) - 1):
            if stop.wait(1.0 / rate):
                return
            ens.write(blocks[(g - 1) * per:g * per])
            ens.flush()
            gen.write(lines[g] + b"\n")
            gen.flush()
            written[(dst.name, g)] = time.monotonic()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=50)
    parser.add_argument("--seconds", type=float, default=30.0)
    parser.add_argument("--rate", type=float, default=2.0, help="generations/s of each run")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp)
        src = source_run(base, int(args.seconds * args.rate) + 5)
        folder = base / "runs"
        folder.mkdir()
        stop = threading.Event()
        written: dict[tuple[str, int], float] = {}
        threads = [threading.Thread(target=writer, args=(src, folder / f"run-{i:03d}",
                                                         args.rate, stop, written))
                   for i in range(args.runs)]
        for t in threads:
            t.start()
        time.sleep(0.5)
        server = subprocess.Popen([sys.executable, "-m", "senmp", "serve", str(folder),
                                   "--port", "0"], stderr=subprocess.PIPE, text=True,
                                  env={**os.environ, "PYTHONPATH": str(ROOT / "src")})
        url = re.search(r"on (http://\S+/)", server.stderr.readline()).group(1)
        lags: list[float] = []
        updates = 0
        labels: dict[int, str] = {}
        started = time.monotonic()
        cpu0 = _cpu(server.pid)
        with urllib.request.urlopen(url + "events", timeout=60) as stream:
            for raw in stream:
                line = raw.decode()
                now = time.monotonic()
                if now - started > args.seconds:
                    break
                if not line.startswith("data: "):
                    continue
                for run in json.loads(line[6:])["runs"]:
                    updates += 1
                    labels[run["id"]] = run["label"]
                    for row in run["rows"]:
                        t = written.get((run["label"], int(row["generation"])))
                        if t is not None:
                            lags.append(now - t)
        wall = time.monotonic() - started
        cpu = _cpu(server.pid) - cpu0
        rss = _peak_rss_mb(server.pid)
        stop.set()
        server.terminate()
        server.wait()
        for t in threads:
            t.join()
    lags.sort()
    print(f"{args.runs} runs at {args.rate:g} generations/s each, {wall:.0f} s with the event "
          f"stream open")
    print(f"server CPU: {cpu / wall:.3f} core-seconds per second; peak memory {rss:.0f} MB")
    print(f"updates received: {updates}; rows: {len(lags)}; lag from write to page: median "
          f"{lags[len(lags) // 2]:.2f} s, 95th percentile {lags[int(len(lags) * 0.95)]:.2f} s")


def _cpu(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _peak_rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
    return float("nan")


if __name__ == "__main__":
    main()
