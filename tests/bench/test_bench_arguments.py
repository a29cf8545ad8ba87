"""Arguments of `senmp bench` that a library would assert on are refused when parsed."""

from __future__ import annotations

import pytest

from senmp.cli import build_parser

COMMANDS = [["bench", "double-pole"], ["bench", "gymnasium", "--env", "CartPole-v1"]]


@pytest.mark.parametrize("command", COMMANDS, ids=lambda c: c[1])
@pytest.mark.parametrize("value", ["1e308", "5e-324", "inf", "0", "-1"])
def test_a_cma_step_size_pycma_cannot_take_is_refused(capsys, command, value):
    with pytest.raises(SystemExit) as info:
        build_parser().parse_args([*command, "--cma-sigma0", value])
    assert info.value.code == 2
    assert ">= 1e-06 and <= 1000000" in capsys.readouterr().err.splitlines()[-1]


@pytest.mark.parametrize("command", COMMANDS, ids=lambda c: c[1])
def test_cma_step_sizes_within_the_range_are_taken(command):
    for value in ("1e-6", "0.5", "1e6"):
        assert build_parser().parse_args([*command, "--cma-sigma0", value]).cma_sigma0 == \
            float(value)
