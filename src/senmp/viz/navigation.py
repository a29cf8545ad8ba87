"""The robot's trace over its world at chosen generations (thesis Figs. 32–34), replayed from a
run directory with the navigation task's own simulator (``senmp.run.replay``).

For generation g the ensemble recorded for g drives again, network after network, from the state
the run recorded at the start of that generation: the neuron state handed over between
generations (``resetactionpotential='false'``) and the robot's pose, contact state and bumper
reading (the logs ``start_v``, ``start_y``, ``start_robot``), so the replay repeats the recorded
turns exactly. Runs recorded before those logs existed have only the start pose
(``start_x``, ``start_y``, ``start_heading`` in ``generations.csv``): their replay starts the
neurons at rest and is approximate after generation 1; the panel title gives the replayed and
the recorded mean fitness side by side, so any difference this makes is visible.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from senmp.config.systems import TaskFigure
from senmp.run.records import RunRecord
from senmp.run.replay import replay_is_exact, replay_turns
from senmp.viz._mpl import Figure
from senmp.viz.curves import Series, curves_figure
from senmp.viz.runs import SystemFigures, choose_generations, ensemble
from senmp.viz.trajectories import Trace, WorldOutline, navigation_trace_figure


def world_outline(world) -> WorldOutline:  # world: senmp.tasks.navigation.World
    """What the figure draws of a navigation world: walls, start and goal region."""
    walls = np.asarray(world.segments, dtype=np.float64).reshape(-1, 2, 2)
    goal = None
    if world.goal is not None:
        x0, y0, x1, y1 = world.goal
        goal = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=np.float64)
    return WorldOutline(walls=walls, start=(float(world.start[0]), float(world.start[1])),
                        goal=goal)


def join_turns(paths: np.ndarray, steps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One polyline from the per-network traces ``(N, T + 1, 2)`` (NaN after a turn ends):
    positions and the index where each network takes over. A jump between turns (the robot put
    back at the start after reaching the goal) is broken with a NaN row."""
    pieces: list[np.ndarray] = []
    handovers: list[int] = []
    length = 0
    for path, count in zip(paths, steps, strict=True):
        p = path[: int(count) + 1]
        p = p[np.isfinite(p).all(axis=1)]
        if p.size == 0:
            continue
        if pieces and np.hypot(*(pieces[-1][-1] - p[0])) > 1e-6:
            pieces.append(np.full((1, 2), np.nan))
            length += 1
        handovers.append(length)
        pieces.append(p)
        length += len(p)
    if not pieces:
        return np.zeros((0, 2)), np.zeros(0, dtype=np.int64)
    return np.concatenate(pieces), np.asarray(handovers, dtype=np.int64)


def replay_generation(record: RunRecord, generation: int, task=None,
                      outputs: bool = False):  # -> (Trace, Turns, task)
    """Drive the ensemble of ``generation`` again from the state recorded at its start
    (:func:`senmp.run.replay.replay_turns`); the robot's trace as one polyline."""
    turns, task = replay_turns(record, generation, ensemble(record, generation), task, outputs)
    positions, handovers = join_turns(turns.trace, turns.steps)
    return Trace(positions=positions, handovers=handovers), turns, task


def navigation_of_run(
    record: RunRecord, generations: Sequence[int] | None = None
) -> Figure | None:
    """Robot traces at the chosen generations (default 10, 50, 100, 200 as in Fig. 32)."""
    gens = choose_generations(record, generations)
    traces, titles, task = [], [], None
    recorded = record.generations.get("mean_fitness")
    for g in gens:
        trace, turns, task = replay_generation(record, g, task)
        traces.append(trace)
        if replay_is_exact(record, g):
            note = ""
        elif recorded is not None:
            note = f" (neurons from rest; recorded {recorded[g - 1]:.2f} m)"
        else:
            note = " (neurons from rest)"
        titles.append(f"mean {turns.fitness.mean():.2f} m per turn{note}; "
                      f"{int(turns.onsets.sum())} contact onsets")
    assert task is not None
    fig = navigation_trace_figure(world_outline(task.world), traces, gens,
                                  title=f"Trace of the robot in {task.world.name}: the "
                                        f"{record.config.senmp.configs} networks of each "
                                        f"generation in turn")
    panels = [ax for ax in fig.axes if ax.get_title().startswith("GEN")]
    for ax, g, extra in zip(panels, gens, titles, strict=True):
        ax.set_title(f"GEN {g}\n{extra}", fontsize=8)
    return fig


def navigation_fitness_figure(series: Sequence[Series], runs: Sequence[RunRecord]) -> Figure:
    """Fitness per generation in metres per turn, Nomad units on the right axis (Fig. 35)."""
    from senmp.tasks.navigation.robot import NOMAD_UNIT

    fig = curves_figure(list(series), title="Fitness of the ensemble per generation",
                        ylabel="fitness: distance per turn (m)", value_label="mean fitness",
                        best_label="best fitness", show_cubic=len(runs) > 1)
    ax = fig.axes[0]

    def to_units(m: Any) -> Any:
        return m / NOMAD_UNIT

    def to_metres(u: Any) -> Any:
        return u * NOMAD_UNIT

    right = ax.secondary_yaxis("right", functions=(to_units, to_metres))
    right.set_ylabel("Nomad units (0.1 inch)")
    mark_world_changes(ax, runs)
    return fig


def mark_world_changes(ax: Any, runs: Sequence[RunRecord]) -> None:
    """A dashed vertical line at the first generation of each run's next world (Fig. 44)."""
    changes = set()
    for run in runs:
        world = run.generations.get("world")
        if world is not None and len(world) and (np.asarray(world) > 0).any():
            changes.add(int(np.asarray(run.generations["generation"])[np.argmax(world)]))
    for g in sorted(changes):
        ax.axvline(g, color="0.4", linestyle="--", linewidth=1.0, label=f"world change ({g})")


NAVIGATION_FIGURES = SystemFigures(
    (TaskFigure("navigation_trace", "Trace of the robot at chosen generations",
                navigation_of_run, takes_generations=True),),
    fitness_figure=navigation_fitness_figure)
"""The figures of ``<robotserver>`` runs: the robot's trace, and the fitness curve with the
world changes marked."""
