"""200 generations of the thesis navigation file (48 networks × 200 steps) on one core.

The whole run as ``senmp run`` does it — weights, compiled turns, migration, records and
checkpoints in a run directory — pinned to one CPU core. Compilation is timed apart: one
warm-up evaluation before the clock starts (Numba caches the kernels on disk, so only the
first run on a machine pays it). Target (issue 4): at most 5 minutes, goal under 2.

    python bench/navigation.py [--generations 200] [--seed 1] [--world corridor-turns]

The figures go to ``bench/results/navigation.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time
from pathlib import Path

import numpy as np

from senmp.config import load_config
from senmp.model.genome import initial_population
from senmp.run import Run
from senmp.tasks import make_task

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "bench" / "results"
THESIS = ROOT / "examples" / "thesis" / "navigation.xml"


def pin_to_one_core() -> int | None:
    try:
        core = min(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {core})
        return core
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        return None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--generations", type=int, default=200)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--world", default=None, help="world (default: the file's, corridor-turns)")
    args = ap.parse_args()
    core = pin_to_one_core()
    config = load_config(THESIS).with_epochs(args.generations)
    if args.world:
        config = config.with_system(world=args.world)

    t0 = time.perf_counter()
    warm = make_task(config)
    warm.evaluate(initial_population(config.senmp.configs, warm.spec.n,
                                     np.random.default_rng(0)))
    compile_s = time.perf_counter() - t0

    with tempfile.TemporaryDirectory() as tmp:
        run = Run(config, seed=args.seed, out=Path(tmp) / "run", workers=1)
        t0 = time.perf_counter()
        summary = run.run()
        wall = time.perf_counter() - t0
        rows = (Path(tmp) / "run" / "generations.csv").read_text().splitlines()
    header = rows[0].split(",")
    last = dict(zip(header, rows[-1].split(","), strict=True))
    steps = args.generations * config.senmp.configs * config.system.time
    result = {
        "file": str(THESIS.relative_to(ROOT)),
        "world": config.system.world or "corridor-turns",
        "generations": summary["generations"],
        "networks_per_generation": config.senmp.configs,
        "steps_per_network": config.system.time,
        "seed": args.seed,
        "core": core,
        "compile_and_warm_up_seconds": round(compile_s, 2),
        "run_seconds": round(wall, 2),
        "seconds_per_generation": round(wall / args.generations, 4),
        "microseconds_per_control_step": round(1e6 * wall / steps, 2),
        "target_seconds": 300,
        "goal_seconds": 120,
        "last_mean_fitness_m": float(last["mean_fitness"]),
        "machine": platform.processor() or platform.machine(),
        "python": platform.python_version(),
    }
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "navigation.json").write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))
    verdict = "meets the goal" if wall < 120 else ("meets the target" if wall <= 300 else
                                                  "MISSES the target")
    print(f"{args.generations} generations in {wall:.1f} s on one core: {verdict}")


if __name__ == "__main__":
    main()
