"""``<functionsystem>``: a fitness function written in Python, ``f(networks) -> (N,)``.

The file states the network (its ``inputs`` and ``outputs`` are checked against the layers like
any system's), the program gives the function: ``Run(config, fitness=f)``, and to continue a
recorded run ``Run.resume(path, fitness=f)``. ``f`` receives a :class:`~senmp.model.networks.
Networks` at rest and returns one finite fitness >= 0 per network (larger is better); a network
with fitness >= ``target`` counts as a solution. The command line cannot run or resume such a
file (it has no function to call).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from senmp import policy as pol
from senmp.config.schema import attribute, attrs_of
from senmp.config.systems import Sizes, SystemSpec, failure
from senmp.config.types import Config, NetworkConfig
from senmp.errors import RunError, SenmpError
from senmp.model.network import NetworkSpec
from senmp.model.networks import Networks
from senmp.policy import ControllerIO
from senmp.tasks.base import Evaluation, Task, finite_networks

Fitness = Callable[[Networks], np.ndarray]


@dataclass(frozen=True)
class FunctionSystemConfig:
    """``<functionsystem>``: a Python fitness function ``f(networks) -> (N,)`` (not a thesis
    system); the file states the network's sizes, the run gives the function."""

    inputs: int = attribute("int", low=1, high=100_000, doc="sensory inputs the function feeds")
    outputs: int = attribute("int", low=1, high=100_000,
                             doc="output neurons the function reads")
    target: float | None = attribute("float", None, low=0,
                                     doc="fitness at which a network counts as solved")
    stopifoptimal: bool = attribute("bool", True)
    enabletau: bool = attribute("bool", True)
    enablefeedback: bool = attribute("bool", True)
    tag = "functionsystem"


class FunctionTask(Task):
    """Evaluate an ensemble with a Python function of its :class:`Networks`."""

    def __init__(self, fitness: Fitness, config: Config, spec: NetworkSpec | None = None) -> None:
        super().__init__(config, spec or NetworkSpec.from_config(config.network))
        if not callable(fitness):
            raise RunError(f"the fitness function must be callable, got {type(fitness).__name__}")
        self.fitness = fitness
        system = config.system
        self.target = system.target if isinstance(system, FunctionSystemConfig) else None
        self.stop_if_optimal = bool(system.stopifoptimal)

    def evaluate(self, population: np.ndarray, draws: np.ndarray | None = None) -> Evaluation:
        """The function's fitness; a network with non-finite genes or weights, or a non-finite
        fitness, fails (fitness 0). A function that raises, or returns other than one number
        per network, or a negative one, is a :class:`RunError`."""
        networks = Networks(self.spec, population)
        size = len(networks)
        name = getattr(self.fitness, "__name__", "the fitness function")
        try:
            returned = self.fitness(networks)
        except (SenmpError, KeyboardInterrupt):
            raise
        except BaseException as exc:  # the function's own failure (sys.exit too): one line
            raise RunError(f"{name} failed ({failure(exc)})") from exc
        try:
            values = np.asarray(returned)
        except Exception as exc:
            raise RunError(f"{name} returned no array of numbers ({failure(exc)})") from None
        if values.dtype.kind not in "iuf":
            raise RunError(f"{name} returned no array of numbers (dtype {values.dtype})")
        fitness = values.astype(np.float64)
        if fitness.shape != (size,):
            raise RunError(f"{name} returned shape {fitness.shape}, expected ({size},): one "
                           f"fitness per network")
        bad = np.flatnonzero(np.isfinite(fitness) & (fitness < 0))
        if bad.size:
            raise RunError(f"{name} returned {float(fitness[bad[0]])!r} for network {bad[0]}: "
                           f"fitness is >= 0, larger is better (shift or transform it)")
        nonfinite = ~finite_networks(networks.population, *networks.weights) | ~np.isfinite(
            fitness)
        solved = np.zeros(size, dtype=bool) if self.target is None else fitness >= self.target
        return Evaluation(fitness=fitness, solved=solved,
                          extras={"nonfinite": nonfinite}).sanitised()


def function_task_from_config(config: Config, spec: NetworkSpec) -> Task:
    """What the registry makes of a ``<functionsystem>`` file alone: nothing it can run."""
    raise RunError("<functionsystem> takes its fitness function from Python: "
                   "Run(config, fitness=f), or Run.resume(path, fitness=f) to continue; "
                   "'senmp run' and 'senmp resume' cannot run it")


def _io(system: FunctionSystemConfig, network: NetworkConfig) -> Sizes:
    """The sizes the file states."""
    return Sizes(system.inputs, (system.outputs,))


def controller_io(config: Config, spec: NetworkSpec, history: Any = None) -> ControllerIO:
    """A fitness function's controller: what ``Networks.step`` takes and gives — the sensory
    inputs as they are, the output neurons' values out."""
    return ControllerIO((pol.identity(spec.n_sensory),), pol.outputs(spec.n_outputs),
                        environment={"system": "functionsystem"},
                        description="a fitness function's network: inputs -> output values")


SYSTEM = SystemSpec(
    "functionsystem", FunctionSystemConfig, attrs_of(FunctionSystemConfig),
    function_task_from_config, _io, name="fitness function", controller=controller_io)
"""``<functionsystem>``: what senmp knows about a fitness function as a system."""
