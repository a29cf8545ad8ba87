"""An example task registered from outside senmp: n-bit parity as ``<paritysystem>``.

The network sees every pattern of ``bits`` binary inputs, one step each from rest, and must
output 1 when an odd number of them is 1. Fitness is 1/(MSE + 0.001), as for XOR (which is
2-bit parity). ``pip install examples/plugin`` declares the entry point (see pyproject.toml);
then ``senmp run examples/plugin/parity.xml`` finds the system by its tag.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import product

import numpy as np

from senmp.config.schema import attribute, attrs_of
from senmp.model.networks import Networks
from senmp.tasks import Evaluation, SystemSpec, Task, TaskFigure
from senmp.tasks.base import finite_networks

EPSILON = 0.001


@dataclass(frozen=True)
class ParitySystemConfig:
    """``<paritysystem>``: one field per XML attribute (its type, default and range declared
    once, with ``attribute``), and the element's tag."""

    bits: int = attribute("int", 2, low=1, high=12, doc="inputs, and 2**bits patterns")
    stopifoptimal: bool = attribute("bool", True)
    enabletau: bool = attribute("bool", True)
    enablefeedback: bool = attribute("bool", True)
    tag = "paritysystem"


def patterns(bits: int) -> tuple[np.ndarray, np.ndarray]:
    """All ``2**bits`` input patterns ``(P, bits)`` and their parity ``(P,)``."""
    x = np.array(list(product((0.0, 1.0), repeat=bits)))
    return x, x.sum(axis=1) % 2


class ParityTask(Task):
    """Parity of ``bits`` inputs; solved by a network with MSE 0."""

    def __init__(self, config, spec) -> None:
        super().__init__(config, spec)
        self.stop_if_optimal = config.system.stopifoptimal
        self.inputs, self.targets = patterns(config.system.bits)

    def outputs(self, population: np.ndarray) -> np.ndarray:
        """The output ``(N, P)`` of every network for every pattern, each from rest."""
        nets = Networks(self.spec, population)
        out = np.empty((len(nets), len(self.inputs)))
        for p, x in enumerate(self.inputs):
            nets.reset()
            out[:, p] = nets.step(x)[:, 0]
        return out

    def evaluate(self, population: np.ndarray, draws: np.ndarray | None = None) -> Evaluation:
        out = self.outputs(population)
        mse = np.mean((out - self.targets) ** 2, axis=1)
        nonfinite = ~finite_networks(population) | ~np.isfinite(mse)
        return Evaluation(fitness=1.0 / (mse + EPSILON), solved=mse == 0.0,
                          extras={"nonfinite": nonfinite}).sanitised()

    def metrics(self, evaluation: Evaluation) -> dict[str, float]:
        return {"perfect_networks": float(np.count_nonzero(evaluation.solved))}


def parity_figure(record):
    """The outputs of the run's best network for every pattern, against the parity (a plain
    Matplotlib figure: no pyplot, so no global backend is touched)."""
    from matplotlib.figure import Figure

    from senmp.viz.runs import best_network, ensemble

    g, i = best_network(record)
    task = ParityTask(record.config, record.spec)
    out = task.outputs(ensemble(record, g)[i : i + 1])[0]
    fig = Figure(figsize=(6, 3), layout="constrained")
    ax = fig.add_subplot()
    ax.bar(np.arange(len(out)) - 0.2, task.targets, width=0.4, label="parity")
    ax.bar(np.arange(len(out)) + 0.2, out, width=0.4, label="network output")
    ax.set_xlabel("input pattern")
    ax.set_title(f"network {i} of generation {g}")
    ax.set_ylim(0, 1.4)
    ax.legend(loc="upper center", ncols=2, fontsize=8)
    return fig


SYSTEM = SystemSpec(
    tag="paritysystem",
    config=ParitySystemConfig,
    attrs=attrs_of(ParitySystemConfig),  # the attribute table, read from the dataclass
    task=ParityTask,
    io=lambda system, network: (system.bits, (1,)),  # feeds `bits` inputs, reads one output
    figures=(TaskFigure("parity_outputs", "Outputs of the best network for every pattern",
                        parity_figure),),
    name="parity",
    fitness_label="fitness 1/(MSE + 0.001)",
    fitness_log=True,
)
