"""The double pole benchmark: peer kernels, protocol, counting, statistics and output."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from senmp.bench import double_pole as bench
from senmp.bench.peers import SeededTask
from senmp.cli import main
from senmp.config import load_config
from senmp.model.dense import DenseBatch, pad_networks, sigmoid_step, tanh_step
from senmp.search.streams import evaluation_generator
from senmp.tasks import make_task
from senmp.tasks.base import Evaluation
from senmp.tasks.double_pole import physics

ROOT = Path(__file__).resolve().parents[2]
DPV = ROOT / "examples/thesis/dpv.xml"
DPNV = ROOT / "examples/thesis/dpnv.xml"


def hand_made_dpnv_network() -> DenseBatch:
    """A tanh network that balances DPNV: three hidden units remember the last inputs, the
    output unit applies a linear controller to positions and their finite differences."""
    gains = np.array([-0.426, -0.639, -11.458, -2.336, 8.952, 0.492]) * physics.INPUT_SCALE
    velocity_per_difference = [4.8 / 0.04, 0.52 / 0.04, 0.52 / 0.04]
    memory = 0.01
    w = np.zeros((1, 4, 7))
    for j in range(3):
        g = gains[2 * j + 1] * velocity_per_difference[j]
        w[0, 0, j] = 0.01 * (gains[2 * j] + g)
        w[0, 0, 4 + j] = -0.01 * g / memory
        w[0, 1 + j, j] = memory
    bias_gain = np.zeros((1, 2, 4))
    bias_gain[:, 1] = 1.0
    return DenseBatch(w, bias_gain, np.ones((1, 4)))


def plain_tanh_net_steps(batch: DenseBatch, theta1: float, markov: bool, max_steps: int) -> int:
    """The peer protocol as a plain loop: the output unit's sign pushes the cart."""
    w, bg = batch.w[0], batch.bias_gain[0]
    y = np.zeros(batch.units)
    s = physics.initial_state(theta1)
    idx = [0, 1, 2, 3, 4, 5] if markov else [0, 2, 4]
    for t in range(max_steps):
        x = s[idx] / physics.INPUT_SCALE[idx]
        y = np.tanh(bg[0] + bg[1] * (w @ np.concatenate([x, y])))
        physics.act(s, 10.0 if y[0] >= 0.0 else -10.0)
        if physics.failed(s, 2.4):
            return t
    return max_steps


def test_tanh_peer_kernel_matches_plain_update():
    rng = np.random.default_rng(0)
    w, bg = rng.normal(size=(3, 5)), rng.normal(size=(2, 3))
    prev, y = np.zeros(3), np.zeros(3)
    ref = np.zeros(3)
    for _ in range(20):
        x = rng.uniform(-1, 1, 2)
        tanh_step(w, bg, np.ones(3), prev, y, x)
        ref = np.tanh(bg[0] + bg[1] * (w @ np.concatenate([x, ref])))
        np.testing.assert_allclose(y, ref, rtol=1e-13)


def test_inactive_units_stay_zero_and_sigmoid_is_clamped():
    w = np.zeros((2, 3))
    w[0, 0] = 100.0
    bg = np.array([[0.0, 0.0], [1.0, 1.0]])
    prev, y = np.zeros(2), np.zeros(2)
    sigmoid_step(w, bg, np.array([1.0, 0.0]), prev, y, np.array([1.0]))
    assert y[0] == pytest.approx(1.0 / (1.0 + math.exp(-60.0))) and y[1] == 0.0
    sigmoid_step(w, bg, np.array([1.0, 0.0]), prev, y, np.array([0.0]))
    assert y[0] == 0.5


def test_padding_keeps_each_network():
    a = (np.ones((1, 3)), np.array([[0.5], [1.0]]), np.ones(1))
    b = (np.full((2, 4), 2.0), np.full((2, 2), 3.0), np.ones(2))
    batch = pad_networks([a, b], n_inputs=2)
    assert batch.w.shape == (2, 2, 4)
    np.testing.assert_array_equal(batch.w[0], [[1, 1, 1, 0], [0, 0, 0, 0]])
    np.testing.assert_array_equal(batch.active, [[1, 0], [1, 1]])


@pytest.mark.parametrize("theta1", [0.0, 0.015])
def test_hand_made_network_solves_dpnv_through_the_peer_protocol(theta1):
    batch = hand_made_dpnv_network()
    task = make_task(load_config(DPNV))
    setup = task.setup_of(batch)
    ev = task.evaluate_networks(batch, np.array([theta1]))
    assert ev.fitness[0] == 100_000 and ev.solved[0]
    # the papers' mapping: output unit 0 against its midpoint, no forcegain, reset per network
    assert setup.out0 == 0 and setup.n_out == 1 and not setup.markov
    assert setup.midpoint == 0.0 and setup.force_gain == 1.0 and setup.reset
    short = plain_tanh_net_steps(batch, theta1, False, 3000)
    assert short == 3000


