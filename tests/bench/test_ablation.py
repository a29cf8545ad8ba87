"""``senmp bench ablation`` and the generalisation score of a solution."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from senmp.bench import double_pole as bench
from senmp.bench.ablation import ablation_table, parse_lever, run_ablation
from senmp.cli import main
from senmp.errors import SenmpError
from senmp.run import Run

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples" / "thesis"


def test_the_solutions_score_is_the_one_its_solution_test_gave() -> None:
    """Under NEAT's DPNV test the champion that passed was scored on the 625 starts by the run
    itself; the bench's score of the solution must be that number (same compiled code)."""
    config = bench.PRESETS["literature-dpnv"].config(EXAMPLES)
    run = Run(config, seed=12)
    summary = run.run()
    assert summary["solved"]
    score = bench.solution_generalisation(run, summary)
    size = summary["population_size"]
    index = summary["solved_evaluations"] - (summary["solved_generation"] - 1) * size - 1
    ev = run.task.evaluate(run.final_population, None)
    assert int(np.argmax(ev.fitness)) == index  # the solution is the generation's champion
    assert score == int(ev.extras["generalisation"][index]) >= 200


def test_an_unsolved_run_has_no_score() -> None:
    config = bench.PRESETS["literature-dpv"].config(EXAMPLES).with_epochs(1)
    run = Run(config, seed=1)
    summary = run.run()
    assert not summary["solved"] and bench.solution_generalisation(run, summary) is None


def test_levers_are_checked_as_in_a_file() -> None:
    base = bench.PRESETS["literature-dpnv"].config(EXAMPLES)
    v = parse_lever(base, "configs=16/beta=2")
    assert v.label == "configs=16/beta=2"
    assert (v.config.senmp.configs, v.config.senmp.beta) == (16, 2.0)
    bang = parse_lever(base, "force=bangbang/forcegain=1").config.system
    assert (bang.force, bang.forcegain) == ("bangbang", 1.0)
    assert parse_lever(base, "layer1.size=10").config.network.layers[1].size == 10
    for bad, message in (("nosuch=1", "not an attribute"), ("beta=-1", "beta"),
                         ("force=bangbang", "^--lever force=bangbang: attribute 'forcegain' of "
                          "<doublepolesystem>: a bang-bang force has no gain \\(allowed: "
                          "with force='continuous'\\)$"),
                         ("beta=1,2", "one ATTR=VALUE"), ("beta", "one ATTR=VALUE"),
                         ("elite=48", "elite")):
        with pytest.raises(SenmpError, match=message):
            parse_lever(base, bad)


def test_a_small_ablation_runs_every_variant_on_the_same_seeds(tmp_path) -> None:
    preset = bench.PRESETS["literature-dpv"]
    variants, records = run_ablation(preset, ["selection=proportional"], runs=2, seed0=3,
                                     workers=2, examples=EXAMPLES)
    assert [v.label for v in variants] == ["preset", "selection=proportional"]
    assert [(r.method, r.seed) for r in records] == [
        ("preset", 3), ("preset", 4), ("selection=proportional", 3),
        ("selection=proportional", 4)]
    # a run in the pool is the serial run of the same seed
    serial = bench.run_senmp(preset.config(EXAMPLES), 4)
    assert (records[1].solved, records[1].evaluations) == (serial["solved"],
                                                           serial["evaluations"])
    table = ablation_table(preset, variants, records)
    assert table.count("\n| ") == 3 and "| preset | " in table
    assert main(["bench", "ablation", "--preset", "literature-dpv", "--lever",
                 "configs=12", "--runs", "1", "--epochs", "3", "--out", str(tmp_path),
                 "--quiet"]) == 0
    assert (tmp_path / "literature-dpv" / "table.md").is_file()


def test_the_cosyne_code_variant_keeps_its_budget_and_its_seed() -> None:
    from senmp.bench.cosyne_peer import CodeCoSyNE, run_cosyne

    config = bench.PRESETS["literature-dpnv-cosyne"].config(EXAMPLES)
    a = run_cosyne(config, 3, max_evaluations=300, hidden=3, variant="code")
    b = run_cosyne(config, 3, max_evaluations=300, hidden=3, variant="code")
    assert a["evaluations"] <= 300 and (a["evaluations"], a["best_fitness"]) == (
        b["evaluations"], b["best_fitness"])
    # after the first generation m + m/2 networks a generation: 40, then 60
    assert a["generations"] == 1 + (300 - 40 + 59) // 60
    # the top quarter of every column is never mutated; children are appended
    rng = np.random.default_rng(0)
    c = CodeCoSyNE(5, 8, rng)
    c.networks()
    c.tell(np.arange(8, dtype=np.float64) + 1.0)
    assert c.W.shape == (12, 5) and (c.fit[8:] == 0).all()
    assert np.allclose(np.sort(c.fit[:2], axis=0)[::-1], [[8.0] * 5, [7.0] * 5])


def test_the_feed_forward_cma_network_is_a_plain_one_hidden_layer_net() -> None:
    """The layered step gives tanh(v · tanh(W x)) in one step, no delay (NumPy reference,
    tolerance 1e-12: libm and NumPy's tanh may differ by an ulp)."""
    from senmp.bench.cma_peer import batch_from_vectors, feedforward_vectors
    from senmp.model.dense import tanh_layered_step

    rng = np.random.default_rng(4)
    n_in, hidden = 6, 6
    x = rng.standard_normal((3, hidden * n_in + hidden))
    batch = batch_from_vectors(feedforward_vectors(x, n_in, hidden), n_in, hidden)
    for i in range(3):
        inputs = rng.standard_normal(n_in)
        y, previous = np.zeros(hidden + 1), np.zeros(hidden + 1)
        tanh_layered_step(batch.w[i], batch.bias_gain[i], batch.active[i], previous, y, inputs)
        W = x[i, : hidden * n_in].reshape(hidden, n_in)
        v = x[i, hidden * n_in:]
        h = np.tanh(W @ inputs)
        np.testing.assert_allclose(y[1:], h, rtol=1e-12)
        np.testing.assert_allclose(y[0], np.tanh(v @ h), rtol=1e-12)


def test_a_feed_forward_cma_run_keeps_its_budget() -> None:
    from senmp.bench.cma_peer import run_cma

    config = bench.PRESETS["literature-dpv-cosyne"].config(EXAMPLES)
    r = run_cma(config, 1, max_evaluations=50, feedforward=6)
    assert r["evaluations"] <= 50 and r["network"] == "6-6-1 feed-forward, 42 weights, no bias"
