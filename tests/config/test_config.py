"""The thesis XML format: all four files load, round-trip, and every bad input has its line."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from senmp.config import config_to_xml, load_config, loads_config
from senmp.errors import ConfigError
from senmp.tasks.double_pole.spec import DoublePoleSystemConfig
from senmp.tasks.navigation.spec import RobotServerConfig
from senmp.tasks.xor import XorSystemConfig

ROOT = Path(__file__).resolve().parents[2]
XOR = (ROOT / "examples/thesis/xor.xml").read_text()


def test_thesis_copies_are_byte_for_byte():
    shared = ROOT.parent / "shared" / "thesis" / "xml"
    if not shared.exists():
        pytest.skip("shared/ thesis files are not beside this checkout")
    for stem in ("xor", "dpv", "dpnv", "navigation"):
        assert (ROOT / f"examples/thesis/{stem}.xml").read_bytes() == \
            (shared / f"{stem}.xml").read_bytes()


@pytest.mark.parametrize("stem", ["xor", "dpv", "dpnv", "navigation"])
def test_thesis_files_load_and_round_trip(thesis_file, stem):
    config = load_config(thesis_file(stem))
    assert loads_config(config_to_xml(config)) == config


def test_values_of_the_thesis_files(thesis_file):
    xor = load_config(thesis_file("xor"))
    assert isinstance(xor.system, XorSystemConfig)
    assert (xor.epochs, xor.senmp.configs, xor.senmp.offsetsigma) == (1000, 24, 0.05)
    assert xor.system.mseenabled and not xor.system.enabletau and xor.system.mse == 0.1
    assert xor.senmp.lambda_ == 0.01 and xor.senmp.method == "factoredsampling"
    assert [la.function for la in xor.network.layers] == ["linear", "threshold", "threshold"]
    dpnv = load_config(thesis_file("dpnv"))
    assert isinstance(dpnv.system, DoublePoleSystemConfig)
    assert dpnv.system.nonmarkov and dpnv.system.tracklimit == 2.4
    assert dpnv.system.protocol == "thesis" and dpnv.senmp.normalizefeedback
    c = dpnv.network.connections[0]
    assert (c.source, c.targets, c.functions, c.times) == \
        ("0", ("1", "2"), ("forward", "recurrent"), (1, 5))
    nav = load_config(thesis_file("navigation"))
    assert isinstance(nav.system, RobotServerConfig)
    assert nav.system.collisionpenalty == 0.2 and nav.system.world is None
    assert nav.network.biasnodes == 2 and not nav.senmp.resetactionpotential


def _error(text: str) -> ConfigError:
    with pytest.raises(ConfigError) as info:
        loads_config(text, "exp.xml")
    return info.value


def _line_of(text: str, needle: str) -> int:
    return next(i for i, line in enumerate(text.splitlines(), 1) if needle in line)


BAD = [
    # (what, replace this, with this, attribute, message part, line marker)
    ("malformed", "</senmp>", "</senmpx>", None, "malformed XML", "</senmpx>"),
    ("unknown element", "<interval id='forward'", "<foo/><interval id='forward'", None,
     "unknown element", "<foo/>"),
    ("unknown attribute", "configs='24'", "configs='24' colour='red'", "colour",
     "unknown attribute", "colour"),
    ("wrong type bool", "locksigma='false'", "locksigma='maybe'", "locksigma",
     "not a boolean", "locksigma"),
    ("wrong type int", "configs='24'", "configs='many'", "configs", "not an integer", "configs"),
    ("negative population", "configs='24'", "configs='-4'", "configs", "too small", "configs"),
    ("zero layer size", "size='2' function='threshold'", "size='0' function='threshold'",
     "size", "too small", "size='0'"),
    ("missing layer", "from='1' to='2'", "from='1' to='7'", "to", "no layer with id '7'",
     "to='7'"),
    ("mismatched lists", "from='0' to='1' function='forward' time='1'",
     "from='0' to='1' function='forward' time='1,3'", "time", "2 slot(s) for 1 function",
     "time='1,3'"),
    ("slot outside", "from='1' to='2' function='forward' time='3'",
     "from='1' to='2' function='forward' time='9'", "time", "outside the forward interval",
     "time='9'"),
    ("layer slot outside", "function='threshold' time='4'", "function='threshold' time='7'",
     "time", "outside the forward interval", "time='7'"),
    ("unknown function", "function='threshold' time='2'", "function='relu' time='2'",
     "function", "not a known value", "relu"),
    ("negative sigma", "offsetsigma='0.050'", "offsetsigma='-1'", "offsetsigma", "too small",
     "offsetsigma"),
    ("bad method", "configs='24'", "configs='24' method='pso'", "method", "not a known value",
     "method"),
    ("not finite", "mse='0.1'", "mse='nan'", "mse", "not a finite number", "mse="),
]


@pytest.mark.parametrize("what,old,new,attribute,message,marker", BAD, ids=[b[0] for b in BAD])
def test_bad_input_names_file_line_and_attribute(what, old, new, attribute, message, marker):
    assert old in XOR
    text = XOR.replace(old, new, 1)
    err = _error(text)
    assert err.path == "exp.xml"
    assert err.line == _line_of(text, marker)
    assert err.attribute == attribute
    assert message in str(err)
    first = str(err).splitlines()
    assert len(first) == 1
    if attribute:
        assert str(err).startswith(f"exp.xml:{err.line}: attribute '{attribute}' of <")
        assert "(" in str(err) and str(err).endswith(")")


def test_attribute_on_a_continuation_line_is_located():
    # thesis files spread attributes over many lines: the error names the attribute's own line
    text = XOR.replace("normalizetau='false'", "normalizetau='no'")
    err = _error(text)
    assert err.line == _line_of(text, "normalizetau") and err.line > 8


def test_entity_tricks_are_refused():
    bomb = ("<?xml version='1.0'?><!DOCTYPE lolz [<!ENTITY lol 'lol'>"
            "<!ENTITY lol2 '&lol;&lol;&lol;'>]><controller epochs='&lol2;'/>")
    err = _error(bomb)
    assert "refused XML construct" in str(err)
    ext = ("<?xml version='1.0'?><!DOCTYPE x [<!ENTITY e SYSTEM 'file:///etc/passwd'>]>"
           "<controller epochs='1'>&e;</controller>")
    assert "refused" in str(_error(ext))


def test_network_shape_must_fit_the_system():
    text = XOR.replace("size='2' type='input'", "size='3' type='input'")
    err = _error(text)
    assert err.attribute == "size" and "feeds 2 sensory inputs" in str(err)


def test_slot_shared_by_layer_and_connection_is_refused():
    text = XOR.replace("from='0' to='1' function='forward' time='1'",
                       "from='0' to='1' function='forward' time='2'")
    assert "already used by layer" in str(_error(text))


def test_extensions_have_defaults_and_are_checked():
    text = XOR.replace("configs='24'", "configs='24' lambda='0.02' seed='7' method='ea'")
    c = loads_config(text)
    assert (c.senmp.lambda_, c.senmp.seed, c.senmp.method) == (0.02, 7, "ea")
    assert "too small" in str(_error(XOR.replace("configs='24'", "configs='24' lambda='0'")))


@pytest.mark.parametrize("args", [["validate"], ["run", "--quiet", "--epochs", "1"]])
def test_cli_prints_one_line_and_exits_2(tmp_path, args):
    bad = tmp_path / "bad.xml"
    bad.write_text(XOR.replace("configs='24'", "configs='-4'"))
    proc = subprocess.run([sys.executable, "-m", "senmp.cli", *args, str(bad),
                           *(["--out", str(tmp_path / "r")] if "run" in args else [])],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stdout == ""
    lines = proc.stderr.strip().splitlines()
    assert all(line.startswith("senmp: ") for line in lines)  # every error line
    lines = [line.removeprefix("senmp: ") for line in lines]
    assert lines == [f"{bad}:{_line_of(bad.read_text(), 'configs')}: attribute 'configs' of "
                     f"<senmp>: -4 is too small (allowed: an integer >= 2 and <= 10000000)"]


def test_cli_missing_file(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "senmp.cli", "validate",
                           str(tmp_path / "none.xml")], capture_output=True, text=True)
    assert proc.returncode == 2 and "cannot read file" in proc.stderr
    assert "Traceback" not in proc.stderr
