"""The thesis's real-world experiment (§7.3.3) in simulation, over several seeds.

For each seed: evolve the thesis's real-world network (``examples/thesis/navigation-real.xml``,
13-40-4) in the ideal simulator, by default 200 generations in corridor-turns (Fig. 32) and
then ``--rooms`` generations in corridor-rooms (the Fig. 34-like world, §7.3.3: the ensemble
was "first evolved in an environment that resembles the one shown in Figure 34"); then let the
champion (the fittest network of the last generation) drive, without evolution, ``--seconds``
of simulated time through corridor-80m with the sim-to-real model of
``examples/navigation/real-world.xml``, and once more in the ideal simulator for comparison.

    python bench/real_world.py [--seeds 10] [--first-seed 1] [--turns 200] [--rooms 200]
                               [--seconds 360] [--runs DIR]

Prints a Markdown table (docs/navigation.md) and writes ``bench/results/real-world.json``.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from senmp._atomic import atomic_write_text
from senmp.config import load_config
from senmp.run import Hook, Run, load_run
from senmp.tasks.navigation import drive_world

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "bench" / "results"
EVOLVE = ROOT / "examples" / "thesis" / "navigation-real.xml"
DRIVE = ROOT / "examples" / "navigation" / "real-world.xml"


class LastGeneration(Hook):
    """Keeps the last generation's ensemble and fitness."""

    def __init__(self) -> None:
        self.population: np.ndarray | None = None
        self.fitness: np.ndarray | None = None

    def after_generation(self, run: Any, result: Any) -> None:
        self.population = np.array(result.population)
        self.fitness = np.array(result.evaluation.fitness)


def evolve(seed: int, turns: int, rooms: int, out: Path,
           reuse: bool = False) -> tuple[np.ndarray, np.ndarray, float | None]:
    """The last ensemble of one run, its fitness and the run's wall time (s); with ``reuse``,
    of the run already in ``out`` if it has the generations (no wall time then)."""
    if reuse and (out / "summary.json").is_file():
        record = load_run(out)
        if len(record.fitness) == turns + rooms:
            return np.array(record.ensembles[-1]), np.array(record.fitness[-1]), None
    config = load_config(EVOLVE)
    if turns > 0:
        config = config.with_system(world="corridor-turns", nextworld="corridor-rooms",
                                    changeafter=turns)
    config = config.with_epochs(turns + rooms)
    last = LastGeneration()
    began = time.perf_counter()
    Run(config, seed=seed, out=out, workers=1, hooks=[last]).run()
    wall = time.perf_counter() - began
    assert last.population is not None and last.fitness is not None
    return last.population, last.fitness, wall


def main(argv: list[str] | None = None) -> dict[str, Any]:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=10)
    p.add_argument("--first-seed", type=int, default=1)
    p.add_argument("--turns", type=int, default=200,
                   help="generations in corridor-turns first (0: corridor-rooms only)")
    p.add_argument("--rooms", type=int, default=200, help="generations in corridor-rooms")
    p.add_argument("--seconds", type=float, default=360.0, help="simulated time of the drive")
    p.add_argument("--runs", type=Path, default=None,
                   help="keep the run directories here (default: a temporary directory)")
    p.add_argument("--reuse", action="store_true",
                   help="drive the runs already in --runs instead of evolving them again")
    p.add_argument("--out", type=Path, default=RESULTS / "real-world.json")
    argv = sys.argv[1:] if argv is None else argv
    args = p.parse_args(argv)
    drive = load_config(DRIVE)
    if drive.network != load_config(EVOLVE).network:
        raise SystemExit(f"{DRIVE.name} and {EVOLVE.name} describe different networks")
    began = time.perf_counter()
    rows: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory() as scratch:
        runs = args.runs if args.runs is not None else Path(scratch)
        for seed in range(args.first_seed, args.first_seed + args.seeds):
            ensemble, fitness, wall = evolve(seed, args.turns, args.rooms,
                                             runs / f"real-world-s{seed}", args.reuse)
            best = int(np.argmax(fitness))
            champion = ensemble[best]
            real = drive_world(drive, champion, seconds=args.seconds,
                               rng=np.random.default_rng(seed))
            ideal = drive_world(drive, champion, seconds=args.seconds, sim_to_real=False)
            turns = drive_world(drive, ensemble, seconds=args.seconds,
                                rng=np.random.default_rng(seed))
            row = {"seed": seed, "champion": best, "champion_fitness": float(fitness[best]),
                   "evolve_seconds": wall, "real": real.row(), "ideal": ideal.row(),
                   "ensemble": turns.row(), "real_crossings": real.crossings}
            rows.append(row)
            print(line(row), flush=True)
    total = time.perf_counter() - began
    report = {"machine": platform.platform(), "command": "python bench/real_world.py "
              + " ".join(argv), "turns": args.turns,
              "rooms": args.rooms, "seconds": args.seconds, "wall_seconds": total,
              "rows": rows}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(args.out, json.dumps(report, indent=2, default=float) + "\n")
    print()
    print(table(rows))
    print()
    print(others(rows))
    print(f"\nwall time {total:.0f} s")
    return report


