"""A navigation run's generation driven again from its run directory, for its figures (the
robot's trace) and the analyses (every node's output): the same turns the run recorded.

For generation g the ensemble recorded for g drives again, network after network, from the state
the run recorded at the start of that generation: the neuron state handed over between
generations and the robot's pose, contact state and bumper reading (the logs ``start_v``,
``start_y``, ``start_robot``), so the replay repeats the recorded turns exactly. Runs recorded
before those logs existed have only the start pose (``start_x``, ``start_y``, ``start_heading``
in ``generations.csv``): their replay starts the neurons at rest and is approximate after
generation 1.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from senmp.run.records import RunRecord

TAKE_OVER_LOGS = ("start_v", "start_y", "start_robot")  # NavigationTask.recorded_extras


def world_of(record: RunRecord, generation: int) -> str | None:
    """The world ``generation`` drove in: ``nextworld`` once the run's ``world`` column says so."""
    system = record.config.system
    column = record.generations.get("world")
    if column is not None and len(column) >= generation and column[generation - 1] > 0:
        return str(getattr(system, "nextworld", None))
    return getattr(system, "world", None)


def _log(record: RunRecord, key: str) -> np.ndarray:
    log = record.log(key)
    assert log is not None, key
    return log


def replay_is_exact(record: RunRecord, generation: int) -> bool:
    """Whether the run recorded the state ``generation`` took over (so its replay is exact)."""
    logs = [record.log(k) for k in TAKE_OVER_LOGS]
    return all(log is not None and log.shape[0] >= generation for log in logs)


def replay_turns(record: RunRecord, generation: int, population: np.ndarray, task: Any = None,
                 outputs: bool = False) -> tuple[Any, Any]:
    """Drive ``population`` (the networks of ``generation`` to replay) again from the state
    recorded at its start: exactly when the run recorded the take-over state, else from the
    recorded pose with the neurons at rest (:func:`replay_is_exact` tells which). ``outputs``
    logs every node's output of every step (``Turns.node_outputs``, ``(N, time, n)``) whatever
    the run's ``enablenodeoutputlog``. Returns the turns (with their traces) and the task,
    to pass again for the next generation of the same world."""
    from senmp.tasks.navigation import NavigationTask, Simulator, load_world
    from senmp.tasks.navigation.task import robot_of

    i = generation - 1
    name = world_of(record, generation)
    if task is None or getattr(task, "replay_world", None) != name:
        robot = Simulator(load_world(name), robot_of(record.config, record.spec))
        task = NavigationTask(record.config, record.spec, robot=robot)
        task.replay_world = name
    task.log_outputs = outputs or record.config.senmp.enablenodeoutputlog
    if replay_is_exact(record, generation):
        task.take_over(*(np.array(_log(record, k)[i]) for k in TAKE_OVER_LOGS))
    else:
        cols = record.generations
        if all(k in cols for k in ("start_x", "start_y", "start_heading")):
            pose = (float(cols["start_x"][i]), float(cols["start_y"][i]),
                    float(cols["start_heading"][i]))
        else:
            pose = None
        task.robot.reset(pose)
        task.v[:] = 0.0
        task.y[:] = 0.0
    return task.drive(population, trace=True), task
