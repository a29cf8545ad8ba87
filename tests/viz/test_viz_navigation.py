"""Robot traces replayed from navigation runs: exact from the recorded take-over state, and
approximate (neurons from rest) for run directories recorded without it."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from senmp.config import load_config
from senmp.run import Run, load_run
from senmp.run.replay import TAKE_OVER_LOGS, replay_is_exact
from senmp.viz.navigation import navigation_of_run, replay_generation

THESIS = Path(__file__).resolve().parents[2] / "examples" / "thesis" / "navigation.xml"
GENERATIONS = 5


@pytest.fixture(scope="module")
def nav_run(tmp_path_factory) -> Path:
    # short turns keep the run small: 5 generations of 48 networks, 60 control steps each
    path = tmp_path_factory.mktemp("nav-replay") / "nav"
    config = load_config(THESIS).with_epochs(GENERATIONS).with_system(time=60)
    Run(config, seed=6, out=path, workers=1).run()
    return path


@pytest.fixture(scope="module")
def old_run(nav_run, tmp_path_factory) -> Path:
    """The same run as a directory written before the take-over state was recorded."""
    path = tmp_path_factory.mktemp("nav-old") / "nav"
    shutil.copytree(nav_run, path)
    records = json.loads((path / "records.json").read_text())
    for key in TAKE_OVER_LOGS:
        (path / f"{key}.f64").unlink()
        del records["block_shapes"][f"{key}.f64"]
    (path / "records.json").write_text(json.dumps(records))
    return path


def test_every_generation_replays_exactly(nav_run) -> None:
    record = load_run(nav_run)
    task = None
    cols = record.generations
    for g in range(1, GENERATIONS + 1):
        assert replay_is_exact(record, g)
        trace, turns, task = replay_generation(record, g, task)
        assert np.array_equal(turns.fitness, record.fitness[g - 1])
        if g < GENERATIONS:  # the trace ends where the next generation took over
            assert np.array_equal(task.robot.pose, [cols["start_x"][g], cols["start_y"][g],
                                                    cols["start_heading"][g]])
        assert len(trace.handovers) == record.config.senmp.configs
    # generations replayed out of order, each from its own recorded state
    _, turns, _ = replay_generation(record, 3, task)
    assert np.array_equal(turns.fitness, record.fitness[2])


def test_an_older_run_replays_from_rest_and_says_so(nav_run, old_run) -> None:
    record = load_run(old_run)
    assert not replay_is_exact(record, 1)
    _, turns, task = replay_generation(record, 1)
    assert np.array_equal(turns.fitness, record.fitness[0])  # generation 1 starts at rest
    first = task.robot.pose.copy()
    differs = False
    for g in range(2, GENERATIONS + 1):
        _, turns, task = replay_generation(record, g, task)
        differs |= not np.array_equal(turns.fitness, record.fitness[g - 1])
    assert differs  # the neuron state handed over matters after generation 1
    assert not np.array_equal(first, task.robot.pose)
    fig = navigation_of_run(record, [1, 4])
    titles = [ax.get_title() for ax in fig.axes if ax.get_title().startswith("GEN")]
    assert len(titles) == 2 and all("neurons from rest; recorded" in t for t in titles)
    exact = navigation_of_run(load_run(nav_run), [1, 4])
    titles = [ax.get_title() for ax in exact.axes if ax.get_title().startswith("GEN")]
    recorded = load_run(nav_run).generations["mean_fitness"]
    assert all("from rest" not in t for t in titles)
    assert f"mean {recorded[3]:.2f} m per turn" in titles[1]