def line(row: dict[str, Any]) -> str:
    r = row["real"]
    return (f"seed {row['seed']}: champion {row['champion_fitness']:.2f} m "
            f"({row['evolve_seconds'] or 0:.0f} s); 80 m world: {r['distance']:.1f} m, "
            f"{r['collisions']} collisions, closed door {'yes' if r['reached_goal'] else 'no'}, "
            f"opening {r['opening'] or '-'}, ended {r['ended_behind'] or 'in the corridor'}")


def _door(r: dict[str, Any]) -> str:
    return f"yes, at {r['goal_time']:.0f} s" if r["reached_goal"] else "no"


def _hits(r: dict[str, Any]) -> str:
    before = r["collisions_before_goal"]
    return f"{r['collisions']}" + (f" ({before})" if before is not None else "")


def table(rows: list[dict[str, Any]]) -> str:
    """The champion with the sim-to-real model: the Markdown table of docs/navigation.md."""
    out = ["| seed | along the corridor (m) | collisions in 6 min (before the closed door) | "
           "reached the closed door | first opening taken | where it ended |",
           "| ---: | ---: | ---: | --- | --- | --- |"]
    for row in rows:
        r = row["real"]
        out.append(f"| {row['seed']} | {r['distance']:.1f} | {_hits(r)} | {_door(r)} | "
                   f"{r['opening'] or '—'} | {r['ended_behind'] or 'corridor'} |")
    out.append(summary_row([row["real"] for row in rows]))
    return "\n".join(out)


def others(rows: list[dict[str, Any]]) -> str:
    """The same champions in the ideal simulator, and the whole last ensemble taking turns of
    20 s with the sim-to-real model."""
    out = ["| seed | ideal: along (m) | ideal: collisions (before) | ideal: closed door | "
           "ensemble: along (m) | ensemble: collisions (before) | ensemble: closed door |",
           "| ---: | ---: | ---: | --- | ---: | ---: | --- |"]
    for row in rows:
        i, e = row["ideal"], row["ensemble"]
        out.append(f"| {row['seed']} | {i['distance']:.1f} | {_hits(i)} | {_door(i)} | "
                   f"{e['distance']:.1f} | {_hits(e)} | {_door(e)} |")
    return "\n".join(out)


def summary_row(journeys: list[dict[str, Any]]) -> str:
    reached = [r for r in journeys if r["reached_goal"]]
    clean = sum(r["collisions_before_goal"] == 0 for r in reached)
    return (f"| mean | {np.mean([r['distance'] for r in journeys]):.1f} | "
            f"{np.mean([r['collisions'] for r in journeys]):.1f} | "
            f"{len(reached)} of {len(journeys)} ({clean} without a collision on the way) | | |")


if __name__ == "__main__":
    main()
