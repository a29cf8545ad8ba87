"""The built-in bench peers: CMA-ES, neat-python and CoSyNE as :class:`~senmp.bench.peer.Peer`
objects, registered in :data:`senmp.bench.peer.PEERS`.

Each declares its name, label, units and options here and imports its method module (and so its
optional package, ``cma`` or ``neat``) only in ``run``: listing the peers and building the
command line work without the ``bench`` extra.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from senmp.arguments import at_least, float_between, positive
from senmp.bench.peer import BenchTask, PeerOption

CMA_SIGMA0_RANGE = (1e-6, 1e6)
"""``--cma-sigma0`` of the CMA-ES peer (in weight units): pycma fails an assertion of its own
far beyond it (at 1e308 or 5e-324)."""

HIDDEN_HELP = ("hidden units of the network (default: double pole 2 with velocities, 3 "
               "without; Gymnasium the SENMP network's)")


class CmaPeer:
    """CMA-ES (pycma) on a direct weight encoding of a fixed network
    (:mod:`senmp.bench.cma_peer`)."""

    name = "cma"
    label = "cma-es"
    unit = "tanh"
    benches = ("double-pole", "gymnasium")
    options = (
        PeerOption("hidden", at_least(0), None, "CMA-ES and CoSyNE network: " + HIDDEN_HELP),
        PeerOption("feedforward", positive, None,
                   "CMA-ES network: H hidden tanh units and one tanh output, feed-forward, no "
                   "biases (Igel 2003's 6-6-1 with H = 6)", benches=("double-pole",),
                   metavar="H"),
        PeerOption("sigma0", float_between(*CMA_SIGMA0_RANGE), 1.0,
                   "CMA-ES initial step size, 1e-06 to 1e+06 (default 1)"),
        PeerOption("popsize", positive, None, "CMA-ES population (default: cma's)"),
    )

    def run(self, seed: int, task: BenchTask, budget: int, options: Mapping[str, Any]
            ) -> dict[str, Any]:
        from senmp.bench.cma_peer import run_cma

        hidden, feedforward = options["hidden"], options.get("feedforward")
        linear = bool(task.preset is not None and task.preset.cma_linear and hidden is None
                      and feedforward is None)
        return run_cma(task.config, seed, max_evaluations=budget,
                       hidden=task.hidden if hidden is None else hidden,
                       sigma0=options["sigma0"], popsize=options["popsize"],
                       problem=task.seeded(seed), linear=linear, feedforward=feedforward)


class NeatPeer:
    """neat-python, the NEAT paper's parameters, its own graphs (:mod:`senmp.bench.neat_peer`)."""

    name = "neat"
    label = "neat-python"
    unit = "sigmoid"
    benches = ("double-pole", "gymnasium")
    options = (PeerOption("pop_size", positive, None,
                          "neat-python population (default: the NEAT paper's, 150 or 1000)"),)

    def run(self, seed: int, task: BenchTask, budget: int, options: Mapping[str, Any]
            ) -> dict[str, Any]:
        from senmp.bench.neat_peer import run_neat

        kind = task.preset.neat if task.preset is not None else "dpv"
        return run_neat(task.config, seed, kind, max_evaluations=budget,
                        pop_size=options["pop_size"], problem=task.seeded(seed))


class CosynePeer:
    """CoSyNE on the CMA-ES peer's network (:mod:`senmp.bench.cosyne_peer`)."""

    name = "cosyne"
    label = "cosyne"
    unit = "tanh"
    benches = ("double-pole",)
    options = (
        PeerOption("hidden", at_least(0), None, "CoSyNE network: " + HIDDEN_HELP,
                   flags=("--cma-hidden",)),
        PeerOption("variant", str, "paper",
                   "CoSyNE peer: the paper's Algorithm 1 (default) or the authors' CoSyNE 1.1 "
                   "code (docs/benchmark.md)", choices=("paper", "code")),
    )

    def run(self, seed: int, task: BenchTask, budget: int, options: Mapping[str, Any]
            ) -> dict[str, Any]:
        from senmp.bench.cosyne_peer import run_cosyne

        hidden = options["hidden"]
        return run_cosyne(task.config, seed, max_evaluations=budget,
                          hidden=task.hidden if hidden is None else hidden,
                          variant=options["variant"], problem=task.seeded(seed))


CMA = CmaPeer()
NEAT = NeatPeer()
COSYNE = CosynePeer()