def test_peer_networks_on_the_task_match_a_plain_loop_on_random_networks():
    seeded = SeededTask(make_task(load_config(DPV)), 9)
    rng = np.random.default_rng(3)
    nets = [(rng.normal(0, 2, (3, 9)), np.vstack([rng.normal(size=3), np.ones(3)]), np.ones(3))
            for _ in range(6)]
    batch = pad_networks(nets, 6)
    ev, index = seeded.evaluate(batch, generation=4)
    theta = seeded.task.draw(6, evaluation_generator(9, 4))
    assert np.all(np.abs(theta) <= physics.ONE_DEGREE)
    assert index is None
    # The plain loop uses NumPy's tanh and matrix product, which may differ from the kernel by
    # an ulp; a step count compared exactly must then be far from a flip. These networks fall
    # within a few dozen steps, where an ulp cannot grow into a different failure step
    # (perturbing the loop's outputs by 1e-12 changes none of the counts).
    assert ev.fitness.max() < 50
    for i in range(6):
        one = DenseBatch(batch.w[i : i + 1], batch.bias_gain[i : i + 1], batch.active[i : i + 1])
        assert ev.fitness[i] == plain_tanh_net_steps(one, theta[i], True, 100_000)


def test_cma_counts_evaluations_like_senmp(monkeypatch):
    cma_peer = pytest.importorskip("senmp.bench.cma_peer")
    calls = []

    def fake(self, batch, generation):
        calls.append(batch.w.shape[0])
        solved = np.zeros(batch.w.shape[0], bool)
        if generation == 3:
            solved[5] = True
        index = 5 if generation == 3 else None
        return Evaluation(np.arange(batch.w.shape[0], dtype=float), solved, {}), index

    monkeypatch.setattr(SeededTask, "evaluate", fake)
    r = cma_peer.run_cma(load_config(DPV), 1, max_evaluations=10_000, hidden=1)
    lam = calls[0]
    assert r["solved"] and r["generations"] == 3
    assert r["evaluations"] == 2 * lam + 6 and r["population_size"] == lam
    assert cma_peer.weight_count(6, 1) == 18


def test_cma_vectors_become_networks():
    cma_peer = pytest.importorskip("senmp.bench.cma_peer")
    x = np.arange(2 * 6, dtype=float)[None]  # 1 hidden unit, 3 inputs: per unit 3 + 1 + 2
    batch = cma_peer.batch_from_vectors(x, 3, 1)
    np.testing.assert_array_equal(batch.w[0], [[0, 1, 2, 4, 5], [6, 7, 8, 10, 11]])
    np.testing.assert_array_equal(batch.bias_gain[0], [[3, 9], [1, 1]])


def test_neat_networks_convert_exactly():
    neat_peer = pytest.importorskip("senmp.bench.neat_peer")
    import neat

    cfg = neat_peer.neat_config("dpv", 6)
    pop = neat.Population(cfg, seed=3)
    genomes = list(pop.population.values())[:8]
    rnd = np.random.default_rng(1)
    for g in genomes:  # grow hidden units and recurrent links
        for _ in range(25):
            if rnd.random() < 0.3:
                g.mutate_add_node(cfg.genome_config)
            else:
                g.mutate_add_connection(cfg.genome_config)
    worst = 0.0
    for g in genomes:
        net = neat.nn.RecurrentNetwork.create(g, cfg)
        w, bg, active = neat_peer.dense_network(g, cfg)
        prev, y = np.zeros(w.shape[0]), np.zeros(w.shape[0])
        for _ in range(30):
            x = rnd.uniform(-1, 1, 6)
            want = net.activate(list(x))[0]
            sigmoid_step(w, bg, active, prev, y, x)
            worst = max(worst, abs(want - y[0]))
    assert worst < 1e-12
    assert max(len(g.nodes) for g in genomes) > 3


def test_neat_spawn_adjustment_reaches_population_size():
    neat_peer = pytest.importorskip("senmp.bench.neat_peer")
    import neat

    amounts = [40, 40, 40, 2, 2]  # 124 for a population of 100: more than one per species
    cfg = neat_peer.neat_config("dpv", 6)
    stagnation = neat.DefaultStagnation(cfg.stagnation_config, neat.reporting.ReporterSet())
    rep = neat_peer.TrimmedReproduction(cfg.reproduction_config, neat.reporting.ReporterSet(),
                                        stagnation)
    fixed = rep._adjust_spawn_exact(list(amounts), 100, 2)
    assert sum(fixed) == 100 and min(fixed) >= 2 and fixed[3:] == [2, 2]
    with pytest.raises(RuntimeError):
        neat.DefaultReproduction._adjust_spawn_exact(rep, list(amounts), 100, 2)


