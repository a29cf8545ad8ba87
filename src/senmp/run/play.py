"""A controller played without evolving (``senmp play``; docs/policy.md, "Play it").

:func:`play` takes a run directory's network or an exported policy file — both through
:func:`senmp.run.export.load_policy`, so the two give the same numbers — and runs it on its
task as the run did: the double pole through the task's compiled episode with the file's
weights (its episodes, the thesis's 100,000-step test and the 625 generalisation starts),
navigation through the simulator with :class:`~senmp.tasks.navigation.controller.
NavigationController` (the run's compiled step), a Gymnasium env in a plain loop over the
NumPy :class:`~senmp.policy.Policy`, XOR on its four patterns. Without ``seed`` and
``episodes`` the episodes are the run's own for that network (the start angle or env seeds
the run drew for it), so what is printed is what the run recorded. What a video needs (cart
states, robot poses and sonar ranges, Gymnasium frames) is collected for the first episode
and drawn by :mod:`senmp.viz.play`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from senmp.config.types import Config
from senmp.errors import SenmpError
from senmp.model.network import NetworkSpec
from senmp.policy import Policy
from senmp.run.controller import BEST, CHAMPION, is_policy_file
from senmp.run.export import load_policy, policy_config
from senmp.search.streams import evaluation_generator

DEFAULT_EPISODES = 5
"""Episodes played when ``seed`` or ``episodes`` is given (else the run's own)."""
VIDEO_SECONDS = 20.0
"""Simulated seconds of the first episode a video shows at most (double pole, navigation)."""
GYM_VIDEO_FRAMES = 1000
"""Frames of the first Gymnasium episode a video shows at most."""
SYSTEMS = ("doublepolesystem", "robotserver", "gymnasiumsystem", "xorsystem")


@dataclass
class Played:
    """What :func:`play` measured: per-episode ``rows`` (name → value), their ``columns`` in
    order, the ``unit`` of the headline figure (its column ``headline``), the double pole's
    ``tests``, the provenance and what a video draws (``frames``: system-specific data)."""

    system: str
    source: str
    episodes_from: str
    columns: tuple[str, ...]
    headline: str
    rows: list[dict[str, float]] = field(default_factory=list)
    tests: dict[str, Any] = field(default_factory=dict)
    recorded: float | None = None
    video: dict[str, Any] | None = None

    def mean(self, column: str) -> float:
        return float(np.mean([row[column] for row in self.rows])) if self.rows else math.nan


@dataclass
class Source:
    """A policy with the configuration and network of the run it came from."""

    policy: Policy
    config: Config
    spec: NetworkSpec

    @property
    def tag(self) -> str:
        return str(self.config.system.tag)


def open_source(path: str | Path, generation: int | str = BEST,
                network: int | str = CHAMPION) -> Source:
    """The policy of a run directory's network or of a policy file, with its configuration
    (one line for a missing or damaged one, or a system ``senmp play`` cannot play)."""
    p = Path(path)
    if not p.exists():
        raise SenmpError(f"{p}: no such run directory or policy file")
    if is_policy_file(p) and (generation != BEST or network != CHAMPION):
        raise SenmpError(f"{p}: a policy file is one network already (--generation and "
                         "--network choose one of a run directory)")
    policy = load_policy(p, generation, network)
    config = policy_config(policy)
    if config.system.tag not in SYSTEMS:
        raise SenmpError(f"{p}: senmp play plays double pole, navigation, Gymnasium and XOR "
                         f"controllers, not <{config.system.tag}>")
    return Source(policy, config, NetworkSpec.from_config(config.network))


def _own_draws(source: Source) -> Any:
    """The draws the run made for this network in its generation (its start data)."""
    from senmp.tasks.base import make_task

    prov = source.policy.provenance
    task = make_task(source.config, source.spec)
    draws = task.draw(int(source.config.senmp.configs),
                      evaluation_generator(int(prov["seed"]), int(prov["generation"])))
    return None if draws is None else draws[int(prov["network"])]


def _has_run_draws(source: Source) -> bool:
    prov = source.policy.provenance
    return all(isinstance(prov.get(k), int) for k in ("seed", "generation", "network"))


def play(path: str | Path, episodes: int | None = None, seed: int | None = None,
         world: str | None = None, generation: int | str = BEST,
         network: int | str = CHAMPION, duration: float | None = None,
         video: bool = False, sim_to_real: str | Path | None = None) -> Played:
    """Play one controller (see the module); ``video`` collects the first episode's frames.
    ``world`` (navigation only) and ``duration`` (simulated seconds per episode, navigation
    only) replace the run's own. ``sim_to_real`` (navigation only) is an experiment file whose
    ``<robotserver>`` gives the drive its world and sim-to-real model (e.g.
    ``examples/navigation/real-world.xml``): a champion evolved in the ideal simulator then
    drives under the real robot's conditions (thesis §7.3.3)."""
    source = open_source(path, generation, network)
    if sim_to_real is not None:
        source = _with_conditions(source, path, sim_to_real)
    if world is not None and source.tag != "robotserver":
        raise SenmpError(f"{path}: --world is for navigation controllers, this one is "
                         f"<{source.tag}>")
    if duration is not None and source.tag != "robotserver":
        raise SenmpError(f"{path}: --duration is for navigation controllers, this one is "
                         f"<{source.tag}>")
    if seed is not None and source.tag in ("robotserver", "xorsystem"):
        raise SenmpError(f"{path}: --seed is for the double pole's and Gymnasium's episodes; "
                         f"a <{source.tag}> controller's are drawn from nothing (each one is "
                         "the same)")
    if video and source.tag == "xorsystem":
        raise SenmpError(f"{path}: an XOR controller has nothing to draw (--video is for the "
                         "double pole, navigation and Gymnasium)")
    if source.tag == "doublepolesystem":
        return _double_pole(source, episodes, seed, video)
    if source.tag == "robotserver":
        return _navigation(source, episodes, world, duration, video)
    if source.tag == "gymnasiumsystem":
        return _gymnasium(source, episodes, seed, video)
    return _xor(source)


def _with_conditions(source: Source, path: str | Path, conditions: str | Path) -> Source:
    """``source`` with the world and the sim-to-real attributes of ``conditions``."""
    from dataclasses import replace

    from senmp.config import load_config
    from senmp.tasks.navigation.spec import SIM_TO_REAL

    if source.tag != "robotserver":
        raise SenmpError(f"{path}: --sim-to-real is for navigation controllers, this one is "
                         f"<{source.tag}>")
    given = load_config(conditions)
    if given.system.tag != "robotserver":
        raise SenmpError(f"{conditions}: --sim-to-real takes a file with a <robotserver>, this "
                         f"one has <{given.system.tag}>")
    changes = {a: getattr(given.system, a) for a in (*SIM_TO_REAL, "world")}
    return replace(source, config=source.config.with_system(**changes))


def _label(source: Source) -> str:
    prov = source.policy.provenance
    return (f"{source.policy.source}: <{source.tag}>, generation {prov.get('generation', '?')} "
            f"network {prov.get('network', '?')} (recorded fitness "
            f"{prov.get('fitness', math.nan):.6g})")


# -- the double pole --------------------------------------------------------------------------
def _double_pole(source: Source, episodes: int | None, seed: int | None,
                 video: bool) -> Played:
    from senmp.tasks.base import make_task
    from senmp.tasks.double_pole import gruau, physics

    task: Any = make_task(source.config, source.spec)
    s = task.setup
    forward, recurrent = source.policy.weights
    tau = source.policy.tau
    thesis = s.protocol == "thesis"
    own = episodes is None and seed is None
    if own:
        if thesis and _has_run_draws(source):
            theta1s = np.array([float(_own_draws(source))])
            where = "the run's own episode of this network (its start angle)"
        else:
            theta1s = np.array([s.start_theta1 if not thesis else 0.0])
            where = ("the protocol's start" if not thesis
                     else "θ1 = 0 (the policy does not say which run drew it)")
    else:
        count = DEFAULT_EPISODES if episodes is None else episodes
        seed_ = 0 if seed is None else seed
        if thesis:
            theta1s = physics.draw_theta1(count, np.random.default_rng(seed_))
            where = f"{count} episodes, θ1 ~ U[-1°, 1°] from seed {seed_}"
        else:
            theta1s = np.full(count, s.start_theta1)
            where = f"{count} episodes from the protocol's fixed start"
    steps = int(s.time) if thesis else gruau.EPISODE_STEPS
    played = Played("doublepolesystem", _label(source), where,
                    ("theta1_rad", "balanced_steps", "seconds"), "balanced_steps",
                    recorded=float(source.policy.provenance.get("fitness", math.nan)))
    for k, theta1 in enumerate(theta1s):
        trajectory = task.trajectory_of(forward, recurrent, tau, steps,
                                        physics.initial_state(float(theta1)))
        balanced = len(trajectory) - 1
        played.rows.append({"theta1_rad": float(theta1), "balanced_steps": float(balanced),
                            "seconds": balanced * physics.RK4_STEP * physics.SUBSTEPS})
        if video and k == 0:
            keep = int(round(VIDEO_SECONDS / (physics.RK4_STEP * physics.SUBSTEPS))) + 1
            played.video = {"kind": "double_pole", "states": trajectory[:keep, :6].copy(),
                            "forces": trajectory[:keep, 6].copy(),
                            "dt": physics.RK4_STEP * physics.SUBSTEPS,
                            "track_limit": s.track_limit, "pole_length": 2 * s.half_length_1,
                            "failed_at": balanced if balanced < steps else None}
    long_theta1 = float(theta1s[0]) if thesis else float(s.start_theta1)
    lasted, score = task.solution_tests(forward, recurrent, tau, long_theta1)
    played.tests = {"long_test_steps": lasted, "long_test_of": gruau.LONG_TEST_STEPS,
                    "long_test_theta1": long_theta1,
                    "long_test_passed": lasted >= gruau.LONG_TEST_STEPS,
                    "generalisation": score, "generalisation_of": len(gruau.GENERALISATION_STARTS),
                    "generalisation_pass": gruau.GENERALISATION_PASS,
                    "generalisation_passed": score >= gruau.GENERALISATION_PASS}
    return played


# -- navigation ---------------------------------------------------------------------------------
def _navigation(source: Source, episodes: int | None, world: str | None,
                duration: float | None, video: bool) -> Played:
    from senmp.tasks.navigation.controller import NavigationController
    from senmp.tasks.navigation.robot import CONTROL_PERIOD
    from senmp.tasks.navigation.simulator import Simulator
    from senmp.tasks.navigation.spec import sim_to_real
    from senmp.tasks.navigation.task import robot_of
    from senmp.tasks.navigation.turns import turn_fitness
    from senmp.tasks.navigation.world import load_world

    system: Any = source.config.system
    if system.connect and world is None:
        raise SenmpError(f"{source.policy.source}: the run drove a robot server; senmp play "
                         "drives the simulator: give --world")
    the_world = load_world(world if world is not None else system.world)
    robot = robot_of(source.config, source.spec)
    forward, recurrent = source.policy.weights
    controller = NavigationController(source.spec, None, robot, source=source.policy.source,
                                      weights=(forward, recurrent, source.policy.tau))
    count = 1 if episodes is None else episodes
    model = sim_to_real(system)
    if model:
        if video:
            raise SenmpError(f"{source.policy.source}: --video draws the ideal simulator; this "
                             f"controller's run has the sim-to-real model ({', '.join(model)}), "
                             "which a video does not show yet")
        return _navigation_modelled(source, controller, the_world, count, duration, model)
    steps = (int(system.time) if duration is None
             else max(1, int(round(duration / CONTROL_PERIOD))))
    played = Played("robotserver", _label(source),
                    f"{count} drive{'s' * (count > 1)} of {steps} steps ({steps * CONTROL_PERIOD:g}"
                    f" s) from the start of {the_world.name}, the neurons at rest",
                    ("distance_m", "path_m", "collisions", "fitness", "reached_goal"),
                    "distance_m")
    keep = int(round(VIDEO_SECONDS / CONTROL_PERIOD)) + 1
    for k in range(count):
        sim = Simulator(the_world, robot)
        controller.reset()
        start = sim.pose[:2].copy()
        poses, ranges_seen = [sim.pose.copy()], [sim.distances.copy()]
        path, onsets, goal = 0.0, 0, 0.0
        for _ in range(steps):
            before = sim.pose[:2].copy()
            left, right = controller(sim.distances, sim.bumpers,
                                     sim.ir_distances if robot.infrared else None)
            onsets += int(sim.step(left, right))
            path += float(np.hypot(*(sim.pose[:2] - before)))
            if the_world.in_goal(float(sim.pose[0]), float(sim.pose[1])):
                goal = 1.0
            if video and k == 0 and len(poses) < keep:
                poses.append(sim.pose.copy())
                ranges_seen.append(sim.distances.copy())
        distance = float(np.hypot(*(sim.pose[:2] - start)))
        played.rows.append({"distance_m": distance, "path_m": path, "collisions": float(onsets),
                            "fitness": float(turn_fitness(distance, onsets,
                                                          system.collisionpenalty)),
                            "reached_goal": goal})
        if video and k == 0:
            played.video = {"kind": "navigation", "world": the_world, "robot": robot,
                            "poses": np.array(poses), "ranges": np.array(ranges_seen),
                            "angles": controller.sonar_angles, "dt": CONTROL_PERIOD}
    return played


def _navigation_modelled(source: Source, controller: Any, world: Any, count: int,
                         duration: float | None, model: list[str]) -> Played:
    """The drives of a controller whose run had the sim-to-real model (docs/navigation.md):
    through :func:`~senmp.tasks.navigation.realworld.drive_world` with the model on — sonar
    noise and dropouts drawn from a generator seeded by the episode's number, the sensor
    period, the command latency and the speed limit of the run's configuration."""
    from senmp.tasks.navigation.realworld import drive_world

    system: Any = source.config.system
    seconds = (float(system.time) * float(system.sensorperiod) if duration is None
               else float(duration))
    played = Played("robotserver", _label(source),
                    f"{count} drive{'s' * (count > 1)} of {seconds:g} s from the start of "
                    f"{world.name}, the neurons at rest, with the sim-to-real model "
                    f"({', '.join(model)}; noise seeded by the episode's number)",
                    ("distance_m", "path_m", "collisions", "collisions_before_goal",
                     "reached_goal", "goal_s"), "distance_m")
    for k in range(count):
        result = drive_world(source.config, controller, world, seconds,
                             np.random.default_rng(k + 1), sim_to_real=True)
        played.rows.append({
            "distance_m": result.distance, "path_m": result.path_length,
            "collisions": float(result.collisions),
            "collisions_before_goal": (math.nan if result.collisions_before_goal is None
                                       else float(result.collisions_before_goal)),
            "reached_goal": float(result.reached_goal),
            "goal_s": math.nan if result.goal_time is None else float(result.goal_time)})
    return played


# -- Gymnasium ----------------------------------------------------------------------------------
def _gymnasium(source: Source, episodes: int | None, seed: int | None, video: bool) -> Played:
    from senmp.tasks.gymnasium.spaces import make_env

    policy = source.policy
    own = episodes is None and seed is None
    if own and _has_run_draws(source):
        seeds = [int(x) for x in np.asarray(_own_draws(source)["seeds"]).reshape(-1)]
        where = f"the run's own {len(seeds)} episodes of this network (its env seeds)"
    else:
        count = DEFAULT_EPISODES if episodes is None else episodes
        seed_ = 0 if seed is None else seed
        seeds = [seed_ + k for k in range(count)]
        where = f"{count} episodes, env seeds {seed_}..{seed_ + count - 1}"
    system: Any = source.config.system
    played = Played("gymnasiumsystem", _label(source), where, ("seed", "return", "steps"),
                    "return")
    if own and _has_run_draws(source):
        played.recorded = _recorded_return(policy)
    frames: list[np.ndarray] = []
    for k, env_seed in enumerate(seeds):
        env = make_env(system, render_mode="rgb_array" if video and k == 0 else None)
        try:
            if video and k == 0:
                _check_renders(env, system.env, env_seed)
            observation, _ = env.reset(seed=env_seed)
            policy.reset()
            total, length, done = 0.0, 0, False
            while not done:
                if video and k == 0 and len(frames) < GYM_VIDEO_FRAMES:
                    frames.append(np.asarray(env.render(), dtype=np.uint8))
                observation, reward, terminated, truncated, _ = env.step(policy(observation))
                total += float(reward)
                length += 1
                done = bool(terminated or truncated)
            if video and k == 0 and len(frames) < GYM_VIDEO_FRAMES:
                frames.append(np.asarray(env.render(), dtype=np.uint8))
            fps = float(env.metadata.get("render_fps") or 30)
        finally:
            env.close()
        played.rows.append({"seed": float(env_seed), "return": total, "steps": float(length)})
        if video and k == 0:
            played.video = {"kind": "frames", "frames": frames, "fps": fps}
    return played


def _check_renders(env: Any, name: str, seed: int) -> None:
    """One line when the env cannot draw ``rgb_array`` frames (a package of its own missing,
    or no such mode)."""
    import os

    import gymnasium

    # pygame's renderers open no window for rgb_array, but SDL's audio would complain on a
    # machine without a sound server
    os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
    try:
        env.reset(seed=seed)
        frame = env.render()
    except gymnasium.error.DependencyNotInstalled as exc:
        from senmp.tasks.gymnasium.spaces import _first_line, _gymnasium_extra

        extra = _gymnasium_extra(name)
        missing = f"pip install 'gymnasium[{extra}]'" if extra else _first_line(exc)
        raise SenmpError(f"{name} cannot draw a video: a package it renders with is not "
                         f"installed: {missing}") from None
    if not (isinstance(frame, np.ndarray) and frame.ndim == 3):
        raise SenmpError(f"{name} renders no rgb_array frames: no video")


def _recorded_return(policy: Policy) -> float | None:
    """The mean return the run recorded for this network (``mean_return``), if the run is
    still there."""
    from senmp.run.records import load_run

    prov = policy.provenance
    try:
        record = load_run(prov["run"])
        log = record.log("mean_return")
    except (SenmpError, KeyError, OSError):
        return None
    if log is None:
        return None
    return float(np.asarray(log[int(prov["generation"]) - 1])[int(prov["network"])])


# -- XOR -----------------------------------------------------------------------------------------
def _xor(source: Source) -> Played:
    from senmp.tasks.xor import PATTERNS

    policy = source.policy
    played = Played("xorsystem", _label(source), "the four patterns, each from rest",
                    ("a", "b", "target", "output", "squared_error"), "squared_error")
    for a, b in PATTERNS:
        policy.reset(force=True)
        out = np.asarray(policy(np.array([a, b])), dtype=np.float64).reshape(-1)
        target = float(a != b)
        played.rows.append({"a": float(a), "b": float(b), "target": target,
                            "output": float(out[0]),
                            "squared_error": (float(out[0]) - target) ** 2})
    return played

