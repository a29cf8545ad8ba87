"""A navigation run's network as a controller for a robot (``senmp drive``, ``senmp ros-bridge``).

:func:`controller_from_run` is the one place that builds the controller: from a run directory
(its genome and robot), or from an exported controller file (``senmp.load_policy``: its
weights, and the robot of the configuration it carries).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from senmp.errors import RunError, SenmpError
from senmp.run.records import ENSEMBLES, FITNESS, RunRecord, load_run

if TYPE_CHECKING:
    from senmp.tasks.navigation.controller import NavigationController

BEST = "best"
CHAMPION = "champion"


def choose_network(record: RunRecord, generation: int | str = BEST,
                   network: int | str = CHAMPION) -> tuple[int, int, float]:
    """``(generation, network, fitness)`` of the chosen network: ``generation`` 1..G or
    ``best`` (the first generation with the run's best fitness), ``network`` 0..N-1 or
    ``champion`` (that generation's fittest). Networks with non-finite genes or fitness are
    never chosen as best or champion."""
    fitness = np.asarray(record.fitness, dtype=np.float64)
    count = fitness.shape[0]
    if count == 0:
        raise RunError(f"{record.path}: the run has no evaluated generation yet")
    finite = record.finite_networks()
    scored = np.where(finite, fitness, -np.inf)
    if generation == BEST:
        g = int(np.argmax(scored.max(axis=1))) + 1
    else:
        g = int(generation)
        if not 1 <= g <= count:
            raise RunError(f"{record.path / FITNESS}: --generation {g} is outside the run's "
                           f"generations 1..{count}")
    row = scored[g - 1]
    if network == CHAMPION:
        if not np.isfinite(row).any():
            raise RunError(f"{record.path / ENSEMBLES}: generation {g} has no network with "
                           "finite genes and fitness")
        i = int(np.argmax(row))
    else:
        i = int(network)
        size = fitness.shape[1]
        if not 0 <= i < size:
            raise RunError(f"{record.path / ENSEMBLES}: --network {i} is outside the "
                           f"ensemble's networks 0..{size - 1}")
        if not finite[g - 1, i]:
            raise RunError(f"{record.path / ENSEMBLES}: network {i} of generation {g} has "
                           "non-finite genes or fitness")
    return g, i, float(fitness[g - 1, i])


def controller_from_run(run: str | Path, generation: int | str = BEST,
                        network: int | str = CHAMPION) -> NavigationController:
    """The controller of one network of the navigation run directory ``run`` (see
    :func:`choose_network`), for the robot the run evolved it for.

    ``run`` may also be an exported policy file (``.json``, ``.npz``, ``.onnx``): its weights
    drive the robot of the configuration in its provenance, exactly as the run's genome
    does; ``generation`` and ``network`` then stay at their defaults. A run or policy of
    another system is one :class:`~senmp.errors.SenmpError` line.
    """
    from senmp.tasks.navigation.controller import NavigationController
    from senmp.tasks.navigation.spec import RobotServerConfig
    from senmp.tasks.navigation.task import robot_of

    if is_policy_file(run):
        return _controller_from_policy(run, generation, network)
    record = load_run(run)
    system = record.config.system
    if not isinstance(system, RobotServerConfig):
        raise SenmpError(f"{record.path}: a run of <{system.tag}>, not a navigation run "
                         "(<robotserver>): only a navigation network drives a robot")
    g, i, fit = choose_network(record, generation, network)
    genome = np.array(record.ensembles[g - 1, i], dtype=np.float64)
    robot = robot_of(record.config, record.spec)
    source = f"{record.path} generation {g} network {i} (fitness {fit:.6g})"
    controller = NavigationController(record.spec, genome, robot, source=source)
    controller.provenance = {"run": str(record.path), "generation": g, "network": i,
                             "fitness": fit, "seed": record.config.senmp.seed}
    return controller


def is_policy_file(path: str | Path) -> bool:
    """Whether ``path`` names a policy file rather than a run directory (by its suffix, or
    being a file)."""
    from senmp.policy import SUFFIXES

    p = Path(path)
    return not p.is_dir() and (p.is_file() or p.suffix in SUFFIXES)


def _controller_from_policy(path: str | Path, generation: int | str,
                            network: int | str) -> NavigationController:
    from senmp.model.network import NetworkSpec
    from senmp.run.export import load_policy, policy_config
    from senmp.tasks.navigation.controller import NavigationController
    from senmp.tasks.navigation.spec import RobotServerConfig
    from senmp.tasks.navigation.task import robot_of

    if generation != BEST or network != CHAMPION:
        raise SenmpError(f"{path}: a policy file is one network already (--generation and "
                         "--network choose one of a run directory)")
    policy = load_policy(path)
    config = policy_config(policy)
    if not isinstance(config.system, RobotServerConfig):
        raise SenmpError(f"{path}: a policy of <{config.system.tag}>, not of a navigation run "
                         "(<robotserver>): only a navigation network drives a robot")
    spec = NetworkSpec.from_config(config.network)
    forward, recurrent = policy.weights
    prov = policy.provenance
    source = (f"{path} (generation {prov.get('generation', '?')} network "
              f"{prov.get('network', '?')}, fitness {prov.get('fitness', float('nan')):.6g})")
    controller = NavigationController(spec, None, robot_of(config, spec), source=source,
                                      weights=(forward, recurrent, policy.tau))
    controller.provenance = {key: prov[key] for key in ("run", "generation", "network",
                                                        "fitness", "seed") if key in prov}
    controller.provenance["policy"] = str(path)
    return controller