# --- statistics and output -------------------------------------------------------------------


def records():
    r = bench.RunRecord
    return [
        r("dpv", "senmp", 1, True, 1000, 20, 0.5, 48, 1e5),
        r("dpv", "senmp", 2, True, 2000, 41, 1.5, 48, 1e5),
        r("dpv", "senmp", 3, True, 6000, 124, 2.5, 48, 1e5),
        r("dpv", "senmp", 4, False, 48000, 1000, 9.5, 48, 500.0),
        r("dpv", "cma-es", 1, True, 700, 50, 0.25, 14, 1e5),
    ]


def test_summary_statistics_by_hand():
    s = bench.summarise(records(), bench.PRESETS["dpv"])
    m = s["methods"]["senmp"]
    assert m["runs"] == 4 and m["solved"] == 3 and m["success_rate"] == 0.75
    assert m["evaluations"]["mean"] == 3000.0
    assert m["evaluations"]["sd"] == pytest.approx(math.sqrt((4e6 + 1e6 + 9e6) / 2))
    assert m["evaluations"]["median"] == 2000.0
    assert m["wall_seconds"]["mean"] == 3.5  # all runs, solved or not
    assert m["over_thesis"] == pytest.approx(3000 / 4519)
    assert s["methods"]["cma-es"]["evaluations"]["sd"] == 0.0
    table = bench.format_table(s)
    assert "| senmp | 3/4 | 3,000 ± 2,646 | 2,000 |" in table
    assert "4,519 ± 1,911" in table and "0.66" in table


def test_writer_files(tmp_path):
    with bench.ResultWriter(tmp_path / "out") as writer:
        for r in records():
            writer.add(r)
        s = bench.summarise(records(), bench.PRESETS["dpv"])
        writer.finish(records(), s, {"note": 1})
    assert not bench.DirectoryLock._held  # the directory is given up with the writer
    rows = (tmp_path / "out/runs.csv").read_text().splitlines()
    assert rows[0].split(",")[:4] == ["preset", "method", "seed", "solved"]
    assert len(rows) == 6
    doc = json.loads((tmp_path / "out/summary.json").read_text())
    assert doc["summary"]["methods"]["senmp"]["solved"] == 3 and len(doc["runs"]) == 5


def test_presets_are_the_thesis_experiments():
    p = bench.PRESETS
    examples = ROOT / "examples/thesis"
    assert p["dpnv"].config(examples).senmp.normalizefeedback
    assert not p["dpnv-nophi"].config(examples).senmp.normalizefeedback
    assert p["dpv-track1.2"].config(examples).system.tracklimit == 1.2
    assert p["dpnv-gruau"].config(examples).system.protocol == "gruau"
    assert p["dpv"].thesis == (4519, 1911) and p["dpnv"].thesis[0] == 5946
    assert p["dpnv-nophi"].thesis[0] == 21552


def test_run_benchmark_small(tmp_path):
    pytest.importorskip("cma")
    out = tmp_path / "dpv"
    s = bench.run_benchmark(bench.PRESETS["dpv"], runs=2, epochs=3, peers=["cma"],
                            peer_options=bench.PeerOptions(runs=1, max_evaluations=60),
                            out=out)
    m = s["methods"]
    assert m["senmp"]["runs"] == 2 and m["cma-es"]["runs"] == 1
    doc = json.loads((out / "summary.json").read_text())
    for r in doc["runs"]:
        if r["method"] == "senmp" and not r["solved"]:
            assert r["evaluations"] == 3 * 48 and r["generations"] == 3
        if r["method"] == "cma-es" and not r["solved"]:
            assert r["evaluations"] >= 60
    assert (out / "table.md").exists()


def test_cli_errors_are_one_line(capsys):
    assert main(["bench", "double-pole", "--preset", "nope", "--no-save"]) != 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unknown preset 'nope'" in err[0]
    assert main(["bench", "double-pole", "--peers", "ga", "--no-save"]) != 0
    assert "unknown peer 'ga'" in capsys.readouterr().err


def _fake_evaluate(calls):
    def fake(self, batch, generation):
        calls.append(batch.w.shape[0])
        size = batch.w.shape[0]
        return Evaluation(np.arange(size, dtype=float), np.zeros(size, bool), {}), None
    return fake


