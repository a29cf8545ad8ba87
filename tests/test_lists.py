"""Lists in arguments and in messages: an empty item of a comma list on the command line is
refused (never skipped), and a message that lists what is allowed stays one short line."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest

import senmp
from senmp.cli import main
from senmp.config import loads_config
from senmp.config.schema import comma_items, listing
from senmp.errors import ConfigError, SenmpError

ROOT = Path(__file__).resolve().parents[1]
XOR = ROOT / "examples/thesis/xor.xml"

EMPTY_ITEMS = [
    ["plot", "D", "--generations", ",5,"],
    ["plot", "D", "--generations", "5,,10"],
    ["report", "D", "--generations", "5,"],
    ["plot", "D", "--format", "png,,svg"],
    ["analysis", "population", "--values", "2,,4"],
    ["analysis", "normalisation", "--systems", "dpv,"],
    ["analysis", "plasticity", "--experiments", "1,,3"],
    ["analysis", "plasticity", "--experiments", ""],
    ["bench", "double-pole", "--preset", "dpv,", "--no-save"],
    ["bench", "double-pole", "--peers", "cma,,neat", "--no-save"],
    ["bench", "gymnasium", "--env", "CartPole-v1", "--peers", "cma,", "--no-save"],
    ["bench", "ablation", "--lever", "elite=1//crossover=0.5", "--no-save"],
    ["sweep", str(XOR), "--vary", "configs=12,,24"],
    ["sweep", str(XOR), "--vary", "layer1.size=2,"],
    ["ros-bridge", "D", "--ranges", "/sonar0,,/sonar2", "--cmd-vel", "/cmd_vel"],
]


def _exit_code(argv: list[str]) -> int | str | None:
    try:
        return main(argv)
    except SystemExit as exc:  # argparse: its usage, then one error line
        return exc.code


@pytest.mark.parametrize("argv", EMPTY_ITEMS, ids=[" ".join(a[:1] + a[2:4]) for a in EMPTY_ITEMS])
def test_an_empty_item_of_a_comma_list_is_refused(capsys, tmp_path, argv):
    argv = [str(tmp_path / "D") if a == "D" else a for a in argv]
    assert _exit_code(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert "empty" in err[-1] and "Traceback" not in "".join(err)
    assert len(err) == 1 or err[-1].startswith(f"senmp {argv[0]}")


@pytest.mark.parametrize("seeds", ["1,,2", "1,2,", ",1"])
def test_an_empty_seed_is_refused(capsys, seeds):
    assert main(["sweep", str(XOR), "--seeds", seeds]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_comma_items():
    assert comma_items(" 100, 300 ,600") == ["100", "300", "600"]
    for text in ("", " ", ",", "1,", ",1", "1,,2", "1, ,2"):
        with pytest.raises(SenmpError):
            comma_items(text, "--x")
    with pytest.raises(SenmpError, match="item 2 of 3 is empty .*slashes"):
        comma_items("a=1//b=2", "--lever", sep="/")


def test_a_long_list_is_cut_to_its_first_items_its_last_and_its_count():
    ids = [f"'{i}'" for i in range(20_000)]
    assert listing(ids) == "'0', '1', '2', '3', '4', …, '19999' (20000 in all)"
    assert listing(ids[:6]) == ", ".join(ids[:6])


def test_a_connection_to_an_unknown_layer_among_20000_is_one_short_line():
    hidden = "\n".join(f"<layer id='{i}' size='1' function='linear' time='1'/>"
                       for i in range(2, 20_000))
    text = f"""<controller epochs='10'><xorsystem/><senmp configs='24'>
<neuralnetwork format='1' biasnodes='0'>
<layer id='0' size='2' type='input' function='linear' time='0'/>
<layer id='1' size='1' type='output' function='threshold' time='2'/>
{hidden}
<connection from='0' to='nope' function='forward' time='1'/>
<interval id='forward' begin='0' end='4'/><interval id='recurrent' begin='5' end='5'/>
</neuralnetwork></senmp></controller>"""
    with pytest.raises(ConfigError) as info:
        loads_config(text, "many.xml")
    msg = str(info.value)
    assert info.value.attribute == "to" and len(msg.splitlines()) == 1 and len(msg) < 300
    assert "'0', '1'" in msg and "'19999' (20000 in all)" in msg


def test_varying_the_size_of_an_unknown_layer_among_many_is_one_short_line():
    from senmp.run.sweep import variants

    config = senmp.load_config(XOR)
    layer = config.network.layers[1]
    many = config.network.layers + tuple(replace(layer, id=f"h{i}") for i in range(20_000))
    config = config.with_senmp(network=replace(config.network, layers=many))
    with pytest.raises(SenmpError) as info:
        variants(config, "layernope.size=2,3")
    msg = str(info.value)
    assert len(msg) < 300 and "(20003 in all)" in msg


def test_twenty_thousand_unrecognized_arguments_are_one_short_line(capsys):
    assert _exit_code(["validate", str(XOR), *map(str, range(20_000))]) == 2
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert len(last) < 300 and "'19999' (20000 in all)" in last
