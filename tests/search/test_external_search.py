"""A search method added from outside the package: a hill climber in a module of its own,
found through the ``senmp.searches`` entry point (a hand-written dist-info on PYTHONPATH, as an
installed package has) or ``SEARCHES.register``, named by ``method='hillclimb'`` with an
attribute of its own, run, interrupted, resumed identically and plotted from the command line;
and broken plugins, each one line naming the entry point."""

from __future__ import annotations

import importlib.metadata
import importlib.util
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import senmp
from senmp.config import config_to_xml, load_config, loads_config
from senmp.config.searches import SEARCHES
from senmp.errors import ConfigError
from senmp.run import Run

SRC = Path(senmp.__file__).resolve().parents[1]
XOR = Path(__file__).resolve().parents[2] / "examples" / "thesis" / "xor.xml"

HILLCLIMB = '''
"""A (1+N) hill climber: every network of the ensemble is the best one so far, perturbed."""

import json
from dataclasses import dataclass

import numpy as np

from senmp.config.schema import attribute
from senmp.model import genome
from senmp.search.base import Search, checked_fitness, network_size
from senmp.search.senmp import mutation_params
from senmp.search.streams import search_generator


@dataclass(frozen=True)
class HillSettings:
    stepscale: float = attribute("float", 1.0, low=0, low_open=True, high=100,
                                 doc="perturbation in units of lambda")


class HillClimb(Search):
    method = "hillclimb"
    Settings = HillSettings

    def __init__(self, ensemble, best, best_fitness, rng, scale, mask):
        self.ensemble, self.best, self.best_fitness = ensemble, best, best_fitness
        self.rng, self.scale, self.mask = rng, scale, mask
        self.generation = self.evaluations = 0

    @classmethod
    def from_config(cls, config, n_neurons=None, seed=None, initial_population=None):
        s, p = config.senmp, mutation_params(config)
        n = network_size(config, n_neurons)
        rng = search_generator(seed)
        if initial_population is None:
            initial_population = genome.initial_population(
                s.configs, n, rng, lambda_=s.lambda_, offset_radius=s.offsetradius,
                offset_sigma=s.offsetsigma, enable_tau=p.enable_tau,
                enable_feedback=p.enable_feedback)
        pop = np.array(initial_population, dtype=np.float64)
        pop[..., genome.TAU] = np.abs(pop[..., genome.TAU])
        mask = np.array([1, 1, 1, p.enable_feedback, p.enable_tau, 0], dtype=np.float64)
        return cls(pop, pop[0].copy(), -1.0, rng, s.settings.stepscale * s.lambda_, mask)

    @property
    def population_size(self):
        return self.ensemble.shape[0]

    def ask(self):
        return self.ensemble.copy()

    def tell(self, fitness):
        f = checked_fitness(fitness, self.population_size)
        i = int(np.argmax(f))
        if f[i] > self.best_fitness:
            self.best, self.best_fitness = self.ensemble[i].copy(), float(f[i])
        step = self.rng.normal(0.0, self.scale, self.ensemble.shape) * self.mask
        self.ensemble = self.best[None] + step
        self.ensemble[..., genome.TAU] = np.abs(self.ensemble[..., genome.TAU])
        self.generation += 1
        self.evaluations += f.size

    def state_dict(self):
        header = {"method": self.method, "rng": self.rng.bit_generator.state,
                  "scale": self.scale, "best_fitness": self.best_fitness,
                  "generation": self.generation, "evaluations": self.evaluations}
        return {"ensemble": self.ensemble.copy(), "best": self.best.copy(),
                "mask": self.mask.copy(), "header": json.dumps(header)}

    @classmethod
    def from_state_dict(cls, state):
        h = json.loads(str(state["header"]))
        rng = np.random.Generator(np.random.PCG64())
        rng.bit_generator.state = h["rng"]
        search = cls(np.asarray(state["ensemble"], dtype=np.float64),
                     np.asarray(state["best"], dtype=np.float64), h["best_fitness"], rng,
                     h["scale"], np.asarray(state["mask"], dtype=np.float64))
        search.generation, search.evaluations = h["generation"], h["evaluations"]
        return search
'''

BROKEN = {
    "raising": "raise RuntimeError('needs a GPU')\n",
    "exiting": "import sys\nsys.exit(7)\n",
    "wrongkind": "SEARCH = 42\n",
    "notasearch": "class SEARCH:\n    pass\n",
}


def _site(tmp_path: Path, entries: dict[str, str]) -> Path:
    """A directory with the plugin modules and a dist-info declaring ``entries``."""
    site = tmp_path / "site"
    info = site / "senmp_hillclimb-0.1.dist-info"
    info.mkdir(parents=True)
    (site / "senmp_hillclimb.py").write_text(HILLCLIMB)
    for name, code in BROKEN.items():
        (site / f"senmp_broken_{name}.py").write_text(code)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: senmp-hillclimb\n"
                                   "Version: 0.1\n")
    (info / "entry_points.txt").write_text(
        "[senmp.searches]\n" + "".join(f"{k} = {v}\n" for k, v in entries.items()))
    return site


def _xml(tmp_path: Path, method: str, extra: str = "", epochs: int = 4) -> Path:
    text = XOR.read_text()
    assert "locksigma='false'" in text and "epochs='1000'" in text
    text = text.replace("locksigma='false'",
                                   f"locksigma='false' method='{method}' {extra}")
    text = text.replace("epochs='1000'", f"epochs='{epochs}'")
    path = tmp_path / f"{method}.xml"
    path.write_text(text)
    return path


