"""The figures of a system by its tag: the built-in systems' are registered by the viz layer
(``SYSTEM_FIGURES``), so their task packages name no viz function; a plugin's spec figures come
first, then any registered for its tag; a wrong registration is one line naming it."""

from __future__ import annotations

from dataclasses import dataclass
from types import SimpleNamespace

import pytest

from senmp.config.schema import attribute, attrs_of
from senmp.registry import PluginError
from senmp.tasks import SYSTEMS, SystemSpec, Task, TaskFigure
from senmp.viz import runs as vr


def stub(tag: str) -> SimpleNamespace:
    """What ``task_figures`` and ``figure_kinds`` read of a run: its system's tag."""
    return SimpleNamespace(config=SimpleNamespace(system=SimpleNamespace(tag=tag)))


@pytest.mark.parametrize(("tag", "stems", "fitness"), [
    ("doublepolesystem", ["double_pole_trajectory"], None),
    ("robotserver", ["navigation_trace"], "navigation_fitness_figure"),
    ("xorsystem", [], None),
])
def test_the_built_in_systems_figures_are_the_viz_layers(tag, stems, fitness):
    spec = SYSTEMS.get(tag)
    assert spec.figures == () and spec.fitness_figure is None  # the task package names none
    assert [f.stem for f in vr.task_figures(stub(tag))] == stems
    assert [k.stem for k in vr.figure_kinds([stub(tag)])] == [k.stem for k in vr.FIGURES] + stems
    ref = vr._fitness_figure(spec)
    assert (ref.__name__ if ref is not None else None) == fitness


@dataclass(frozen=True)
class DrawnConfig:
    stopifoptimal: bool = attribute("bool", False)
    enabletau = True
    enablefeedback = True
    tag = "drawnsystem"


class DrawnTask(Task):
    pass


def _never(record):  # a figure function that the test does not call
    raise AssertionError("not drawn here")


def test_a_systems_registered_figures_follow_those_of_its_spec():
    spec = SystemSpec("drawnsystem", DrawnConfig, attrs_of(DrawnConfig), DrawnTask,
                      lambda system, network: (1, (1,)),
                      figures=(TaskFigure("own", "its spec's", _never),))
    SYSTEMS.register("drawnsystem", spec)
    vr.SYSTEM_FIGURES.register("drawnsystem", vr.SystemFigures(
        (TaskFigure("extra", "registered for its tag", _never),)))
    try:
        assert [f.stem for f in vr.task_figures(stub("drawnsystem"))] == ["own", "extra"]
        kinds = vr.figure_kinds([stub("drawnsystem")])
        assert [k.stem for k in kinds][-2:] == ["own", "extra"]
        assert all(k.per_run for k in kinds[-2:])
    finally:
        SYSTEMS.unregister("drawnsystem")
        vr.SYSTEM_FIGURES.unregister("drawnsystem")


def test_a_wrong_figures_registration_is_one_line_naming_it():
    SYSTEMS.register("drawnsystem", SystemSpec(
        "drawnsystem", DrawnConfig, attrs_of(DrawnConfig), DrawnTask,
        lambda system, network: (1, (1,))))
    vr.SYSTEM_FIGURES.register("drawnsystem", (TaskFigure("extra", "a bare tuple", _never),))
    try:
        with pytest.raises(PluginError) as err:
            vr.task_figures(stub("drawnsystem"))
        assert str(err.value) == ("figures of system 'drawnsystem' gives tuple, not "
                                  "senmp.viz.runs.SystemFigures")
    finally:
        SYSTEMS.unregister("drawnsystem")
        vr.SYSTEM_FIGURES.unregister("drawnsystem")
