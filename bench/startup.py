"""Seconds from process start to the first evaluated generation, cold and warm cache.

For each experiment file a fresh process imports the command line (``senmp.cli``) and runs one
generation into a temporary run directory; the time is taken from just before the process is
started to the first ``after_generation`` hook. Three runs per file, each with its own
``NUMBA_CACHE_DIR`` (empty at first): the first-ever run (compiles its kernels), the second run
(loads them from the disk cache) and a second run with ``--workers 2`` (whose workers load them
too). The full ``python -m senmp.cli run FILE --epochs 1 --quiet`` wall time is shown as well.
Targets (issue 9): second run < 1.5 s; the workers add < 0.5 s.

    python bench/startup.py [--files xor dpv navigation] [--repeat 1]
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CHILD = """
import sys, time
import senmp.cli  # what the command line imports
import senmp
from senmp.run import Hook, Run

class FirstGeneration(Hook):
    def after_generation(self, run, result):
        if result.generation == 1:
            print(f"first-generation {time.time():.6f}", flush=True)

config = senmp.load_config(sys.argv[1])
Run(config, seed=1, out=sys.argv[2], workers=int(sys.argv[3]),
    hooks=[FirstGeneration()]).run(1)
"""


def _children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def first_generation(file: Path, cache: Path, workers: int) -> tuple[float, float]:
    """Seconds from starting a process to its first evaluated generation, and the CPU seconds
    of the whole run (its processes, workers included; the same on a busy machine)."""
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env.update(NUMBA_CACHE_DIR=str(cache), PYTHONPATH=str(ROOT / "src"))
    with tempfile.TemporaryDirectory() as out:
        cpu0, t0 = _children_cpu(), time.time()
        done = subprocess.run([sys.executable, "-c", CHILD, str(file), out + "/run", str(workers)],
                              env=env, capture_output=True, text=True, check=False)
        cpu = _children_cpu() - cpu0
    if done.returncode != 0:
        raise SystemExit(done.stderr[-2000:])
    stamp = next(line for line in done.stdout.splitlines() if line.startswith("first-generation"))
    return float(stamp.split()[1]) - t0, cpu


def cli_wall(file: Path, cache: Path) -> float:
    """Wall seconds of ``python -m senmp.cli run FILE --epochs 1 --quiet``."""
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env.update(NUMBA_CACHE_DIR=str(cache), PYTHONPATH=str(ROOT / "src"))
    with tempfile.TemporaryDirectory() as out:
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "senmp.cli", "run", str(file), "--epochs", "1",
                        "--seed", "1", "--workers", "1", "--quiet", "--out", out + "/run"],
                       env=env, check=True, capture_output=True)
        return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--files", nargs="+", default=["xor", "dpv", "navigation"])
    parser.add_argument("--repeat", type=int, default=1, help="warm runs (best taken)")
    args = parser.parse_args()
    print("seconds to the first evaluated generation (CPU seconds of the run in brackets)")
    print(f"{'file':<12}{'first run':>16}{'second run':>16}{'--workers 2':>16}{'added':>14}"
          f"{'cli wall':>10}")
    for stem in args.files:
        file = ROOT / "examples" / "thesis" / f"{stem}.xml"
        with tempfile.TemporaryDirectory() as cache:
            cold = first_generation(file, Path(cache), 1)
            warm = min(first_generation(file, Path(cache), 1) for _ in range(args.repeat))
            pool = min(first_generation(file, Path(cache), 2) for _ in range(args.repeat))
            wall = min(cli_wall(file, Path(cache)) for _ in range(args.repeat))
        cells = [f"{t:.2f} ({c:.2f})" for t, c in (cold, warm, pool)]
        added = f"{pool[0] - warm[0]:.2f} ({pool[1] - warm[1]:.2f})"
        print(f"{stem:<12}{cells[0]:>16}{cells[1]:>16}{cells[2]:>16}{added:>14}{wall:>10.2f}")


if __name__ == "__main__":
    main()
