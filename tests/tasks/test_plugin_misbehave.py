"""Third-party tasks that misbehave are one line naming the plugin and what it did (exit 2):
results of the wrong shape, dtype or sign, hooks that raise or call ``sys.exit``, and
packages that fail (or exit) when their entry point is loaded. Likewise a fitness function
(``<functionsystem>``)."""

from __future__ import annotations

import csv
import os
import subprocess
import sys
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

import senmp
from senmp.cli import main
from senmp.config import loads_config
from senmp.config.schema import Attr
from senmp.errors import RunError
from senmp.run import Run
from senmp.tasks import SYSTEMS, Evaluation, SystemSpec, Task

SRC = Path(senmp.__file__).resolve().parents[1]
NETWORK = """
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


@dataclass(frozen=True)
class FaultySystemConfig:
    fault: str
    stopifoptimal: bool
    enabletau = True
    enablefeedback = True
    tag = "faultysystem"

    def __post_init__(self) -> None:
        if self.fault == "config":
            raise ValueError("fault='config' is refused by the plugin")


class FaultyTask(Task):
    """Fitness 1 for every network, but for the hook and fault that ``fault`` names."""

    def __init__(self, config, spec) -> None:
        super().__init__(config, spec)
        self.fault = config.system.fault
        if self.fault == "init":
            raise KeyError("model file")

    def evaluate(self, population, draws=None):
        n, fault = len(population), self.fault
        if fault == "raise":
            raise ZeroDivisionError("division by zero")
        if fault == "exit":
            sys.exit(7)
        if fault == "list":
            return [1.0] * n
        fitness = {"negative": -np.ones(n), "shape": np.ones(n + 1),
                   "dtype": np.array(["1.0"] * n), "bool": np.ones(n, bool),
                   "2d": np.ones((n, 1)), "nan": np.full(n, np.nan)}.get(fault, np.ones(n))
        solved = {"solved": np.ones(n + 2, bool), "solved2": np.full(n, 2)}.get(
            fault, np.zeros(n, bool))
        extras = {"extras": {"mse": np.ones(n - 1)}}.get(fault, {})
        return Evaluation(fitness=fitness, solved=solved, extras=extras)

    def solution_index(self, evaluation):
        return len(evaluation.fitness) if self.fault == "index" else None

    def metrics(self, evaluation):
        return {"column": "text"} if self.fault == "metrics" else {"column": 1.0}

    def milestones(self, evaluation):
        if self.fault == "milestones":
            raise RuntimeError("milestone table missing")
        return {"perfect": False}

    def state_dict(self):
        return {"memo": object()} if self.fault == "state" else {}


SPEC = SystemSpec(
    tag="faultysystem", config=FaultySystemConfig,
    attrs=(Attr("fault", "str", "none"), Attr("stopifoptimal", "bool", False)),
    task=FaultyTask, io=lambda system, network: (1, (1,)), name="faulty")
WHO = f"<faultysystem> (FaultyTask of module {__name__})"


@pytest.fixture
def faulty(tmp_path, capsys):
    """``run(fault)``: the exit status and stderr of a 2-generation ``senmp run``."""
    SYSTEMS.register("faultysystem", SPEC)

    def run(fault: str, command: str = "run") -> tuple[int, str]:
        path = tmp_path / f"{fault}.xml"
        path.write_text(f"<controller epochs='2'>\n  <faultysystem fault='{fault}'/>{NETWORK}")
        capsys.readouterr()
        args = ["--out", str(tmp_path / fault), "--quiet"] if command == "run" else []
        rc = main([command, str(path), *args])
        return rc, capsys.readouterr().err.replace("senmp: compiling kernels (once per "
                                                   "machine)…\n", "")

    yield run
    SYSTEMS.unregister("faultysystem")


@pytest.mark.parametrize(("fault", "words"), [
    ("raise", "evaluate() failed (ZeroDivisionError: division by zero)"),
    ("exit", "evaluate() failed (SystemExit: 7)"),
    ("init", "making its task failed (KeyError: 'model file')"),
    ("list", "evaluate() returned list, not an Evaluation"),
    ("negative", "evaluate() returned the fitness -1.0 for network 0: fitness is >= 0"),
    ("shape", "evaluate() returned fitness of shape (5,) for 4 networks, expected (4,)"),
    ("2d", "evaluate() returned fitness of shape (4, 1) for 4 networks"),
    ("dtype", "evaluate() returned fitness of dtype <U3, not numbers"),
    ("bool", "evaluate() returned fitness of dtype bool, not numbers"),
    ("solved", "evaluate() returned solved of shape (6,) for 4 networks"),
    ("solved2", "evaluate() returned 'solved' values other than 0 and 1"),
    ("extras", "evaluate() returned extras['mse'] of shape (3,), not one row per network (4)"),
    ("index", "solution_index() returned 4, not None or a network index 0..3"),
    ("metrics", "metrics() returned {'column': 'text'}, not a dict of column names to numbers"),
    ("milestones", "milestones() failed (RuntimeError: milestone table missing)"),
    ("state", "state_dict() returned 'memo' = <object object"),
])
def test_a_misbehaving_plugin_task_is_one_line_naming_it(faulty, fault, words):
    rc, err = faulty(fault)
    assert rc == 2, err
    assert err.startswith("senmp: <faultysystem>") and err.count("\n") == 1, err
    assert words in err
    if fault != "init":
        assert err.startswith(f"senmp: {WHO}: ")


def test_a_plugin_configuration_that_refuses_its_values_is_one_line(faulty):
    rc, err = faulty("config", "validate")
    assert rc == 2 and err.count("\n") == 1, err
    assert (":2: <faultysystem>: its configuration FaultySystemConfig refuses these attributes "
            "(ValueError: fault='config' is refused by the plugin)") in err


def test_a_well_behaved_plugin_runs(faulty):
    assert faulty("none") == (0, "")


def test_an_unflagged_non_finite_fitness_fails_the_network_with_one_warning(faulty, tmp_path):
    """NaN fitness counts as a failure, as always, and is said once, plainly, on stderr."""
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        rc, err = faulty("nan")
    assert rc == 0
    assert err == (f"senmp: warning: RuntimeWarning: {WHO}: evaluate() returned a non-finite "
                   "fitness for a network it did not flag in extras['nonfinite']; such a "
                   "network counts as failed (fitness 0)\n")
    with open(tmp_path / "nan" / "generations.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [(r["nonfinite"], r["best_fitness"]) for r in rows] == [("4", "0"), ("4", "0")]


# -- entry points that fail when loaded --------------------------------------------------------


@pytest.mark.parametrize(("body", "words"), [
    ("import sys\nsys.exit(7)\n", "failed to load (SystemExit: 7)"),
    ("raise SystemExit\n", "failed to load (SystemExit)"),
    ("raise RuntimeError('no licence')\n", "failed to load (RuntimeError: no licence)"),
])
def test_a_plugin_that_exits_at_import_does_not_end_senmp_silently(tmp_path, body, words):
    site = tmp_path / "site"
    info = site / "senmp_exiting-0.1.dist-info"
    info.mkdir(parents=True)
    (site / "senmp_exiting.py").write_text(body)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: senmp-exiting\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[senmp.tasks]\nexitsystem = senmp_exiting:SYSTEM\n")
    xml = tmp_path / "f.xml"
    xml.write_text(f"<controller epochs='2'>\n  <exitsystem/>{NETWORK}")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(site), str(SRC)])}
    done = subprocess.run([sys.executable, "-m", "senmp.cli", "validate", str(xml)], env=env,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2, done.stderr
    assert done.stderr.count("\n") == 1 and done.stderr.startswith(
        f"senmp: {xml}:2: <exitsystem>: entry point 'exitsystem' = 'senmp_exiting:SYSTEM' of "
        "group 'senmp.tasks' ")
    assert words in done.stderr


# -- a fitness function ------------------------------------------------------------------------

FUNCTION = loads_config("<controller epochs='1'>\n  <functionsystem inputs='1' outputs='1'/>"
                        + NETWORK, "function.xml")


def no_fitness(networks):
    raise LookupError("no table")


def exiting_fitness(networks):
    sys.exit(5)


@pytest.mark.parametrize(("fitness", "words"), [
    (no_fitness, "no_fitness failed (LookupError: no table)"),
    (exiting_fitness, "exiting_fitness failed (SystemExit: 5)"),
    (lambda nets: np.array(["1.0"] * len(nets)), "returned no array of numbers (dtype <U3)"),
    (lambda nets: [None] * len(nets), "returned no array of numbers (dtype object)"),
    (lambda nets: np.ones(len(nets), bool), "returned no array of numbers (dtype bool)"),
])
def test_a_failing_fitness_function_is_a_run_error(fitness, words):
    with pytest.raises(RunError) as info:
        Run(FUNCTION, seed=1, fitness=fitness).run()
    assert words in str(info.value)
