"""A world change within one run (``nextworld``, ``changeafter``): Fig. 44's protocol."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from senmp.config import loads_config
from senmp.errors import ConfigError
from senmp.run import Hook, Run, load_run
from senmp.tasks.navigation import load_world

THESIS = Path(__file__).parents[2] / "examples" / "thesis" / "navigation.xml"
CHANGE = "world='corridor-turns' nextworld='corridor-obstacles' changeafter='2' "


def config(extra: str = CHANGE):
    text = THESIS.read_text().replace("configs='48'", "configs='4'")
    text = text.replace("time='200'", "time='30'").replace("<robotserver ", f"<robotserver {extra}")
    return loads_config(text, "change-test.xml").with_epochs(4)


def crash_at(generation: int):
    class Crash(Hook):
        def after_generation(self, run, result):
            if result.generation == generation:
                raise KeyboardInterrupt
    return Crash()


def test_the_robot_starts_the_new_world_at_its_start(tmp_path):
    Run(config(), seed=3, out=tmp_path / "a").run()
    rec = load_run(tmp_path / "a")
    assert list(rec.generations["world"]) == [0, 0, 1, 1]
    start = load_world("corridor-obstacles").start
    assert rec.generations["start_x"][2] == pytest.approx(start[0])
    assert rec.generations["start_y"][2] == pytest.approx(start[1])
    assert rec.generations["start_x"][1] != pytest.approx(start[0])  # still driving the old one


@pytest.mark.parametrize("crash", [1, 3])
def test_resume_across_the_change_is_exact(tmp_path, crash):
    cfg = config()
    Run(cfg, seed=9, out=tmp_path / "a").run()
    with pytest.raises(KeyboardInterrupt):
        Run(cfg, seed=9, out=tmp_path / "b", hooks=[crash_at(crash)]).run()
    Run.resume(tmp_path / "b").run()
    a, b = load_run(tmp_path / "a"), load_run(tmp_path / "b")
    assert np.array_equal(a.fitness, b.fitness)
    for key in ("start_x", "start_y", "world"):
        assert np.array_equal(a.generations[key], b.generations[key])
    assert np.array_equal(a.log("start_robot"), b.log("start_robot"))


def test_without_a_change_no_world_column(tmp_path):
    Run(config(""), seed=3, out=tmp_path / "a").run()
    assert "world" not in load_run(tmp_path / "a").generations


@pytest.mark.parametrize("extra", ["nextworld='corridor-obstacles' ", "changeafter='5' ",
                                   "nextworld='corridor-obstacles' changeafter='5' "
                                   "connect='true' "])
def test_half_a_change_is_a_config_error(extra):
    with pytest.raises(ConfigError):
        config(extra)


def test_the_fitness_figure_marks_the_change(tmp_path):
    from senmp.viz._mpl import new_figure
    from senmp.viz.navigation import mark_world_changes

    Run(config(), seed=3, out=tmp_path / "a").run()
    fig = new_figure(4, 3)
    ax = fig.add_subplot()
    mark_world_changes(ax, [load_run(tmp_path / "a")])
    lines = [line for line in ax.get_lines() if "world change" in str(line.get_label())]
    assert len(lines) == 1 and list(lines[0].get_xdata()) == [3, 3]


def test_a_replay_after_the_change_is_exact_in_the_new_world(tmp_path):
    from senmp.viz.navigation import replay_generation

    Run(config(), seed=3, out=tmp_path / "a").run()
    rec = load_run(tmp_path / "a")
    for g in (2, 3, 4):
        _, turns, task = replay_generation(rec, g)
        assert task.world.name == ("corridor-turns" if g == 2 else "corridor-obstacles")
        assert np.array_equal(turns.fitness, rec.fitness[g - 1])


def test_the_flags_make_the_same_run_as_the_attributes(tmp_path, capsys):
    from senmp.cli import main

    exp = tmp_path / "nav.xml"
    text = THESIS.read_text().replace("configs='48'", "configs='4'")
    exp.write_text(text.replace("time='200'", "time='30' world='corridor-turns'"))
    flags = ["--next-world", "corridor-obstacles", "--change-after", "2"]
    assert main(["run", str(exp), "--epochs", "4", "--seed", "3", *flags, "--out",
                 str(tmp_path / "f"), "--quiet"]) == 0
    Run(config(), seed=3, out=tmp_path / "a").run()
    f, a = load_run(tmp_path / "f"), load_run(tmp_path / "a")
    assert np.array_equal(f.fitness, a.fitness)
    assert list(f.generations["world"]) == [0, 0, 1, 1]
    for bad in (flags[:2], flags[2:], ["--next-world", "nowhere", "--change-after", "2"],
                [*flags, "--connect"]):
        code = main(["run", str(exp), *bad, "--out", str(tmp_path / "x"), "--quiet"])
        err = capsys.readouterr().err
        assert code == 2 and err.count("\n") == 1 and err.startswith("senmp:")
    assert not (tmp_path / "x").exists()
