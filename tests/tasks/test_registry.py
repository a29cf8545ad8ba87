"""A system is one registered SystemSpec: the loader, the size check, make_task, the mutation
switches and the figures all go through it; an unknown or broken one is one clear error."""

from __future__ import annotations

import importlib.metadata
from dataclasses import dataclass
from importlib.metadata import EntryPoint

import numpy as np
import pytest

from senmp.config import loads_config
from senmp.config.schema import Attr
from senmp.config.systems import (
    ENTRY_POINT_GROUP,
    SYSTEMS,
    SystemSpec,
    register_system,
    system_spec,
    system_tags,
)
from senmp.errors import ConfigError, SenmpError
from senmp.model.network import NetworkSpec
from senmp.registry import resolve
from senmp.search.senmp import mutation_params
from senmp.tasks.base import Evaluation, Task, make_task

NETWORK = """
  <senmp configs='4'>
    <neuralnetwork>
      <layer id='0' size='{inputs}' type='input' function='linear' time='0'/>
      <layer id='1' size='1' type='output' function='linear' time='2'/>
      <connection from='0' to='1' function='forward' time='1'/>
      <interval id='forward' begin='0' end='2'/>
      <interval id='recurrent' begin='3' end='3'/>
    </neuralnetwork>
  </senmp>
</controller>"""


def xml(system: str, inputs: int = 2) -> str:
    return f"<controller epochs='3'>\n  {system}" + NETWORK.format(inputs=inputs)


@dataclass(frozen=True)
class EchoConfig:
    width: int
    stopifoptimal: bool
    enabletau: bool
    tag = "echosystem"
    enablefeedback = False  # a class attribute declares it as well as a field


@dataclass(frozen=True)
class NoFeedback:
    width: int
    stopifoptimal: bool
    enabletau: bool
    tag = "echosystem"


class EchoTask(Task):
    def evaluate(self, population: np.ndarray, draws: np.ndarray | None = None) -> Evaluation:
        size = len(population)
        return Evaluation(np.ones(size), np.zeros(size, dtype=bool))


ECHO = SystemSpec(
    "echosystem", EchoConfig,
    (Attr("width", "int", low=1), Attr("stopifoptimal", "bool", True),
     Attr("enabletau", "bool", False)),
    EchoTask, lambda system, network: (system.width, (1,)), name="echo")


@pytest.fixture
def registered():
    """``register(spec)``: ``register_system`` for this test only (forgotten after it)."""
    tags: list[str] = []

    def register(spec: SystemSpec) -> SystemSpec:
        tags.append(spec.tag)
        return register_system(spec)

    yield register
    for tag in tags:
        SYSTEMS.unregister(tag)


@pytest.fixture
def echo(registered):
    return registered(ECHO)


@pytest.fixture
def declare(monkeypatch):
    """``declare(*entry_points)``: entry points of the group ``senmp.tasks`` as an installed
    package declares them (beside those installed), for this test only."""
    real = importlib.metadata.entry_points
    names: list[str] = []

    def declare(*eps: EntryPoint) -> None:
        names.extend(ep.name for ep in eps)

        def entry_points(**params):
            found = real(**params)
            if params.get("group") != ENTRY_POINT_GROUP:
                return found
            return importlib.metadata.EntryPoints(
                (*(ep for ep in found if ep.name not in names), *eps))

        monkeypatch.setattr(importlib.metadata, "entry_points", entry_points)

    yield declare
    for name in names:
        SYSTEMS.unregister(name)  # forget what was loaded or failed


def test_an_unknown_system_element_is_a_file_line_error_listing_the_known_ones():
    with pytest.raises(ConfigError) as err:
        loads_config(xml("<nosuchsystem/>"), "f.xml")
    msg = str(err.value)
    assert msg.startswith("f.xml:2: <nosuchsystem>: unknown element inside <controller>")
    for tag in ("<xorsystem>", "<doublepolesystem>", "<robotserver>", "<gymnasiumsystem>",
                "<functionsystem>", "<senmp>"):
        assert tag in msg


def test_a_registered_system_is_read_checked_and_made(echo):
    config = loads_config(xml("<echosystem width='2'/>"), "e.xml")
    assert config.system == EchoConfig(width=2, stopifoptimal=True, enabletau=False)
    assert "echosystem" in system_tags()
    task = make_task(config)
    assert isinstance(task, EchoTask)
    params = mutation_params(config)  # declared, not guessed: a field and a class attribute
    assert (params.enable_tau, params.enable_feedback) == (False, False)


def test_the_size_check_applies_to_a_registered_system(echo):
    """Before the registry, an unknown system's sizes were never checked (``else: return``)."""
    with pytest.raises(ConfigError) as err:
        loads_config(xml("<echosystem width='3'/>", inputs=2), "e.xml")
    assert str(err.value) == ("e.xml:5: attribute 'size' of <layer>: <echosystem> feeds 3 "
                              "sensory inputs, the input layer has 2 (allowed: 3)")


def test_a_broken_io_of_a_third_party_system_is_a_config_error(registered):
    registered(SystemSpec("echosystem", EchoConfig, ECHO.attrs, EchoTask,
                          lambda system, network: 1 / 0))
    with pytest.raises(ConfigError, match=r"e.xml:2: <echosystem>: the input/output sizes of "
                       r"<echosystem> cannot be computed \(ZeroDivisionError"):
        loads_config(xml("<echosystem width='2'/>"), "e.xml")


