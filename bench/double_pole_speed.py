"""One 100,000-step DPV evaluation of the thesis network: compiled SENMP kernel vs plain C.

The network of ``examples/thesis/dpv.xml`` with the weights of a genome that balances the whole
100,000 steps runs through (a) the task's compiled episode kernel (network step + physics in one
Numba call), (b) the task's full ``evaluate`` of that one network (weights from the genome, then
the kernel) and (c) ``bench/c/dpv_reference.c``, the same computation as a plain C loop compiled
with ``gcc -O2``. Each figure is the best of ``--repeat`` runs on one core. Target (issue 3):
(a) at most 1.5 × (c).

    python bench/double_pole_speed.py [--repeat 7] [--genome G.npy] [--theta1 0.01]

Without ``--genome`` a DPV solution is found by a short seeded SENMP run and kept in
``bench/results/dpv_solution.npy``.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from senmp._atomic import atomic_write_text
from senmp.config import load_config
from senmp.model import TAU, lateral_weights
from senmp.search.senmp import Senmp, evaluation_generator
from senmp.tasks import make_task
from senmp.tasks.double_pole.task import episode_kernels

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "bench" / "results"
C_SOURCE = ROOT / "bench" / "c" / "dpv_reference.c"


def find_solution(config, seed: int = 3, generations: int = 500) -> np.ndarray:
    task = make_task(config)
    search = Senmp.from_config(config, task.spec.n, seed)
    for g in range(1, generations + 1):
        pop = search.ask()
        ev = task.evaluate(pop, task.draw(len(pop), evaluation_generator(seed, g)))
        hit = task.solution_index(ev)
        if hit is not None:
            return pop[hit]
        search.tell(ev.fitness)
    raise SystemExit(f"seed {seed}: no DPV solution within {generations} generations")


def build_reference() -> Path:
    if shutil.which("gcc") is None:
        raise SystemExit("gcc is needed to build the C reference")
    exe = RESULTS / "dpv_reference"
    subprocess.run(["gcc", "-O2", "-o", str(exe), str(C_SOURCE), "-lm"], check=True)
    return exe


def best_time(fn, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--genome", type=Path, help="a (19, 6) DPV genome (.npy)")
    ap.add_argument("--theta1", type=float, default=0.01, help="start angle of the long pole")
    args = ap.parse_args()
    RESULTS.mkdir(parents=True, exist_ok=True)
    config = load_config(ROOT / "examples/thesis/dpv.xml")
    task = make_task(config)
    spec, s = task.spec, task.setup

    cached = RESULTS / "dpv_solution.npy"
    if args.genome is not None:
        genome = np.load(args.genome)
    elif cached.exists():
        genome = np.load(cached)
    else:
        genome = find_solution(config)
        np.save(cached, genome)

    wf, wr = lateral_weights(spec, genome[None])
    wf, wr = np.ascontiguousarray(wf[0]), np.ascontiguousarray(wr[0])
    tau = np.ascontiguousarray(genome[:, TAU])
    final = np.empty(6)

    def kernel() -> int:
        final[:] = 0.0
        final[2] = args.theta1
        v, y = np.zeros(spec.n), np.zeros(spec.n)
        return episode_kernels(spec.program).episode(
            wf, wr, tau, v, y, final, s.markov, s.time, s.track_limit, s.half_length_1, s.out0,
            s.n_out, s.midpoint, np.empty(0), np.empty((0, 7)))

    steps = kernel()  # compiles
    if steps != s.time:
        raise SystemExit(f"this genome balances {steps} steps, not {s.time}: pass a solution")
    t_kernel = best_time(kernel, args.repeat)
    one = genome[None]
    theta = np.array([args.theta1])
    t_evaluate = best_time(lambda: task.evaluate(one, theta), args.repeat)

    exe = build_reference()
    blob = RESULTS / "dpv_reference_input.f64"
    np.concatenate([wf.ravel(), wr.ravel(), tau,
                    [args.theta1, s.time, s.track_limit, args.repeat]]).astype("<f8").tofile(blob)
    out = subprocess.run([str(exe), str(blob)], check=True, capture_output=True, text=True)
    lines = out.stdout.split("\n")
    c_steps, c_state, t_c = int(lines[0]), np.array(lines[1].split(), float), float(lines[2])

    ratio = t_kernel / t_c
    report = {
        "steps": steps, "c_steps": c_steps, "repeat": args.repeat, "theta1": args.theta1,
        "final_state_max_abs_difference": float(np.max(np.abs(final - c_state))),
        "kernel_seconds": t_kernel, "evaluate_seconds": t_evaluate, "c_seconds": t_c,
        "kernel_over_c": ratio, "evaluate_over_c": t_evaluate / t_c, "target": 1.5,
        "python": sys.version.split()[0],
    }
    atomic_write_text(RESULTS / "double_pole_speed.json", json.dumps(report, indent=2) + "\n")
    print(f"DPV network {spec.n} neurons, {steps:,} steps balanced (C: {c_steps:,}); final "
          f"states differ by at most {report['final_state_max_abs_difference']:.3g}")
    print(f"compiled kernel   {t_kernel * 1e3:8.2f} ms")
    print(f"task.evaluate     {t_evaluate * 1e3:8.2f} ms")
    print(f"plain C (gcc -O2) {t_c * 1e3:8.2f} ms")
    verdict = "meets" if ratio <= 1.5 else "MISSES"
    print(f"kernel / C = {ratio:.2f} ({verdict} the 1.5 target); evaluate / C = "
          f"{t_evaluate / t_c:.2f}")


if __name__ == "__main__":
    main()
