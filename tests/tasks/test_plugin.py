"""A task registered from outside the package, end to end: the example package of
``examples/plugin`` found through its ``senmp.tasks`` entry point (a hand-written dist-info on
PYTHONPATH, as an installed package has), run in two worker processes, interrupted, resumed
identically, plotted and reported from the command line."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
import tomllib
from pathlib import Path

import pytest

import senmp

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "plugin"
SRC = Path(senmp.__file__).resolve().parents[1]


@pytest.fixture
def plugin(tmp_path):
    """(environment, experiment file) with the example package importable and declared."""
    project = tomllib.loads((EXAMPLE / "pyproject.toml").read_text())["project"]
    entry_points = project["entry-points"]["senmp.tasks"]
    assert entry_points == {"paritysystem": "senmp_parity:SYSTEM"}
    site = tmp_path / "site"
    info = site / "senmp_example_task-0.1.0.dist-info"
    info.mkdir(parents=True)
    shutil.copy(EXAMPLE / "senmp_parity.py", site)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {project['name']}\n"
                                   f"Version: {project['version']}\n")
    (info / "entry_points.txt").write_text(
        "[senmp.tasks]\n" + "".join(f"{k} = {v}\n" for k, v in entry_points.items()))
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(site), str(SRC)])}
    text = (EXAMPLE / "parity.xml").read_text()
    xml = tmp_path / "plugin.xml"
    xml.write_text(text.replace("epochs='300'", "epochs='4'")
                   .replace("stopifoptimal='true'", "stopifoptimal='false'"))
    return env, xml


def _senmp(env, *args: str) -> subprocess.CompletedProcess:
    done = subprocess.run([sys.executable, "-m", "senmp.cli", *args], env=env,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return done


def _summary(path: Path) -> dict:
    summary = json.loads((path / "summary.json").read_text())
    del summary["wall_seconds"]
    return summary


def test_a_task_from_another_package_runs_resumes_plots_and_reports(plugin, tmp_path):
    env, xml = plugin
    assert "<paritysystem bits='2'" in _senmp(env, "validate", str(xml)).stdout
    _senmp(env, "run", str(xml), "--seed", "3", "--out", str(tmp_path / "whole"), "--quiet",
           "--workers", "2")  # worker processes build the task through its registration

    cut = tmp_path / "cut"
    script = textwrap.dedent(f"""
        from senmp.config import load_config
        from senmp.run import Hook, Run

        class StopAfterTwo(Hook):
            def after_generation(self, run, result):
                if result.generation == 2:
                    raise KeyboardInterrupt

        try:
            Run(load_config({str(xml)!r}), seed=3, out={str(cut)!r},
                hooks=[StopAfterTwo()]).run()
        except KeyboardInterrupt:
            print("stopped")
    """)
    done = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True,
                          text=True, timeout=300)
    assert done.stdout.strip() == "stopped", done.stderr
    assert not (cut / "summary.json").exists()
    assert len((cut / "generations.csv").read_text().splitlines()) == 3  # header + 2
    _senmp(env, "resume", str(cut), "--quiet")

    whole = _summary(tmp_path / "whole")
    assert whole["system"] == "paritysystem" and whole["generations"] == 4
    assert _summary(cut) == whole
    for name in ("ensembles.f64", "fitness.f64", "generations.csv"):
        assert (cut / name).read_bytes() == (tmp_path / "whole" / name).read_bytes()

    _senmp(env, "plot", str(cut), "--format", "png")
    figures = {p.name for p in (cut / "figures").iterdir()}
    assert {"fitness.png", "diameter.png", "neuron_distribution.png",
            "parity_outputs.png"} <= figures  # the last one is the task's own figure
    report = tmp_path / "report.html"
    _senmp(env, "report", str(cut), "--out", str(report), "--no-animation")
    html = report.read_text()
    assert "Outputs of the best network for every pattern" in html
    assert html.count("data:image/png;base64,") >= 4


def test_the_example_solves_its_own_task(monkeypatch):
    """The documented example is a working one: its file, unchanged, solves in a short run,
    with the module importable and one registration line (``SYSTEMS.register``)."""
    import importlib.util

    from senmp.config import load_config
    from senmp.run import Run
    from senmp.tasks import SYSTEMS

    found = importlib.util.spec_from_file_location("senmp_parity", EXAMPLE / "senmp_parity.py")
    module = importlib.util.module_from_spec(found)
    monkeypatch.setitem(sys.modules, "senmp_parity", module)
    found.loader.exec_module(module)
    SYSTEMS.register("paritysystem", "senmp_parity:SYSTEM")
    try:
        config = load_config(EXAMPLE / "parity.xml")
        summary = Run(config, seed=2).run()
    finally:
        SYSTEMS.unregister("paritysystem")
    assert summary["solved"] and summary["best_fitness"] == 1000.0
    assert 1 < summary["solved_generation"] < config.epochs


def test_without_its_package_the_element_is_unknown(plugin, monkeypatch, capsys):
    """Hermetic: the example package may be installed (the docs say to), so its entry point is
    filtered out of the discovery rather than assumed absent."""
    import importlib.metadata

    from senmp import cli
    from senmp.tasks import SYSTEMS

    _, xml = plugin
    installed = importlib.metadata.entry_points

    def entry_points(**params):
        found = installed(**params)
        if params.get("group") != SYSTEMS.group:
            return found
        return importlib.metadata.EntryPoints(ep for ep in found if ep.name != "paritysystem")

    monkeypatch.setattr(importlib.metadata, "entry_points", entry_points)
    SYSTEMS.unregister("paritysystem")  # nothing this process loaded or registered before
    assert "paritysystem" not in SYSTEMS
    assert cli.main(["validate", str(xml)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"senmp: {xml}:3: <paritysystem>: unknown element inside <controller>")
    assert err.count("\n") == 1
