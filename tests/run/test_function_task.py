"""A fitness function as a task: ``Run(config, fitness=f)`` with a ``<functionsystem>`` file,
recorded and resumed like any run; the command line says it cannot run one."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import senmp
from senmp.config import loads_config
from senmp.errors import RunError
from senmp.model.networks import Networks
from senmp.run import Run
from senmp.tasks.xor import EPSILON, PATTERNS, TARGETS
from stop_at import StopAt

FUNCTION_SYSTEM = ("<functionsystem inputs='2' outputs='1' enabletau='false' "
                   "enablefeedback='false' stopifoptimal='false'/>")


def xor_fitness(networks: Networks) -> np.ndarray:
    """The XOR task's fitness, 1/(MSE + ε), written with the public Networks object."""
    out = np.empty((len(networks), len(PATTERNS)))
    for p, x in enumerate(PATTERNS):
        networks.reset()
        out[:, p] = networks.step(x)[:, 0]
    return 1.0 / (np.mean((out - TARGETS) ** 2, axis=1) + EPSILON)


@pytest.fixture
def files(thesis_file):
    text = thesis_file("xor").read_text()
    start, end = text.index("<xorsystem"), text.index("/>", text.index("<xorsystem")) + 2
    function = text[:start] + FUNCTION_SYSTEM + text[end:]
    xor = senmp.load_config(thesis_file("xor")).with_epochs(12)
    return xor, loads_config(function, "function.xml").with_epochs(12), function


def _strip(summary):
    return {k: v for k, v in summary.items() if k not in ("wall_seconds", "system")}



def test_a_fitness_function_reproduces_the_xor_task(files):
    """Same outputs, same fitness, same search: the same ensembles bit for bit (and with
    target = 1/ε the same solution: a network of MSE 0)."""
    xor, function, _ = files
    mine = Run(function.with_system(target=1 / EPSILON), seed=4, fitness=xor_fitness).run()
    theirs = Run(xor.with_system(mseenabled=False), seed=4).run()
    assert theirs.pop("milestones") == {"perfect_network": 1} and mine.pop("milestones") == {}
    assert _strip(mine) == _strip(theirs)


def test_a_function_run_resumes_with_its_function(files, tmp_path):
    _, function, _ = files
    whole = Run(function, seed=2, out=tmp_path / "whole", fitness=xor_fitness).run()
    with pytest.raises(KeyboardInterrupt):
        Run(function, seed=2, out=tmp_path / "cut", fitness=xor_fitness,
            hooks=[StopAt(5)]).run()
    with pytest.raises(RunError, match=r"Run.resume\(path, fitness=f\)"):
        Run.resume(tmp_path / "cut")
    done = subprocess.run([sys.executable, "-m", "senmp.cli", "resume", str(tmp_path / "cut")],
                          capture_output=True, text=True)
    assert done.returncode == 2 and done.stderr.count("\n") == 1
    assert "'senmp run' and 'senmp resume' cannot run it" in done.stderr
    again = Run.resume(tmp_path / "cut", fitness=xor_fitness).run()
    assert _strip(again) == _strip(whole)
    for name in ("ensembles.f64", "fitness.f64", "generations.csv"):
        assert (tmp_path / "cut" / name).read_bytes() == (tmp_path / "whole" / name).read_bytes()


def test_the_command_line_validates_but_cannot_run_a_function_system(files, tmp_path):
    _, _, text = files
    path = tmp_path / "function.xml"
    path.write_text(text)
    cli = [sys.executable, "-m", "senmp.cli"]
    ok = subprocess.run([*cli, "validate", str(path)], capture_output=True, text=True)
    assert ok.returncode == 0, ok.stderr
    assert "<functionsystem inputs='2' outputs='1'" in ok.stdout
    done = subprocess.run([*cli, "run", str(path), "--out", str(tmp_path / "d"), "--quiet"],
                          capture_output=True, text=True)
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1 and "'senmp run' and 'senmp resume' cannot run it" \
        in done.stderr


def test_the_function_system_checks_the_network_sizes(files):
    _, _, text = files
    with pytest.raises(senmp.errors.ConfigError, match="<functionsystem> feeds 3 sensory"):
        loads_config(text.replace("inputs='2'", "inputs='3'"), "f.xml")


def test_a_target_solves_and_stops_the_run(files):
    _, function, _ = files
    config = function.with_system(target=2.0, stopifoptimal=True)
    summary = Run(config, seed=3, fitness=lambda nets: np.linspace(0, 3, len(nets))).run()
    n = config.senmp.configs
    first = int(np.argmax(np.linspace(0, 3, n) >= 2.0))
    assert summary["solved"] and summary["generations"] == 1
    assert summary["solved_evaluations"] == first + 1


@pytest.mark.parametrize("returned, problem", [
    (lambda n: -np.ones(n), "returned -1.0 for network 0: fitness is >= 0"),
    (lambda n: np.ones(n + 1), r"returned shape \(25,\), expected \(24,\)"),
    (lambda n: "many", "returned no array of numbers"),
])
def test_a_wrong_fitness_is_a_run_error(files, returned, problem):
    _, function, _ = files
    with pytest.raises(RunError, match=problem):
        Run(function, seed=1, fitness=lambda nets: returned(len(nets))).run(1)


def test_a_non_finite_fitness_fails_the_network(files):
    _, function, _ = files
    fit = np.ones(24)
    fit[3] = np.nan
    run = Run(function.with_epochs(1), seed=1, fitness=lambda nets: fit)
    assert run.run()["best_fitness"] == 1.0
    assert run.state.generation == 1


def test_a_task_object_is_not_sent_to_worker_processes(files):
    """Workers rebuild their task from the file; a Python object cannot be, so it is refused
    with workers > 1 (and the default uses this process)."""
    _, function, _ = files
    with pytest.raises(RunError, match="evaluated in this process only"):
        Run(function, seed=1, workers=2, fitness=xor_fitness).run(1)
    assert Run(function, seed=1, workers=None, fitness=xor_fitness).run(1)["generations"] == 1
