"""The thesis's real-world experiment in simulation (§7.3.3): an evolved controller drives,
without evolution, through a world such as ``corridor-80m`` for minutes of simulated time.

:func:`drive_world` is what a ``play`` of a navigation controller calls: one network drives the
whole time (or an ensemble takes turns as in the run), with the configuration's sim-to-real
model on or off, and the journey is summed up as a :class:`DriveResult`: how far along the
corridor it got, its collisions, whether it reached the world's goal region (the closed door of
``corridor-80m``) and which of the world's named openings it went through.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

import numpy as np

from senmp.config.types import Config
from senmp.errors import SenmpError
from senmp.model.network import NetworkSpec
from senmp.tasks.navigation.controller import NavigationController
from senmp.tasks.navigation.simulator import Simulator
from senmp.tasks.navigation.spec import SIM_TO_REAL, RobotServerConfig
from senmp.tasks.navigation.task import NavigationTask, robot_of
from senmp.tasks.navigation.world import World, load_world

THESIS_SECONDS = 360.0
"""§7.3.3: "it took about 6 minutes for the robot to travel along" the 80 m corridor."""


@dataclass
class DriveResult:
    """One journey of :func:`drive_world` (lengths in metres, times in seconds)."""

    world: str
    seconds: float  # simulated time driven
    period: float  # seconds per control step
    trajectory: np.ndarray  # (steps + 1, 2): the robot's centre, from the start pose
    distance: float  # along the corridor: the farthest the robot got along its start heading
    path_length: float  # the length of the trajectory
    collisions: int  # contact onsets (eq. 7.1's c)
    reached_goal: bool  # the centre entered the world's goal region at some step
    collisions_before_goal: int | None  # the onsets until it first did
    collision_points: np.ndarray  # (collisions, 2): where the robot's centre was after each
    goal_time: float | None  # when it first did
    opening: str | None  # the first of the world's openings the robot went through
    ended_behind: str | None  # the opening it was last through and not back, at the end
    crossings: list[tuple[float, str, bool]] = field(default_factory=list)
    """Every passage through an opening: time, name, and whether it led away from the start's
    side of the opening (True) or back (False)."""
    nonfinite: bool = False  # the network's outputs became NaN or infinite: it stopped there

    @property
    def mean_speed(self) -> float:
        return self.path_length / self.seconds if self.seconds > 0 else 0.0

    def row(self) -> dict[str, object]:
        """The scalar fields, for a table."""
        return {f.name: getattr(self, f.name) for f in fields(self)
                if f.name not in ("trajectory", "crossings", "collision_points")}


def drive_world(config: Config, genome: np.ndarray | NavigationController,
                world: World | str | None = None,
                seconds: float = THESIS_SECONDS, rng: np.random.Generator | None = None,
                sim_to_real: bool = True) -> DriveResult:
    """Drive ``genome`` in ``world`` (default: the configuration's) for ``seconds`` of simulated
    time from the world's start pose, the neurons at rest, without evolution.

    ``genome`` is one network ``(n, 6)`` (or ``(1, n, 6)``, or a :class:`NavigationController`,
    e.g. of :func:`senmp.run.controller.controller_from_run`), which drives the whole time, or
    an ensemble ``(N, n, 6)``, whose networks take turns of ``time`` steps in order, as in the
    run.
    ``sim_to_real`` keeps the configuration's sim-to-real attributes (sonar noise, dropouts,
    specular reflection, sensor period, command latency, speed limit); ``False`` drives the
    ideal simulator. The noise comes from ``rng`` alone (default: seed 0), so a journey is
    reproducible. A collision does not end the journey (``collideanddie`` is ignored), nor does
    the goal region send the robot back to the start.
    """
    given = config.system
    if not isinstance(given, RobotServerConfig):
        raise SenmpError(f"<{given.tag}> is not a navigation system")
    if given.connect:
        raise SenmpError("drive_world drives the embedded simulator; the configuration "
                         "connects to a robot server (connect='true')")
    defaults = RobotServerConfig()
    off = {} if sim_to_real else {a: getattr(defaults, a) for a in SIM_TO_REAL}
    config = config.with_system(collideanddie=False, **off)
    system = config.system
    assert isinstance(system, RobotServerConfig)
    spec = NetworkSpec.from_config(config.network)
    weights = None
    if isinstance(genome, NavigationController):
        if genome.genome is None:  # an exported controller: its weights drive
            weights = (genome.wf[None], genome.wr[None], genome.tau[None])
            genome = np.zeros((1, spec.n, 6))
        else:
            genome = genome.genome
    population = np.asarray(genome, dtype=np.float64)
    if population.ndim == 2:
        population = population[None]
    if population.ndim != 3 or population.shape[1:] != (spec.n, 6):
        raise SenmpError(f"a genome of shape {np.shape(genome)} does not fit this network: "
                         f"({spec.n}, 6) for one network, (N, {spec.n}, 6) for an ensemble")
    if not (math.isfinite(seconds) and seconds > 0):
        raise SenmpError(f"seconds must be a positive number, not {seconds}")
    if world is None or isinstance(world, str):
        world = load_world(world if world is not None else system.world)
    rng = np.random.default_rng(0) if rng is None else rng
    task = NavigationTask(config, spec, robot=Simulator(world, robot_of(config, spec)))
    total = max(1, int(round(seconds / system.sensorperiod)))
    size = population.shape[0]
    turn = total if size == 1 else system.time
    reset = task.reset_potentials
    pieces = [np.array([world.start[:2]], dtype=np.float64)]
    onsets = np.zeros(total, dtype=np.int64)  # contact onsets per control step
    nonfinite, done = False, 0
    # step by step (the neurons, the robot and the pending commands carry over exactly, the
    # neurons reset only where a network's turn begins), to know when each collision was
    while done < total and not nonfinite:
        net = population[(done // turn) % size][None]
        task.reset_potentials = reset and done % turn == 0
        draws = task.random_numbers(1, 1, rng) if task.noisy else None
        turns = task.drive(net, trace=True, draws=draws, steps=1, home=False, weights=weights)
        assert turns.trace is not None
        nonfinite = bool(turns.nonfinite[0])
        if int(turns.steps[0]):
            pieces.append(turns.trace[0, 1:2])
            onsets[done] = int(turns.onsets[0])
            done += 1
    path = np.concatenate(pieces)
    return summarise(world, path, system.sensorperiod, onsets[:done], nonfinite)


def summarise(world: World, path: np.ndarray, period: float, onsets: np.ndarray,
              nonfinite: bool = False) -> DriveResult:
    """The :class:`DriveResult` of a trajectory ``path`` ``(steps + 1, 2)`` (one point per
    control step of ``period`` seconds) driven in ``world`` from its start pose, with
    ``onsets`` ``(steps,)`` the contact onsets of each step."""
    x0, y0, heading = world.start
    ux, uy = math.cos(heading), math.sin(heading)
    along = (path[:, 0] - x0) * ux + (path[:, 1] - y0) * uy
    steps = np.diff(path, axis=0)
    in_goal = [t for t in range(path.shape[0]) if world.in_goal(path[t, 0], path[t, 1])]
    crossings = passages(world, path, period)
    away = [name for _, name, out in crossings if out]
    behind: list[str] = []
    for _, name, out in crossings:
        if out:
            behind.append(name)
        elif name in behind:
            behind.remove(name)
    return DriveResult(
        world=world.name, seconds=(path.shape[0] - 1) * period, period=period, trajectory=path,
        distance=float(along.max()), path_length=float(np.hypot(*steps.T).sum()),
        collisions=int(onsets.sum()), reached_goal=bool(in_goal),
        collision_points=path[1:][np.repeat(np.arange(onsets.size), onsets)],
        collisions_before_goal=int(onsets[:in_goal[0]].sum()) if in_goal else None,
        goal_time=in_goal[0] * period if in_goal else None,
        opening=away[0] if away else None, ended_behind=behind[-1] if behind else None,
        crossings=crossings, nonfinite=nonfinite)


def passages(world: World, path: np.ndarray, period: float) -> list[tuple[float, str, bool]]:
    """Where the robot's centre crossed one of ``world``'s openings: ``(time, name, away)``,
    ``away`` when it crossed from the side of the opening the start pose is on."""
    out: list[tuple[float, str, bool]] = []
    if not world.openings or path.shape[0] < 2:
        return out
    p, q = path[:-1], path[1:]
    sx, sy = world.start[0], world.start[1]
    for name, (ax, ay, bx, by) in world.openings:
        ex, ey = bx - ax, by - ay
        side_p = ex * (p[:, 1] - ay) - ey * (p[:, 0] - ax)
        side_q = ex * (q[:, 1] - ay) - ey * (q[:, 0] - ax)
        start_side = np.sign(ex * (sy - ay) - ey * (sx - ax))
        changed = np.flatnonzero((np.sign(side_p) != np.sign(side_q)) & (side_p != 0))
        for t in changed:
            # where along the opening the step crossed its line: within it, a passage
            dx, dy = q[t] - p[t]
            den = dx * ey - dy * ex
            if den == 0:
                continue
            u = ((ax - p[t, 0]) * dy - (ay - p[t, 1]) * dx) / den
            if 0.0 <= u <= 1.0:
                out.append(((t + 1) * period, name, bool(np.sign(side_p[t]) == start_side)))
    out.sort(key=lambda c: c[0])
    return out
