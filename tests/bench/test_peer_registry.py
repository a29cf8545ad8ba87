"""The built-in bench peers come from the registry and give the figures they gave before it."""

from __future__ import annotations

import pytest

from senmp.bench import double_pole as bench
from senmp.bench.peer import PEERS, PeerOptions, chosen_peers, known, peer_values
from senmp.cli import build_parser, main


def test_the_builtin_peers_are_registered_with_what_the_bench_reads():
    assert {"cma", "neat", "cosyne"} <= set(PEERS.names())
    labels = {n: PEERS.get(n).label for n in ("cma", "neat", "cosyne")}
    assert labels == {"cma": "cma-es", "neat": "neat-python", "cosyne": "cosyne"}
    assert "cosyne" in known("double-pole") and "cosyne" not in known("gymnasium")


def _rows(summary_runs, method):
    return [(r.seed, r.solved, r.evaluations, r.generations, r.best_fitness)
            for r in summary_runs if r.method == method]


@pytest.mark.parametrize(("preset", "peers", "values", "expected"), [
    # the figures of these seeds before the peers were registered objects
    ("literature-dpv", ["cma", "cosyne"], {"cosyne": {"variant": "code"}}, {
        "cma-es": [(1, True, 237, 27, 100000.0), (2, True, 342, 38, 100000.0)],
        "cosyne": [(1, False, 1000, 17, 239.0), (2, False, 1000, 17, 137.0)]}),
    ("dpv", ["neat"], {}, {
        "neat-python": [(1, False, 2000, 14, 1570.0), (2, False, 2000, 14, 317.0)]}),
])
def test_the_registered_peers_give_the_same_figures_on_the_same_seeds(
        monkeypatch, preset, peers, values, expected):
    for module in ("cma", "neat"):
        pytest.importorskip(module)
    budget = 1000 if preset == "literature-dpv" else 2000
    records = []
    monkeypatch.setattr(bench.ResultWriter, "add", lambda self, r: records.append(r))
    bench.run_benchmark(bench.PRESETS[preset], runs=1, epochs=1, peers=peers,
                        peer_options=PeerOptions(runs=2, max_evaluations=budget,
                                                 values=values))
    for method, rows in expected.items():
        assert _rows(records, method) == rows


def test_a_peer_option_is_its_flag_or_peer_option():
    parser = build_parser()
    peers = chosen_peers(["cma", "cosyne"], "double-pole")
    by_flags = peer_values(parser.parse_args(
        ["bench", "double-pole", "--cma-sigma0", "0.5", "--cma-hidden", "4",
         "--cosyne-variant", "code"]), peers, "double-pole")
    by_option = peer_values(parser.parse_args(
        ["bench", "double-pole", "--peer-option", "cma.sigma0=0.5", "--peer-option",
         "cma.hidden=4", "--peer-option", "cosyne.hidden=4", "--peer-option",
         "cosyne.variant=code"]), peers, "double-pole")
    assert by_flags == by_option == {"cma": {"sigma0": 0.5, "hidden": 4},
                                     "cosyne": {"hidden": 4, "variant": "code"}}


@pytest.mark.parametrize(("option", "says"), [
    ("cma.sigma0=1e308", "cma.sigma0=1e308"),
    ("cosyne.variant=other", "one of paper, code"),
    ("neat.pop_size=10", "peer 'neat' is not in --peers"),
    ("cma", "expected NAME.KEY=VALUE"),
])
def test_a_bad_peer_option_is_one_line(capsys, option, says):
    assert main(["bench", "double-pole", "--peers", "cma,cosyne", "--peer-option", option,
                 "--runs", "1", "--no-save"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("senmp: --peer-option ") and says in err, err
