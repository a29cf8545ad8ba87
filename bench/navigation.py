"""200 generations of the thesis navigation file (48 networks × 200 steps) on one core.

The whole run as ``senmp run`` does it — weights, compiled turns, migration, records and
checkpoints in a run directory — pinned to one CPU core. Compilation is timed apart: one
warm-up evaluation before the clock starts (the turn kernel is compiled once per process).
Target (issue 4): at most 5 minutes, goal under 2.

    python bench/navigation.py [--generations 200] [--seed 1] [--world corridor-turns]

The figures go to ``bench/results/navigation.json``.

``--driver`` instead lets a hand-written reactive driver (:func:`reactive_driver`) take the
thesis robot through ``--turns`` consecutive 200-step turns in each world named (default: every
shipped world) and reports its mean eq. 7.1 fitness per turn: what competent, collision-free
corridor driving scores in a world, the yardstick for an evolved ensemble's mean there
(``bench/results/navigation-driver.json``).

    python bench/navigation.py --driver [--turns 200] [--world corridor-turns --world …]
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

from senmp._atomic import atomic_write_text
from senmp.config import load_config
from senmp.model.genome import initial_population
from senmp.run import Run
from senmp.tasks import make_task
from senmp.tasks.navigation import RobotSpec, Simulator, load_world, shipped_worlds, turn_fitness
from senmp.tasks.navigation.robot import NOMAD_UNIT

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


def reactive_driver(sonars: np.ndarray, gain: float = 1.5, slow: float = 0.5,
                    stop: float = 0.5) -> tuple[float, float]:
    """Wheel commands (fractions of the top speed, left and right) of a wall-balancing driver
    from the 7 front sonar distances (m, rightmost first): steer towards the side with more
    room, ``gain`` per 3.5 m of difference between the mean of the three left and the three
    right sonars; full speed ahead when the nearest of the three middle sonars reads more than
    ``0.3 + slow`` m, slower down to 0.3 m; closer than ``stop``, spin in place towards the
    roomier side."""
    right, left, front = sonars[0:3].mean(), sonars[4:7].mean(), sonars[2:5].min()
    if front < stop:
        return (-0.5, 0.5) if left >= right else (0.5, -0.5)
    turn = gain * (left - right) / 3.5
    ahead = float(np.clip((front - 0.3) / slow, 0.0, 1.0))
    return float(np.clip(ahead - turn, -1, 1)), float(np.clip(ahead + turn, -1, 1))


def drive_reference(world_name: str, turns: int) -> dict[str, object]:
    """:func:`reactive_driver` through ``turns`` consecutive turns of the thesis robot (200
    steps each, hand-over and goal region as in a run); eq. 7.1 with ``p_c`` 0.2."""
    config = load_config(THESIS)
    system = config.system
    world = load_world(world_name)
    sim = Simulator(world, RobotSpec.from_config(system))
    top = sim.robot.max_wheel_speed
    fitness, distance, onsets = [], [], []
    for _ in range(turns):
        start, before = sim.pose.copy(), sim.onsets
        for _ in range(system.time):
            left, right = reactive_driver(sim.distances)
            sim.step(left * top, right * top)
        s = float(np.hypot(*(sim.pose[:2] - start[:2])))
        c = sim.onsets - before
        distance.append(s)
        onsets.append(c)
        fitness.append(float(turn_fitness(s, c, system.collisionpenalty)))
        if world.in_goal(sim.pose[0], sim.pose[1]):
            sim.reset(world.start)
    return {"world": world.name, "turns": turns,
            "mean_fitness_m": round(float(np.mean(fitness)), 3),
            "mean_fitness_nomad": round(float(np.mean(fitness)) / NOMAD_UNIT),
            "mean_distance_m": round(float(np.mean(distance)), 3),
            "collision_free": round(float(np.mean(np.array(onsets) == 0)), 3)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--generations", type=int, default=200)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--world", action="append", default=None,
                    help="world (default: the file's, corridor-turns; with --driver: every "
                         "shipped world); repeat for several with --driver")
    ap.add_argument("--driver", action="store_true",
                    help="score the hand-written reactive driver instead of evolving")
    ap.add_argument("--turns", type=int, default=200, help="turns of the driver per world")
    args = ap.parse_args()
    if args.driver:
        results = [drive_reference(w, args.turns) for w in (args.world or shipped_worlds())]
        RESULTS.mkdir(parents=True, exist_ok=True)
        atomic_write_text(RESULTS / "navigation-driver.json",
                          json.dumps(results, indent=2) + "\n")
        for r in results:
            print(f"{r['world']:20s} {r['mean_fitness_m']:5.2f} m per turn "
                  f"({r['mean_fitness_nomad']} Nomad units), collision-free "
                  f"{r['collision_free']:.2f}")
        return
    if args.world and len(args.world) > 1:
        ap.error("one --world for a run")
    core = pin_to_one_core()
    config = load_config(THESIS).with_epochs(args.generations)
    if args.world:
        config = config.with_system(world=args.world[0])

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
    atomic_write_text(RESULTS / "navigation.json", json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))
    verdict = "meets the goal" if wall < 120 else ("meets the target" if wall <= 300 else
                                                  "MISSES the target")
    print(f"{args.generations} generations in {wall:.1f} s on one core: {verdict}")


if __name__ == "__main__":
    main()