@pytest.mark.parametrize("budget", [7, 500, 601])
def test_neat_stops_at_the_evaluation_budget(monkeypatch, budget):
    neat_peer = pytest.importorskip("senmp.bench.neat_peer")
    calls: list[int] = []
    monkeypatch.setattr(SeededTask, "evaluate", _fake_evaluate(calls))
    r = neat_peer.run_neat(load_config(DPV), 1, "dpv", max_evaluations=budget, pop_size=150)
    assert r["evaluations"] == sum(calls) == budget  # never more, and the budget is used
    assert r["generations"] == len(calls) == -(-budget // 150)


@pytest.mark.parametrize("budget", [5, 101])
def test_cma_stops_at_the_evaluation_budget(monkeypatch, budget):
    cma_peer = pytest.importorskip("senmp.bench.cma_peer")
    calls: list[int] = []
    monkeypatch.setattr(SeededTask, "evaluate", _fake_evaluate(calls))
    r = cma_peer.run_cma(load_config(DPV), 1, max_evaluations=budget, hidden=1)
    assert r["evaluations"] == sum(calls) == budget
    assert all(c == calls[0] for c in calls[:-1]) and calls[-1] <= calls[0]


# -- the literature presets and the CoSyNE peer ------------------------------------------------


def test_literature_presets_load_their_files_and_variants():
    examples = bench.default_examples()
    dpnv = bench.PRESETS["literature-dpnv"].config(examples).system
    assert (dpnv.protocol, dpnv.force, dpnv.nonmarkov) == ("literature", "continuous", True)
    assert dpnv.starttheta1 is None and dpnv.solutiontest == "generalisation"
    cosyne = bench.PRESETS["literature-dpnv-cosyne"].config(examples).system
    # the CoSyNE code's 4.0156035 degrees (0.0701 rad), NEAT's 0.07 rad to the fourth digit
    assert cosyne.starttheta1 == pytest.approx(4.0156035 * 0.0174532, rel=1e-12)
    assert cosyne.solutiontest == "long"
    assert cosyne.minforce == 10.0 / 256.0
    dpv = bench.PRESETS["literature-dpv"].config(examples)
    assert dpv.system.protocol == "literature" and not dpv.system.nonmarkov
    assert dpv.senmp.selection == "boltzmann"
    for name in ("dpv", "dpnv", "dpv-gruau", "dpnv-gruau"):  # the thesis presets keep bang-bang
        assert bench.PRESETS[name].config(examples).system.force == "bangbang"


def test_published_rows_in_the_table():
    preset = bench.PRESETS["literature-dpnv"]
    records = [bench.RunRecord("literature-dpnv", "senmp", 1, True, 3000, 100, 1.0, 24, 0.2)]
    table = bench.format_table(bench.summarise(records, preset))
    assert "published: NEAT, P = 1,000 (Stanley & Miikkulainen 2002, Table 2) | – | 33,184" in table
    assert "CoSyNE (its own test) (Gomez, Schmidhuber & Miikkulainen 2008, Table 4) | – | 3,416" \
        in table


def test_cosyne_permutation_marks_spare_the_best():
    from senmp.bench.cosyne_peer import permutation_marks

    rng = np.random.default_rng(0)
    f = np.array([0.0, 0.5, 1.0, 0.25])
    marks = np.array([permutation_marks(f, 8, rng) for _ in range(4000)])
    assert not marks[:, 2].any()  # the best network is never broken up
    assert marks[:, 0].all()  # the worst always
    want = 1.0 - 0.5 ** (1 / 8)
    assert marks[:, 1].mean() == pytest.approx(want, abs=0.03)
    assert permutation_marks(np.ones(3), 8, rng).all()


def test_cosyne_generation_permutes_within_subpopulations():
    from senmp.bench.cosyne_peer import cosyne_generation

    rng = np.random.default_rng(1)
    P = rng.normal(size=(8, 5))
    f = np.arange(8.0)
    new = cosyne_generation(P, f, rng)
    assert new.shape == P.shape
    survivors = P[np.argsort(-f)[:6]]
    np.testing.assert_array_equal(new[0], P[7])  # the best row intact
    for i in range(5):  # each weight's subpopulation: the survivors' values, permuted
        assert sorted(new[:6, i]) == sorted(survivors[:, i])


def test_cosyne_run_counts_within_its_budget():
    from senmp.bench.cosyne_peer import run_cosyne

    config = bench.PRESETS["literature-dpv"].config(bench.default_examples())
    result = run_cosyne(config, 1, max_evaluations=50, subpopulation=20)
    assert result["evaluations"] <= 50 and result["generations"] == 3
    again = run_cosyne(config, 1, max_evaluations=50, subpopulation=20)
    assert again["best_fitness"] == result["best_fitness"]


def test_cma_linear_network_has_no_bias_and_no_recurrence():
    from senmp.bench.cma_peer import batch_from_vectors, linear_vectors

    x = np.arange(12.0).reshape(2, 6) + 1.0
    batch = batch_from_vectors(linear_vectors(x, 6), 6, 0)
    np.testing.assert_array_equal(batch.w[:, 0, :6], x)
    assert np.all(batch.w[:, 0, 6:] == 0) and np.all(batch.bias_gain[:, 0] == 0)
    assert bench.PRESETS["literature-dpv"].cma_linear
    assert not bench.PRESETS["literature-dpnv"].cma_linear
