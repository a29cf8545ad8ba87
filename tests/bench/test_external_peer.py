"""A bench peer from outside the package: a random-search module in tmp_path, registered by
``PEERS.register`` and by a ``senmp.peers`` entry point (a hand-written dist-info on the path),
run by ``senmp bench double-pole`` next to SENMP; a broken peer plugin is one line naming it."""

from __future__ import annotations

import csv
import importlib
import importlib.metadata
import re
import sys
from pathlib import Path

import numpy as np
import pytest

from senmp.bench.peer import PEERS
from senmp.cli import main

RANDOM_PEER = '''
"""Random search: fresh random weights of a one-unit tanh network every generation."""

import time

import numpy as np

from senmp.bench.peer import PeerOption
from senmp.bench.peers import budget_left
from senmp.model.dense import DenseBatch


class RandomPeer:
    name = "{name}"
    label = "random-search"
    unit = "tanh"
    benches = ("double-pole",)
    options = (PeerOption("scale", float, 1.0, "spread of the random weights"),
               PeerOption("size", int, 10, "networks per generation"))

    def run(self, seed, task, budget, options):
        problem = task.seeded(seed)
        rng = np.random.default_rng(seed)
        n, size = problem.n_inputs, options["size"]
        spent, generation, best, solved_at = 0, 0, 0.0, None
        started = time.perf_counter()
        while solved_at is None and spent < budget:
            generation += 1
            take = budget_left(spent, budget, size)
            w = options["scale"] * rng.standard_normal((take, 1, n + 1))
            bias_gain = np.ones((take, 2, 1))
            bias_gain[:, 0] = options["scale"] * rng.standard_normal((take, 1))
            ev, index = problem.evaluate(DenseBatch(w, bias_gain, np.ones((take, 1))),
                                         generation)
            best = max(best, float(ev.fitness.max()))
            if index is not None:
                solved_at = spent + index + 1
            spent += take
        return {{"solved": solved_at is not None,
                "evaluations": solved_at if solved_at is not None else spent,
                "generations": generation, "wall_seconds": time.perf_counter() - started,
                "population_size": size, "best_fitness": best,
                "network": f"1 tanh unit, {{n + 2}} weights"}}


PEER = RandomPeer()
'''

BROKEN = {
    "exits": "import sys\nsys.exit(7)\n",
    "notapeer": "PEER = 42\n",
}

RUN = ["bench", "double-pole", "--preset", "dpv", "--runs", "2", "--epochs", "1",
       "--peer-runs", "2", "--peer-max-evaluations", "30", "--quiet"]


def _site(tmp_path: Path, entries: dict[str, str], name: str = "randompeer") -> Path:
    site = tmp_path / "site"
    info = site / "senmp_randompeer-0.1.dist-info"
    info.mkdir(parents=True)
    (site / "senmp_randompeer.py").write_text(RANDOM_PEER.format(name=name))
    for key, code in BROKEN.items():
        (site / f"senmp_broken_peer_{key}.py").write_text(code)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: senmp-randompeer\n"
                                   "Version: 0.1\n")
    (info / "entry_points.txt").write_text(
        "[senmp.peers]\n" + "".join(f"{k} = {v}\n" for k, v in entries.items()))
    return site


def _only_these_entry_points(monkeypatch, site: Path) -> None:
    """The ``senmp.peers`` entry points are the site's alone, whatever else is installed."""
    found = [ep for d in importlib.metadata.distributions(path=[str(site)])
             for ep in d.entry_points if ep.group == "senmp.peers"]
    real = importlib.metadata.entry_points
    monkeypatch.setattr(importlib.metadata, "entry_points",
                        lambda **kw: found if kw.get("group") == "senmp.peers" else real(**kw))


@pytest.fixture
def cleanup():
    names: list[str] = []
    yield names
    for name in names:
        PEERS.unregister(name)
    for module in [m for m in sys.modules if m.startswith(("senmp_randompeer",
                                                          "senmp_broken_peer"))]:
        sys.modules.pop(module)


def _rows(text: str, label: str) -> list[str]:
    return [ln for ln in text.splitlines() if ln.startswith(f"| {label} |")]


