"""A conformance check for tasks (systems), like Gymnasium's ``check_env``.

:func:`check_task` builds a task from a configuration (or a factory) and raises
:class:`TaskCheck` (one line saying what broke the :class:`~senmp.tasks.base.Task` protocol)
unless: ``evaluate`` gives one fitness (finite, >= 0), one ``solved`` boolean and one row of
every extra per network (a task that is not ``parallel_safe``, never split into chunks, may
also return arrays of the whole generation, as the navigation's start state);
``draw(count, rng)`` gives one entry per network and draws from ``rng`` alone (not NumPy's
global generator, not changing the task's state); two tasks given the same draws evaluate
bit for bit alike; a ``parallel_safe`` task gives each network the same fitness in any subset
or order of the ensemble (what the evaluation processes rely on); a network with NaN genes
neither crashes the task nor counts as anything but a failure; and
``state_dict``/``load_state_dict`` carry the task's state exactly. A task that steps foreign
networks (``evaluate_networks``) evaluates SENMP's own batch (``networks(population)``)
exactly as ``evaluate``, and a peer's dense networks of its ``n_inputs``/``n_outputs``
deterministically, failing a NaN one, without touching its state, refusing networks of the
wrong size; any other task refuses ``evaluate_networks`` with ``NetworksUnsupported``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from senmp.config.types import Config
from senmp.errors import SenmpError
from senmp.model import genome
from senmp.model.dense import DenseBatch
from senmp.model.network import NetworkSpec
from senmp.tasks.base import (
    Evaluation,
    NetworksUnsupported,
    Task,
    _checked_state,
    checked_evaluation,
    make_task,
    steps_networks,
)


class TaskCheck(SenmpError):
    """A task that does not keep the :class:`~senmp.tasks.base.Task` protocol."""


def _require(ok: bool, name: str, what: str) -> None:
    if not ok:
        raise TaskCheck(f"task {name}: {what}")


def _call(name: str, what: str, method: Callable[..., Any], *args: Any) -> Any:
    """``method(*args)``; whatever it raises is one :class:`TaskCheck` naming the call."""
    try:
        return method(*args)
    except KeyboardInterrupt:
        raise
    except BaseException as exc:  # the task's own failure is what the check reports
        text = str(exc).splitlines()[0] if str(exc) else ""
        raise TaskCheck(f"task {name}: {what} raised {type(exc).__name__}"
                        + (f": {text}" if text else "")) from None


def _evaluate(task: Task, name: str, population: Any, draws: Any, what: str,
              method: str = "evaluate") -> Evaluation:
    ev = _call(name, f"{method}() of {what}", getattr(task, method), population, draws)
    shown = ev
    if not task.parallel_safe and isinstance(ev, Evaluation) and isinstance(ev.extras, dict):
        # never split into chunks: its other extras may be the generation's (a start state)
        shown = Evaluation(ev.fitness, ev.solved, {k: v for k, v in ev.extras.items()
                                                    if k == "nonfinite"})
    try:
        checked_evaluation(name, shown, population, draws)
    except SenmpError as exc:
        raise TaskCheck(f"task {exc}") from None
    fitness = np.asarray(ev.fitness)
    _require(bool(np.all(~np.isfinite(fitness) | (fitness >= 0))), name,
             f"evaluate() of {what} gave a negative fitness")
    return ev


def _equal(a: Any, b: Any) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    if a.shape != b.shape or a.dtype != b.dtype:
        return False
    if a.dtype.kind == "f":
        return bool(np.array_equal(a, b, equal_nan=True))
    if a.dtype.names:  # structured draws
        return all(_equal(a[f], b[f]) for f in a.dtype.names)
    return bool(np.array_equal(a, b))


def _same_evaluation(a: Evaluation, b: Evaluation) -> str | None:
    """The first field in which two evaluations differ, or ``None``."""
    if not _equal(a.fitness, b.fitness):
        return "fitness"
    if not _equal(a.solved, b.solved):
        return "solved"
    if a.extras.keys() != b.extras.keys():
        return "the extras' keys"
    for key in a.extras:
        if not _equal(a.extras[key], b.extras[key]):
            return f"extras[{key!r}]"
    return None


def _same_state(a: dict[str, Any], b: dict[str, Any]) -> bool:
    if a.keys() != b.keys():
        return False
    for key, value in a.items():
        other = b[key]
        if isinstance(value, np.ndarray) or isinstance(other, np.ndarray):
            if not _equal(value, other):
                return False
        elif value != other:
            return False
    return True


def _global_state() -> tuple[Any, ...]:
    """NumPy's global generator's position (a draw from it changes it)."""
    _, key, pos, *_ = np.random.get_state()  # noqa: NPY002 - the generator checked
    return (bytes(np.asarray(key).tobytes()), pos)


def _take(draws: Any, index: np.ndarray) -> Any:
    return None if draws is None else np.asarray(draws)[index]


def check_task(config: Config, factory: Callable[[], Task] | None = None, *,
               networks: int = 4, seed: int = 7) -> None:
    """Check that the task of ``config`` (``factory()`` if given, else the task its system
    makes) keeps the protocol on an ensemble of ``networks`` networks drawn from ``seed``;
    raise :class:`TaskCheck` naming what does not."""
    make = factory if factory is not None else (lambda: make_task(config))
    spec = NetworkSpec.from_config(config.network)
    first = make()
    name = f"{type(first).__name__} (<{config.system.tag}>)"
    _require(isinstance(first, Task), name, f"the factory made {type(first).__name__}, not a "
             "senmp Task")
    _call(name, "prepare()", first.prepare)
    population = genome.initial_population(networks, spec.n, np.random.default_rng(seed))
    population[..., genome.TAU] = np.abs(population[..., genome.TAU])

    # draw(count, rng): one entry per network, from rng alone
    state0 = _call(name, "state_dict()", first.state_dict)
    global_before = _global_state()
    rng_a, rng_b = np.random.default_rng(seed), np.random.default_rng(seed)
    draws = _call(name, "draw()", first.draw, networks, rng_a)
    _require(global_before == _global_state(), name,
             "draw() used NumPy's global generator (all randomness comes from its rng)")
    _require(draws is None or len(draws) == networks, name,
             f"draw({networks}, rng) gave {len(draws) if draws is not None else 0} entries, "
             f"expected {networks} (one per network) or None")
    again = _call(name, "draw()", first.draw, networks, rng_b)
    _require((draws is None and again is None) or (draws is not None and _equal(draws, again)),
             name, "draw() from two generators of one seed gave different draws")
    _require(rng_a.bit_generator.state == rng_b.bit_generator.state, name,
             "draw() consumed its rng differently from one call to the next")
    _require(_same_state(state0, _call(name, "state_dict()", first.state_dict)), name,
             "draw() changed the task's state")

    # sizes and determinism: two tasks, the same draws, the same evaluation bit for bit
    ev = _evaluate(first, name, population, draws, "the ensemble")
    _require(np.asarray(ev.fitness).dtype.kind == "f" and np.asarray(ev.solved).dtype == bool,
             name, "evaluate() gave fitness that is not float or 'solved' that is not bool")
    second = make()
    ev2 = _evaluate(second, name, population.copy(), _take(draws, np.arange(networks)),
                    "the same ensemble and draws")
    differ = _same_evaluation(ev, ev2)
    _require(differ is None, name, f"two tasks evaluated the same ensemble and draws to "
             f"different {differ} (evaluation is not determined by the draws)")

    # parallel_safe: a network's fitness does not depend on the other networks or its place
    if first.parallel_safe and networks > 1:
        for what, index in (("in reverse order", np.arange(networks)[::-1]),
                            ("as a subset", np.arange(1, networks))):
            part = _evaluate(make(), name, population[index].copy(), _take(draws, index),
                             f"the ensemble {what}")
            _require(_equal(np.asarray(part.fitness), np.asarray(ev.fitness)[index]), name,
                     f"evaluated {what}, the networks got other fitness (parallel_safe "
                     "requires each network's result to depend only on it and its draws)")

    # non-finite genes: no crash, the network counts as failed
    broken = population.copy()
    broken[1 % networks, 0, genome.X] = np.nan
    bad = _evaluate(make(), name, broken, _take(draws, np.arange(networks)),
                    "an ensemble with NaN genes").sanitised()
    i = 1 % networks
    _require(bool(bad.extras["nonfinite"][i]) and bad.fitness[i] == 0 and not bad.solved[i],
             name, f"network {i}, whose genes hold a NaN, was not flagged in "
             "extras['nonfinite'] and got a finite fitness (it must count as a failure)")
    _require(bool(np.all(np.isfinite(bad.fitness) & (bad.fitness >= 0))), name,
             "an ensemble with NaN genes gave a fitness that is not finite and >= 0")

    # state_dict/load_state_dict: a task restored from another's state continues it exactly,
    # after the calls of a generation that may change it (the run's order)
    _call(name, "solution_index()", first.solution_index, ev)
    _call(name, "milestones()", first.milestones, ev)
    _call(name, "metrics()", first.metrics, ev)
    state = _call(name, "state_dict()", first.state_dict)
    try:
        _checked_state(name, state)
    except SenmpError as exc:
        raise TaskCheck(f"task {exc}") from None
    restored = make()
    _call(name, "load_state_dict()", restored.load_state_dict,
          {k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in state.items()})
    _require(_same_state(state, _call(name, "state_dict()", restored.state_dict)), name,
             "load_state_dict(state_dict()) did not restore the state")
    next_draws = _call(name, "draw()", first.draw, networks, np.random.default_rng(seed + 1))
    restored_draws = _call(name, "draw()", restored.draw, networks,
                           np.random.default_rng(seed + 1))
    _require((next_draws is None and restored_draws is None)
             or (next_draws is not None and _equal(next_draws, restored_draws)), name,
             "a task restored from the state drew differently")
    went_on = _evaluate(first, name, population, next_draws, "the next generation")
    resumed = _evaluate(restored, name, population.copy(), restored_draws,
                        "the next generation after load_state_dict()")
    differ = _same_evaluation(went_on, resumed)
    _require(differ is None, name, f"a task restored from state_dict() evaluated to "
             f"different {differ} than the task it was taken from")
    _check_networks(make, name, population, draws, seed)


def dense_networks(count: int, n_inputs: int, n_outputs: int, seed: int, hidden: int = 2
                   ) -> DenseBatch:
    """``count`` random fully recurrent tanh networks of ``n_inputs`` inputs and ``n_outputs``
    outputs (a peer's direct encoding), network 1 with a NaN weight into output unit 0."""
    units = n_outputs + hidden
    rng = np.random.default_rng(seed)
    w = rng.normal(0.0, 1.0, (count, units, n_inputs + units))
    bias_gain = np.stack([rng.normal(0.0, 1.0, (count, units)), np.ones((count, units))], 1)
    w[1 % count, 0, 0] = np.nan
    return DenseBatch(w, bias_gain, np.ones((count, units)), "tanh", n_outputs)


def _check_networks(make: Callable[[], Task], name: str, population: np.ndarray, draws: Any,
                    seed: int) -> None:
    """``evaluate_networks``: SENMP's batch as ``evaluate``, a peer's dense networks."""
    task = make()
    if not steps_networks(task):
        try:
            task.evaluate_networks(dense_networks(len(population), 1, 1, seed), draws)
        except NetworksUnsupported:
            return
        except BaseException as exc:
            raise TaskCheck(f"task {name}: evaluate_networks() of a task that evaluates "
                            f"genomes only raised {type(exc).__name__}, not "
                            "NetworksUnsupported") from None
        raise TaskCheck(f"task {name}: evaluate_networks() of a task that evaluates genomes "
                        "only did not refuse")
    n_in, n_out = getattr(task, "n_inputs", None), getattr(task, "n_outputs", None)
    _require(all(isinstance(k, int) and k >= 1 for k in (n_in, n_out)), name,
             f"a task with evaluate_networks() has n_inputs {n_in!r} and n_outputs "
             f"{n_out!r}, not positive integers")
    assert isinstance(n_in, int) and isinstance(n_out, int)
    own = _evaluate(task, name, _call(name, "networks()", task.networks, population.copy()),
                    draws, "networks(population)", "evaluate_networks")
    plain = _evaluate(make(), name, population.copy(), draws, "the same ensemble")
    differ = _same_evaluation(own, plain)
    _require(differ is None, name, f"evaluate_networks(networks(population)) and "
             f"evaluate(population) gave different {differ}")

    foreign = dense_networks(len(population), n_in, n_out, seed)
    task = make()
    before = _call(name, "state_dict()", task.state_dict)
    ev = _evaluate(task, name, foreign, draws, "a peer's dense networks",
                   "evaluate_networks").sanitised()
    _require(_same_state(before, _call(name, "state_dict()", task.state_dict)), name,
             "evaluate_networks() of networks that reset changed the task's state")
    again = _evaluate(make(), name, foreign, draws, "the same dense networks",
                      "evaluate_networks").sanitised()
    differ = _same_evaluation(ev, again)
    _require(differ is None, name, f"two tasks evaluated the same dense networks and draws to "
             f"different {differ}")
    i = 1 % len(population)
    _require(bool(ev.extras["nonfinite"][i]) and ev.fitness[i] == 0 and not ev.solved[i], name,
             f"dense network {i}, whose weights hold a NaN, was not flagged in "
             "extras['nonfinite'] and got a finite fitness (it must count as a failure)")
    wrong = dense_networks(len(population), n_in + 1, n_out, seed)
    try:
        make().evaluate_networks(wrong, draws)
    except NetworksUnsupported:
        pass
    except BaseException as exc:
        raise TaskCheck(f"task {name}: evaluate_networks() of networks with {n_in + 1} inputs "
                        f"raised {type(exc).__name__}, not NetworksUnsupported") from None
    else:
        raise TaskCheck(f"task {name}: evaluate_networks() took networks with {n_in + 1} "
                        f"inputs, but it feeds {n_in}")


__all__ = ["TaskCheck", "check_task"]