@pytest.mark.parametrize("change, problem", [
    ({"config": type("Plain", (), {"tag": "echosystem"})}, "config must be a dataclass"),
    ({"tag": "other"}, "must declare tag = 'other'"),
    ({"config": NoFeedback}, "NoFeedback declares no 'enablefeedback'"),
    ({"attrs": ECHO.attrs[1:]}, "config fields without an attribute: width"),
    ({"attrs": (*ECHO.attrs, Attr("depth", "int", 1))}, "attributes without a config field: "
                                                       "depth"),
])
def test_a_spec_that_cannot_work_is_refused_when_it_is_made(change, problem):
    fields = {"tag": ECHO.tag, "config": ECHO.config, "attrs": ECHO.attrs, "task": ECHO.task,
              "io": ECHO.io, **change}
    with pytest.raises(SenmpError, match=problem):
        SystemSpec(**fields)


def test_a_built_in_system_cannot_be_replaced():
    spec = SYSTEMS.get("xorsystem")
    with pytest.raises(SenmpError, match="built-in"):
        register_system(spec)
    with pytest.raises(SenmpError, match="built-in"):
        SYSTEMS.register("xorsystem", spec)
    assert SYSTEMS.get("xorsystem") is spec


def test_an_entry_point_is_loaded_by_its_tag_once(monkeypatch, declare):
    import sys
    import types

    module = types.ModuleType("senmp_test_echo_plugin")
    calls = []

    def factory() -> SystemSpec:
        calls.append(1)
        return ECHO

    module.make = factory  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, module.__name__, module)
    declare(EntryPoint("echosystem", f"{module.__name__}:make", ENTRY_POINT_GROUP))
    for _ in range(2):
        config = loads_config(xml("<echosystem width='2'/>"), "e.xml")
    assert isinstance(make_task(config), EchoTask)
    assert calls == [1]


@pytest.mark.parametrize("value, problem", [
    ("senmp_no_such_module_xyz:SYSTEM", "failed to load (ModuleNotFoundError"),
    ("senmp.config.systems:ENTRY_POINT_GROUP", "gives str, not a senmp SystemSpec"),
    ("senmp.config.types:Config", "failed to load (TypeError"),
    ("senmp.config.systems:REQUIRED_PROPERTIES", "gives tuple, not a senmp SystemSpec"),
])
def test_a_failing_entry_point_is_one_error_naming_it(declare, value, problem):
    declare(EntryPoint("brokensystem", value, ENTRY_POINT_GROUP))
    with pytest.raises(ConfigError) as err:
        loads_config(xml("<brokensystem/>"), "b.xml")
    msg = str(err.value)
    assert msg.startswith(f"b.xml:2: <brokensystem>: entry point 'brokensystem' = {value!r} of "
                          "group 'senmp.tasks'")
    assert problem in msg
    assert "\n" not in msg


def test_an_entry_point_naming_another_tag_is_refused(monkeypatch, declare):
    import sys
    import types

    module = types.ModuleType("senmp_test_misnamed_plugin")
    module.SYSTEM = ECHO  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, module.__name__, module)
    declare(EntryPoint("paritysystem", f"{module.__name__}:SYSTEM", ENTRY_POINT_GROUP))
    with pytest.raises(ConfigError, match="registers <echosystem>, not <paritysystem>"):
        loads_config(xml("<paritysystem/>"), "p.xml")


def test_the_thesis_systems_keep_their_sizes_and_tasks(thesis_file):
    from senmp.config import load_config

    for stem, task in (("xor", "XorTask"), ("dpv", "DoublePoleTask"),
                       ("navigation", "NavigationTask")):
        config = load_config(thesis_file(stem))
        spec = system_spec(config.system.tag)
        assert resolve(spec.task, stem).__name__ == task
        n_in, outs, _, _ = spec.io(config.system, config.network)
        net = NetworkSpec.from_config(config.network)
        assert n_in == net.n_sensory and net.n_outputs in outs


OWNED = {"xorsystem": ("senmp.tasks.xor", "XorSystemConfig"),
         "doublepolesystem": ("senmp.tasks.double_pole.spec", "DoublePoleSystemConfig"),
         "robotserver": ("senmp.tasks.navigation.spec", "RobotServerConfig"),
         "gymnasiumsystem": ("senmp.tasks.gymnasium.spec", "GymnasiumSystemConfig"),
         "functionsystem": ("senmp.tasks.function", "FunctionSystemConfig")}


@pytest.mark.parametrize("tag", sorted(OWNED))
def test_a_built_in_system_is_owned_by_its_task_package(tag):
    """Its spec and configuration class are declared in the task package, the attribute table
    is read from the dataclass's fields, and the configuration names where users import them
    from resolve to that class, through the registry."""
    import importlib

    import senmp.config
    import senmp.config.types
    from senmp.config.schema import attrs_of

    module, name = OWNED[tag]
    spec = SYSTEMS.get(tag)
    assert spec is importlib.import_module(module).SYSTEM
    assert spec.config.__module__ == module and spec.config.__name__ == name
    assert spec.attrs == attrs_of(spec.config)
    assert getattr(senmp.config, name) is spec.config
    assert getattr(senmp.config.types, name) is spec.config
    with pytest.raises(AttributeError):
        senmp.config.NoSuchSystemConfig  # noqa: B018