def test_a_registered_peer_runs_in_the_bench_with_its_own_option(tmp_path, monkeypatch, capsys,
                                                                 cleanup):
    site = _site(tmp_path, {})
    _only_these_entry_points(monkeypatch, site)
    monkeypatch.syspath_prepend(str(site))
    PEERS.register("randompeer", "senmp_randompeer:PEER")
    cleanup.append("randompeer")
    out = tmp_path / "results"
    assert main([*RUN, "--peers", "randompeer", "--randompeer-scale", "0.5",
                 "--peer-option", "randompeer.size=7", "--out", str(out)]) == 0
    table = capsys.readouterr().out
    assert len(_rows(table, "senmp")) == 1
    (row,) = _rows(table, "random-search")
    assert "/2 |" in row  # its two runs
    assert row.rstrip().endswith("| 7 |")  # its population: the option given
    runs = (out / "dpv" / "runs.csv").read_text().splitlines()
    peer_runs = [r for r in runs if ",random-search," in r]
    assert [r.split(",")[2] for r in peer_runs] == ["1", "2"]  # the bench's seeds
    assert all(",30," in r or ",True," in r for r in peer_runs)  # the budget, unless solved
    # the same seeds give the same runs
    assert main([*RUN, "--peers", "randompeer", "--randompeer-scale", "0.5",
                 "--peer-option", "randompeer.size=7", "--out", str(tmp_path / "again")]) == 0
    again = (tmp_path / "again" / "dpv" / "runs.csv").read_text().splitlines()

    def strip_wall(rows: list[str]) -> list[list[str]]:
        return [r.split(",")[:6] + r.split(",")[7:] for r in rows]

    assert strip_wall(again) == strip_wall(runs)


def test_a_peer_from_an_entry_point_runs_in_the_bench(tmp_path, monkeypatch, capsys, cleanup):
    site = _site(tmp_path, {"randomep": "senmp_randompeer:PEER"}, name="randomep")
    _only_these_entry_points(monkeypatch, site)
    monkeypatch.syspath_prepend(str(site))
    cleanup.append("randomep")
    assert main([*RUN, "--peers", "randomep", "--peer-option", "randomep.scale=2",
                 "--no-save"]) == 0
    (row,) = _rows(capsys.readouterr().out, "random-search")
    assert row.rstrip().endswith("| 10 |")  # its default size