@pytest.fixture
def hillclimb_module(tmp_path, monkeypatch):
    """The plugin module imported from tmp_path (in this process)."""
    site = _site(tmp_path, {})
    monkeypatch.syspath_prepend(str(site))
    import senmp_hillclimb

    yield senmp_hillclimb
    sys.modules.pop("senmp_hillclimb", None)


def test_registered_search_loads_with_its_own_attribute(hillclimb_module, tmp_path):
    SEARCHES.register("hillclimb", hillclimb_module.HillClimb)
    try:
        config = load_config(_xml(tmp_path, "hillclimb", "stepscale='2.5'"))
        assert config.senmp.method == "hillclimb" and config.senmp.stepscale == 2.5
        xml = config_to_xml(config)
        assert "stepscale='2.5'" in xml and "cmasigma" not in xml and "elite" not in xml
        assert loads_config(xml) == config
        senmp.check_search("hillclimb", config.with_senmp(configs=6))
        summary = Run(config.with_senmp(configs=6), seed=2).run(3)
        assert summary["generations"] == 3
        with pytest.raises(ConfigError) as bad:
            load_config(_xml(tmp_path, "hillclimb", "stepscale='500'"))
        assert "hillclimb.xml:" in str(bad.value) and "stepscale" in str(bad.value)
        assert "<= 100" in str(bad.value) and "\n" not in str(bad.value)
        with pytest.raises(ConfigError, match="attribute 'stepscale' of <senmp>: is for "
                                              "method='hillclimb'"):
            load_config(_xml(tmp_path, "factoredsampling", "stepscale='2'"))
    finally:
        SEARCHES.unregister("hillclimb")
    with pytest.raises(ConfigError, match="method.*not a known value.*'cmaes'"):
        load_config(_xml(tmp_path, "hillclimb"))


def _senmp(env, *args: str) -> subprocess.CompletedProcess:
    done = subprocess.run([sys.executable, "-m", "senmp.cli", *args], env=env,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return done


def _summary(path: Path) -> dict:
    summary = json.loads((path / "summary.json").read_text())
    del summary["wall_seconds"]
    return summary


def test_a_search_from_an_entry_point_runs_resumes_and_plots(tmp_path):
    site = _site(tmp_path, {"hillclimb": "senmp_hillclimb:HillClimb"})
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(site), str(SRC)])}
    xml = _xml(tmp_path, "hillclimb", "stepscale='3'")
    assert "method='hillclimb'" in _senmp(env, "validate", str(xml)).stdout
    whole = tmp_path / "whole"
    _senmp(env, "run", str(xml), "--seed", "3", "--out", str(whole), "--quiet")
    assert "stepscale='3.0'" in (whole / "config.xml").read_text()

    cut = tmp_path / "cut"
    script = textwrap.dedent(f"""
        from senmp.config import load_config
        from senmp.run import Run

        class StopAfterTwo:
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
    _senmp(env, "resume", str(cut), "--quiet")
    assert _summary(cut) == _summary(whole)
    assert _summary(whole)["method"] == "hillclimb"
    for name in ("ensembles.f64", "fitness.f64", "generations.csv"):
        assert (cut / name).read_bytes() == (whole / name).read_bytes()
    assert not np.array_equal(*np.fromfile(whole / "ensembles.f64").reshape(4, -1)[:2])

    if importlib.util.find_spec("matplotlib") is None:
        pytest.skip("matplotlib is not installed (senmp[viz])")
    _senmp(env, "plot", str(cut), "--format", "png")
    assert {"fitness.png", "diameter.png"} <= {p.name for p in (cut / "figures").iterdir()}


@pytest.mark.parametrize("name, did", [
    ("raising", "failed to load (RuntimeError: needs a GPU)"),
    ("exiting", "failed to load (SystemExit: 7)"),
    ("wrongkind", "gives int, not a senmp Search class"),
    ("notasearch", "gives class SEARCH, which lacks from_config"),
])
def test_a_broken_search_plugin_is_one_line_naming_it(name, did, tmp_path, monkeypatch,
                                                      capsys):
    from senmp import cli

    site = _site(tmp_path, {f"broken{name}": f"senmp_broken_{name}:SEARCH"})
    monkeypatch.syspath_prepend(str(site))
    found = [ep for d in importlib.metadata.distributions(path=[str(site)])
             for ep in d.entry_points if ep.group == "senmp.searches"]
    real = importlib.metadata.entry_points
    monkeypatch.setattr(importlib.metadata, "entry_points",
                        lambda **kw: found if kw.get("group") == "senmp.searches"
                        else real(**kw))
    xml = _xml(tmp_path, f"broken{name}")
    try:
        assert cli.main(["validate", str(xml)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "Traceback" not in err
        assert err.startswith(f"senmp: {xml}:"), err
        assert (f"entry point 'broken{name}' = 'senmp_broken_{name}:SEARCH' of group "
                f"'senmp.searches' of distribution 'senmp-hillclimb'") in err, err
        assert did in err, err
    finally:
        SEARCHES.unregister(f"broken{name}")
        sys.modules.pop(f"senmp_broken_{name}", None)
