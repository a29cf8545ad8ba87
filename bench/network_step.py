"""Network steps per second for the thesis DPV network, one network on one core.

The network of ``examples/thesis/dpv.xml`` (6 inputs, 1 bias, 10 tanh, 2 tanh, forward and
recurrent edges as in the file) runs ``--steps`` steps inside one compiled call, with the step
specialised to the network (``NetworkSpec.step``) and with the generic interpreter
(``senmp.model.network_step``). The figure is the best of ``--repeat`` timings.
Target (issue 2): at least 2,000,000 steps/s.

    python bench/network_step.py [--steps 2000000] [--repeat 5]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from numba import njit

from senmp.config import load_config
from senmp.model import TAU, NetworkSpec, initial_population, lateral_weights, network_step

ROOT = Path(__file__).resolve().parents[1]


@njit(cache=True)
def _drive_generic(program, wf, wr, tau, v, y, inputs, steps):
    for t in range(steps):
        network_step(program, wf, wr, tau, v, y, inputs[t % inputs.shape[0]])
    return y[-1]


@njit
def _drive_specialised(step, wf, wr, tau, v, y, inputs, steps):
    for t in range(steps):
        step(wf, wr, tau, v, y, inputs[t % inputs.shape[0]])
    return y[-1]


def _time(fn, first, wf, wr, tau, n, inputs, steps, repeat) -> float:
    fn(first, wf, wr, tau, np.zeros(n), np.zeros(n), inputs, 10)
    best = float("inf")
    for _ in range(repeat):
        v, y = np.zeros(n), np.zeros(n)
        t0 = time.perf_counter()
        fn(first, wf, wr, tau, v, y, inputs, steps)
        best = min(best, time.perf_counter() - t0)
    return steps / best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=2_000_000)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    spec = NetworkSpec.from_config(load_config(ROOT / "examples/thesis/dpv.xml").network)
    rng = np.random.default_rng(0)
    pop = initial_population(1, spec.n, rng, lambda_=0.5)
    pop[..., 3] = rng.normal(0, 1, pop.shape[:2])
    wf, wr = lateral_weights(spec, pop)
    wf, wr, tau = wf[0], wr[0], np.ascontiguousarray(pop[0, :, TAU])
    inputs = rng.uniform(-1, 1, (1024, spec.n_sensory))
    edges = int(spec.forward_mask.sum() + spec.recurrent_mask.sum())
    print(f"DPV network: {spec.n} neurons, {edges} edges, {args.steps:,} steps, best of "
          f"{args.repeat}")
    for name, fn, first in (("specialised", _drive_specialised, spec.step),
                            ("interpreted", _drive_generic, spec.program)):
        rate = _time(fn, first, wf, wr, tau, spec.n, inputs, args.steps, args.repeat)
        print(f"  {name:12s} {rate:12,.0f} steps/s  ({1e9 / rate:6.1f} ns/step)")


if __name__ == "__main__":
    main()
