"""``senmp.check_task`` over every built-in system, and three broken tasks it catches."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import senmp
from senmp.config import load_config, loads_config
from senmp.model.network import NetworkSpec
from senmp.tasks import make_task
from senmp.tasks.base import Evaluation, NetworksUnsupported
from senmp.tasks.check import TaskCheck, check_task, dense_networks
from senmp.tasks.double_pole.task import DoublePoleTask
from senmp.tasks.function import FunctionTask
from senmp.tasks.xor import XorTask

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
THESIS = EXAMPLES / "thesis"

FUNCTION = """<controller epochs='3'>
  <functionsystem inputs='1' outputs='1' target='50'/>
  <senmp configs='4' seed='1'>
    <neuralnetwork>
      <layer id='in' size='1' type='input' function='linear' time='0'/>
      <layer id='out' size='1' type='output' function='tanh' time='2'/>
      <connection from='in' to='out' function='forward' time='1'/>
      <interval id='forward' begin='0' end='2'/>
      <interval id='recurrent' begin='3' end='3'/>
    </neuralnetwork>
  </senmp>
</controller>"""


def negate(networks):
    error = np.zeros(len(networks))
    for x in np.linspace(-1, 1, 5):
        networks.reset()
        error += (networks.step(np.array([x]))[:, 0] + x) ** 2
    return 1 / (error + 0.01)


CONFIGS = {
    "xor": lambda: load_config(THESIS / "xor.xml"),
    "dpv": lambda: load_config(THESIS / "dpv.xml"),
    "dpnv": lambda: load_config(THESIS / "dpnv.xml"),
    # the neuron state carried from network to network: SENMP's batch carries it, a peer's not
    "dpv-carried": lambda: load_config(THESIS / "dpv.xml").with_senmp(
        resetactionpotential=False),
    "navigation": lambda: load_config(THESIS / "navigation.xml").with_system(time=10),
    "cartpole": lambda: load_config(EXAMPLES / "gymnasium" / "cartpole.xml").with_system(
        episodes=1, maxsteps=20, testepisodes=2),
}


def test_check_task_is_public():
    assert senmp.check_task is check_task


@pytest.mark.parametrize("name", sorted(CONFIGS))
def test_every_builtin_system_keeps_the_task_protocol(name):
    if name == "cartpole":
        pytest.importorskip("gymnasium")
    check_task(CONFIGS[name]())


def test_the_function_task_keeps_the_task_protocol():
    config = loads_config(FUNCTION)
    check_task(config, lambda: FunctionTask(negate, config))


XOR = THESIS / "xor.xml"


class WrongSize(XorTask):
    def evaluate(self, population, draws):
        ev = super().evaluate(population, draws)
        return Evaluation(np.append(ev.fitness, 1.0), ev.solved, ev.extras)


class GlobalDraws(XorTask):
    def draw(self, count, rng):
        return np.random.random(count)  # noqa: NPY002 - not from rng: the broken task


class PlaceDependent(XorTask):
    def evaluate(self, population, draws):
        ev = super().evaluate(population, draws)
        return Evaluation(ev.fitness + np.arange(len(ev.fitness)), ev.solved, ev.extras)


class NanSucceeds(XorTask):
    def evaluate(self, population, draws):
        ev = super().evaluate(population, draws)
        fitness = np.where(np.isnan(population).any(axis=(1, 2)), 5.0, ev.fitness)
        extras = {k: v for k, v in ev.extras.items() if k != "nonfinite"}
        return Evaluation(np.nan_to_num(fitness), ev.solved, extras)


@pytest.mark.parametrize(("cls", "message"), [
    (WrongSize, "fitness of shape (5,) for 4 networks"),
    (GlobalDraws, "draw() used NumPy's global generator"),
    (PlaceDependent, "evaluated in reverse order, the networks got other fitness"),
    (NanSucceeds, "network 1, whose genes hold a NaN, was not flagged"),
])
def test_check_task_names_what_a_broken_task_breaks(cls, message):
    config = load_config(XOR)
    with pytest.raises(TaskCheck) as info:
        check_task(config, lambda: cls(config, NetworkSpec.from_config(config.network)))
    assert message in str(info.value)
    assert str(info.value).startswith(f"task {cls.__name__} (<xorsystem>)")
    assert "\n" not in str(info.value)


DPV = THESIS / "dpv.xml"


class OwnNetworksApart(DoublePoleTask):
    """``evaluate`` scores SENMP's networks otherwise than ``evaluate_networks`` does."""

    def evaluate(self, population, draws):
        ev = super().evaluate(population, draws)
        return Evaluation(ev.fitness + 1.0, ev.solved, ev.extras)


class ForeignNanSucceeds(DoublePoleTask):
    def evaluate_networks(self, batch, draws):
        ev = super().evaluate_networks(batch, draws)
        if isinstance(batch, type(dense_networks(1, 1, 1, 0))):
            ev.extras["nonfinite"] = np.zeros(len(batch), bool)
            ev.fitness = np.where(np.isnan(ev.fitness), 1.0, ev.fitness) + 1.0
        return ev


class ForeignCarriesState(DoublePoleTask):
    """Leaves a peer's networks' mark on the task's own neuron state."""

    def evaluate_networks(self, batch, draws):
        ev = super().evaluate_networks(batch, draws)
        if batch.carried is None:
            self._v[:] += 1.0
        return ev


class AnyInputs(DoublePoleTask):
    def setup_of(self, batch):
        n_inputs, self.n_inputs = self.n_inputs, batch.n_inputs
        try:
            return super().setup_of(batch)
        finally:
            self.n_inputs = n_inputs


@pytest.mark.parametrize(("cls", "message"), [
    (OwnNetworksApart, "evaluate_networks(networks(population)) and evaluate(population) gave "
                       "different fitness"),
    (ForeignNanSucceeds, "dense network 1, whose weights hold a NaN, was not flagged"),
    (ForeignCarriesState, "evaluate_networks() of networks that reset changed the task's state"),
    (AnyInputs, "evaluate_networks() took networks with 7 inputs, but it feeds 6"),
])
def test_check_task_names_what_a_broken_evaluate_networks_breaks(cls, message):
    config = load_config(DPV).with_senmp(resetactionpotential=False)
    with pytest.raises(TaskCheck) as info:
        check_task(config, lambda: cls(config, NetworkSpec.from_config(config.network)))
    assert message in str(info.value)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("name", ["xor", "navigation"])
def test_a_task_of_genomes_only_refuses_foreign_networks_in_one_line(name):
    task = make_task(CONFIGS[name]())
    with pytest.raises(NetworksUnsupported) as info:
        task.evaluate_networks(dense_networks(2, 2, 1, 0), None)
    text = str(info.value)
    assert "evaluates SENMP genomes only" in text and type(task).__name__ in text
    assert "\n" not in text