@pytest.mark.parametrize(("key", "did"), [
    ("exits", "failed to load (SystemExit: 7)"),
    ("notapeer", "gives int, which lacks name"),
])
def test_a_broken_peer_plugin_is_one_line_naming_it(key, did, tmp_path, monkeypatch, capsys,
                                                    cleanup):
    name = f"broken{key}"
    site = _site(tmp_path, {name: f"senmp_broken_peer_{key}:PEER"})
    _only_these_entry_points(monkeypatch, site)
    monkeypatch.syspath_prepend(str(site))
    cleanup.append(name)
    assert main([*RUN, "--peers", name, "--no-save"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("senmp: ") and "Traceback" not in err, err
    assert (f"entry point {name!r} = 'senmp_broken_peer_{key}:PEER' of group 'senmp.peers' "
            "of distribution 'senmp-randompeer'") in err, err
    assert did in err, err


def test_an_unknown_peer_option_is_one_line(tmp_path, monkeypatch, capsys, cleanup):
    site = _site(tmp_path, {})
    _only_these_entry_points(monkeypatch, site)
    monkeypatch.syspath_prepend(str(site))
    PEERS.register("randompeer", "senmp_randompeer:PEER")
    cleanup.append("randompeer")
    assert main([*RUN, "--peers", "randompeer", "--peer-option", "randompeer.nope=1",
                 "--no-save"]) == 2
    err = capsys.readouterr().err
    assert err == ("senmp: --peer-option 'randompeer.nope=1': peer 'randompeer' takes no "
                   "option 'nope' (its options: scale, size)\n")


# -- a peer that brings its own network type: docs/architecture.md, "Adding a peer" -------------

DOCS = Path(__file__).resolve().parents[2] / "docs" / "architecture.md"
LINEAR_RUN = ["bench", "double-pole", "--preset", "dpv", "--runs", "1", "--epochs", "1",
              "--peers", "linearpeer", "--peer-runs", "2", "--peer-max-evaluations", "40",
              "--quiet"]


def _linear_peer_module(tmp_path: Path, monkeypatch) -> None:
    """The docs' ``senmp_linearpeer.py`` (the code block as is) on the path, registered."""
    blocks = re.findall(r"```python\n(.*?)```", DOCS.read_text(), re.S)
    (code,) = [b for b in blocks if "class LinearPeer" in b]
    site = tmp_path / "linear-site"
    site.mkdir()
    (site / "senmp_linearpeer.py").write_text(code)
    monkeypatch.syspath_prepend(str(site))
    PEERS.register("linearpeer", "senmp_linearpeer:PEER")


@pytest.fixture
def linear_peer(tmp_path, monkeypatch):
    _linear_peer_module(tmp_path, monkeypatch)
    yield importlib.import_module("senmp_linearpeer")
    PEERS.unregister("linearpeer")
    sys.modules.pop("senmp_linearpeer", None)


def test_a_peer_with_its_own_network_runs_through_senmp_bench(tmp_path, capsys, linear_peer):
    out = tmp_path / "results"
    assert main([*LINEAR_RUN, "--linearpeer-sigma", "0.3", "--out", str(out)]) == 0
    (row,) = _rows(capsys.readouterr().out, "linear-policy")
    assert "/2 |" in row and row.rstrip().endswith("| 8 |")

    def linear_runs(path: Path) -> list[dict[str, str]]:
        with open(path / "dpv" / "runs.csv") as fh:
            return [r for r in csv.DictReader(fh) if r.pop("wall_seconds") and
                    r["method"] == "linear-policy"]

    mine = linear_runs(out)
    assert [r["seed"] for r in mine] == ["1", "2"]
    for r in mine:  # within the budget, and the policies balanced for some steps
        evaluations = int(r["evaluations"])
        assert evaluations <= 40 and (r["solved"] == "True" or evaluations == 40)
        assert float(r["best_fitness"]) > 0 and r["network"] == "linear, 7 weights"
    assert main([*LINEAR_RUN, "--linearpeer-sigma", "0.3", "--out", str(tmp_path / "b")]) == 0
    assert linear_runs(tmp_path / "b") == mine  # the same seeds, the same runs


def _plain_linear_steps(w: np.ndarray, b: float, theta1: float, max_steps: int) -> int:
    """The double pole with velocities driven by sign(b + w·x) as a plain loop."""
    from senmp.tasks.double_pole import physics

    s = physics.initial_state(theta1)
    for t in range(max_steps):
        x = s / physics.INPUT_SCALE
        acc = b
        for j in range(6):
            acc += w[j] * x[j]
        physics.act(s, 10.0 if acc >= 0.0 else -10.0)
        if physics.failed(s, 2.4):
            return t
    return max_steps


def test_the_task_steps_the_peers_own_kernel_with_its_readout(linear_peer):
    from senmp.bench.double_pole import PRESETS, default_examples, double_pole_task
    from senmp.search.streams import evaluation_generator

    task = double_pole_task(PRESETS["dpv"].config(default_examples()), PRESETS["dpv"])
    seeded = task.seeded(5)
    rng = np.random.default_rng(2)
    w, b = rng.normal(0, 3, (6, 6)), rng.normal(0, 1, 6)
    w[3, 2] = np.nan
    ev, index = seeded.evaluate(linear_peer.LinearPolicies(w, b), 3)
    theta = seeded.task.draw(6, evaluation_generator(5, 3))
    assert index is None and ev.extras["nonfinite"].tolist() == [False] * 3 + [True, False, False]
    assert ev.fitness[3] == 0
    for i in (0, 1, 2, 4, 5):  # sums in the kernel's order: the same steps exactly
        assert ev.fitness[i] == _plain_linear_steps(w[i], b[i], theta[i], 100_000)
    assert ev.fitness.max() > 0
