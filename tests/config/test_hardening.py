"""Configuration input that must be refused with one short line, and text that must round-trip.

Bounds that keep the arithmetic finite and the arrays allocatable (docs/decisions.md,
"Bounds of the configuration"), plain ASCII numbers, attribute checking in linear time,
a bounded file read, and exact round trips of text attributes through ``config_to_xml``.
"""

from __future__ import annotations

import os
import threading
import time
from pathlib import Path
from xml.sax.saxutils import quoteattr

import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from senmp.config import config_to_xml, load_config, loads_config
from senmp.config.xmltree import MAX_FILE_BYTES
from senmp.errors import ConfigError

ROOT = Path(__file__).resolve().parents[2]
THESIS = ROOT / "examples/thesis"
XOR = (THESIS / "xor.xml").read_text()
DPV = (THESIS / "dpv.xml").read_text()
NAV = (THESIS / "navigation.xml").read_text()


def _error(text: str) -> ConfigError:
    with pytest.raises(ConfigError) as info:
        loads_config(text, "exp.xml")
    return info.value


def _line_of(text: str, needle: str) -> int:
    return next(i for i, line in enumerate(text.splitlines(), 1) if needle in line)


# -- values that cannot give finite arithmetic or allocatable arrays ----------------------------

OUT_OF_BOUNDS = [
    # (file text, old, new, attribute, bound named in the message)
    (DPV, "polelength='1'", "polelength='1e-10'", "polelength", ">= 0.05 and <= 10"),
    (DPV, "polelength='1'", "polelength='1e6'", "polelength", ">= 0.05 and <= 10"),
    (DPV, "polelength='1'", "polelength='1' tracklimit='0.001'", "tracklimit", ">= 0.1"),
    (DPV, "polelength='1'", "polelength='1' tracklimit='1e300'", "tracklimit", "<= 100"),
    (DPV, "time='100000'", "time='1000000000'", "time", "<= 10000000"),
    (XOR, "offsetradius='0'", "offsetradius='1e200'", "offsetradius", "<= 1000"),
    (XOR, "offsetsigma='0.050'", "offsetsigma='1e300'", "offsetsigma", "<= 1000"),
    (XOR, "configs='24'", "configs='24' lambda='1e200'", "lambda", ">= 1e-12 and <= 1"),
    (XOR, "configs='24'", "configs='24' lambda='5e-324'", "lambda", ">= 1e-12 and <= 1"),
    (XOR, "configs='24'", "configs='24' method='cmaes' cmasigma='1e308'", "cmasigma",
     ">= 1e-06 and <= 1000000"),
    (XOR, "configs='24'", "configs='24' method='cmaes' cmasigma='5e-324'", "cmasigma",
     ">= 1e-06 and <= 1000000"),
    (XOR, "configs='24'", "configs='24' normalizationradius='1e300'", "normalizationradius",
     "<= 1000"),
    (XOR, "configs='24'", "configs='1000000000'", "configs", "<= 10000000"),
    (XOR, "epochs='1000'", "epochs='100000000000'", "epochs", "<= 10000000"),
    (XOR, "biasnodes='0'", "biasnodes='1000000'", "biasnodes", "<= 100000"),
    (XOR, "size='2' function", "size='1000000' function", "size", "<= 100000"),
    (NAV, "maxspeed='200'", "maxspeed='1e300'", "maxspeed", "<= 1000"),
    (NAV, "time='200'", "time='1000000000'", "time", "<= 100000"),
]


@pytest.mark.parametrize("text,old,new,attribute,bound", OUT_OF_BOUNDS,
                         ids=[f"{o[3]}={o[2].split('=')[-1]}" for o in OUT_OF_BOUNDS])
def test_values_beyond_finite_arithmetic_are_refused(text, old, new, attribute, bound):
    assert old in text
    bad = text.replace(old, new, 1)
    err = _error(bad)
    assert err.attribute == attribute and err.line == _line_of(
        bad, next(p for p in new.split() if p.startswith(f"{attribute}=")))
    assert bound in str(err) and len(str(err).splitlines()) == 1


def test_the_thesis_files_stay_valid():
    for stem in ("xor", "dpv", "dpnv", "navigation"):
        load_config(THESIS / f"{stem}.xml")


def test_the_cmaes_and_benchmark_examples_stay_valid():
    files = [*sorted((ROOT / "examples/cmaes").glob("*.xml")),
             *sorted((ROOT / "examples/benchmark").glob("*.xml"))]
    assert len(files) >= 3
    for path in files:
        load_config(path)


@pytest.mark.parametrize("change,expect", [
    ((DPV, "configs='48'", "configs='2000000'"), "configs"),  # many small networks
    ((XOR, "size='2' function", "size='20000' function"), "configs"),  # one huge layer
])
def test_arrays_too_large_to_allocate_are_refused_at_validation(change, expect):
    text, old, new = change
    bad = text.replace(old, new, 1)
    err = _error(bad)
    msg = str(err)
    assert err.attribute == expect and err.line == _line_of(bad, "configs=")
    assert "GiB" in msg and "weight matrices" in msg and "at most 4 GiB" in msg
    assert len(msg.splitlines()) == 1


def test_node_logs_count_toward_the_memory_bound():
    nav = NAV.replace("time='200'", "time='100000'")
    assert loads_config(nav).system.time == 100_000  # no logs kept: a few MiB
    both = (nav.replace("enablenodeoutputlog='false'", "enablenodeoutputlog='true'")
            .replace("enablenodeactionpotentiallog='false'", "enablenodeactionpotentiallog='true'"))
    err = _error(both)  # 2 logs x 48 x 100,000 x 73 float64 = 5.2 GiB
    assert "node logs 5.22 GiB" in str(err)


def test_largest_allowed_ensemble_just_fits():
    # 24 networks of 2 + 1500 + 1 neurons: weight matrices 2 x 24 x 1503^2 x 8 B = 0.81 GiB
    ok = XOR.replace("size='2' function='threshold'", "size='1500' function='threshold'", 1)
    assert loads_config(ok).network.layers[1].size == 1500


# -- plain ASCII numbers, short one-line messages -----------------------------------------------

@pytest.mark.parametrize("value", ["١٠", "1_000", "٣", "１２", " 1 2", "0x10", "1e3", "+"])
def test_integers_are_plain_ascii_decimals(value):
    err = _error(XOR.replace("configs='24'", f"configs='{value}'"))
    assert "not an integer" in str(err)


@pytest.mark.parametrize("value", ["1_0", "١", "infinity", "-inf", "nan", "0x1p3", "1e", "."])
def test_numbers_are_plain_ascii_decimals(value):
    err = _error(XOR.replace("offsetsigma='0.050'", f"offsetsigma='{value}'"))
    assert "not a number" in str(err) or "not a finite number" in str(err)


@pytest.mark.parametrize("value", ["+24", " 24 ", "0024", "-0"])
def test_plain_integers_with_sign_and_spaces_still_load(value):
    if value == "-0":
        assert "too small" in str(_error(XOR.replace("configs='24'", f"configs='{value}'")))
        return
    assert loads_config(XOR.replace("configs='24'", f"configs='{value}'")).senmp.configs == 24


@pytest.mark.parametrize("value", ["9" * 5000, "1" + "0" * 40, "x" * 5000, "1e" + "9" * 5000,
                                   "9" * 400 + ".5"])
def test_long_values_give_a_short_message(value):
    for old, attr in (("configs='24'", "configs"), ("offsetsigma='0.050'", "offsetsigma"),
                      ("locksigma='false'", "locksigma")):
        msg = str(_error(XOR.replace(old, f"{attr}='{value}'")))
        assert len(msg) < 200 and len(msg.splitlines()) == 1
        assert "…" in msg or len(value) < 100


def test_unknown_long_attribute_name_gives_a_short_message():
    name = "a" * 5000
    msg = str(_error(XOR.replace("configs='24'", f"configs='24' {name}='1'")))
    assert len(msg) < 600 and "…" in msg


@pytest.mark.parametrize("value", ["a&#10;b", "a&#13;b", "a&#9;b", "a&#x2028;b", "a&#x85;b"])
def test_error_lines_stay_one_line(value):
    msg = str(_error(XOR.replace("locksigma='false'", f"locksigma='{value}'")))
    assert len(msg.splitlines()) == 1 and "\\" in msg


# -- attribute checking is linear -------------------------------------------------------------

def _many_attributes(count: int) -> str:
    attrs = "\n".join(f"  a{i}='{i}'" for i in range(count))
    return f"<controller epochs='1'\n{attrs}>\n</controller>\n"


def _rejection_seconds(text: str) -> float:
    best = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        err = _error(text)
        best = min(best, time.perf_counter() - t0)
        assert err.attribute == "a0" and err.line == 2
    return best


def test_many_attributes_are_rejected_in_linear_time(monkeypatch):
    """One pass over the tag: each attribute is matched once, each match starting where the
    previous one ended (the quadratic version searched the whole tag for every attribute,
    55 s for 20,000). The wall-time bound is a guard with a wide margin, not a target."""
    from senmp.config import xmltree

    calls: list[int] = []
    pattern = xmltree._ATTRIBUTE

    class Counting:
        def match(self, raw: bytes, pos: int):
            calls.append(pos)
            return pattern.match(raw, pos)

    monkeypatch.setattr(xmltree, "_ATTRIBUTE", Counting())
    large = _many_attributes(20_000)
    assert _rejection_seconds(large) < 5.0
    per_parse = calls[: len(calls) // 3]
    assert len(per_parse) == 20_001  # epochs and a0 … a19999, once each
    assert all(a < b for a, b in zip(per_parse, per_parse[1:], strict=False))


def test_attribute_lines_in_a_long_tag():
    text = _many_attributes(500).replace("a499='499'", "a499='499' epochs='x'")
    text = text.replace("<controller epochs='1'\n", "<controller\n")
    err = _error(text)
    assert err.attribute == "a0" and err.line == 2
    ok = "<controller\n a='>'\n  b='&gt;'\n\n   epochs='x'>\n</controller>"
    assert _error(ok).line == 2  # unknown 'a' first, on its own line; '>' inside a value
    assert _error(ok.replace(" a='>'\n  b='&gt;'\n", "\n\n")).line == 5


# -- reading the file -------------------------------------------------------------------------

def test_dev_zero_is_refused_without_reading_it():
    t0 = time.perf_counter()
    with pytest.raises(ConfigError) as info:
        load_config("/dev/zero")
    assert time.perf_counter() - t0 < 1.0
    assert "not a regular file" in str(info.value) and str(info.value).startswith("/dev/zero")


def test_missing_directory_and_unreadable_files(tmp_path):
    for path, part in ((tmp_path / "none.xml", "No such file"), (tmp_path, "a directory")):
        with pytest.raises(ConfigError) as info:
            load_config(path)
        msg = str(info.value)
        assert msg.startswith(str(path)) and part in msg and len(msg.splitlines()) == 1
    with pytest.raises(ConfigError, match="a device or socket, not a regular file"):
        load_config("/dev/null")
    if os.geteuid() != 0:
        locked = tmp_path / "locked.xml"
        locked.write_text(XOR)
        locked.chmod(0)
        with pytest.raises(ConfigError, match="Permission denied"):
            load_config(locked)


def test_a_pipe_is_read_within_the_limit(tmp_path):
    fifo = tmp_path / "pipe.xml"
    os.mkfifo(fifo)

    def write(data: bytes) -> None:
        try:
            with open(fifo, "wb") as fh:
                fh.write(data)
        except BrokenPipeError:  # the reader stopped at the limit
            pass

    for data, ok in ((XOR.encode(), True), (b" " * (MAX_FILE_BYTES + 4096), False)):
        writer = threading.Thread(target=write, args=(data,))
        writer.start()
        if ok:
            assert load_config(fifo).senmp.configs == 24
        else:
            with pytest.raises(ConfigError, match="larger than 16 MiB"):
                load_config(fifo)
        writer.join(timeout=10)


def test_files_over_the_size_limit_are_refused(tmp_path):
    big = tmp_path / "big.xml"
    with open(big, "wb") as fh:
        fh.write(XOR.encode())
        fh.write(b" " * (MAX_FILE_BYTES + 1 - len(XOR)))
    with pytest.raises(ConfigError, match="larger than 16 MiB"):
        load_config(big)
    with pytest.raises(ConfigError, match="larger than 16 MiB"):
        loads_config(big.read_bytes())


# -- text attributes round-trip exactly --------------------------------------------------------

def _with_layer_id(text: str, new: str) -> str:
    """xor.xml with hidden layer '1' renamed ``new`` (written as an escaped attribute)."""
    q = quoteattr(new, {"\t": "&#9;", "\n": "&#10;", "\r": "&#13;"})
    return (text.replace("id='1' size", f"id={q} size")
            .replace("from='0' to='1'", f"from='0' to={q}")
            .replace("from='1' to='2'", f"from={q} to='2'"))


@pytest.mark.parametrize("new", ["h'1", 'h"1', "h'\"&<>1", "é→𝛌", "a b", "&amp;"])
def test_quotes_in_text_attributes_round_trip(new):
    config = loads_config(_with_layer_id(XOR, new))
    assert config.network.layers[1].id == new
    assert loads_config(config_to_xml(config)) == config
    nav = loads_config(NAV.replace("sonarcount='7'", f"sonarcount='7' world={quoteattr(new)}"))
    assert nav.system.world == new and loads_config(config_to_xml(nav)) == nav


@pytest.mark.parametrize("new", ["a\tb", "a\nb", " a", "a ", "a\x85b", "\u2028"])
def test_text_that_cannot_round_trip_is_refused(new):
    err = _error(_with_layer_id(XOR, new))
    assert err.attribute == "id" and len(str(err).splitlines()) == 1
    assert "control character" in str(err) or "whitespace" in str(err)


TEXT = st.text(st.sampled_from(list("ab'\"&<>;,\t\n\r é€𝛌\x85\xa0#")) | st.characters(
    exclude_categories=("Cs",), exclude_characters="\x00"), min_size=1, max_size=12)


def _xml_char(c: str) -> bool:
    o = ord(c)
    return o in (9, 10, 13) or 0x20 <= o <= 0xD7FF or 0xE000 <= o <= 0xFFFD or o >= 0x10000


@settings(max_examples=300, deadline=None)
@given(TEXT)
def test_any_text_that_loads_round_trips_exactly(new):
    assume(all(_xml_char(c) for c in new))  # else no XML file can hold it
    assume(new not in ("0", "2"))  # the ids of the other two layers
    nav_text = NAV.replace("sonarcount='7'", "sonarcount='7' world="
                           + quoteattr(new, {"\t": "&#9;", "\n": "&#10;", "\r": "&#13;"}))
    for text in (_with_layer_id(XOR, new), nav_text):
        try:
            config = loads_config(text)
        except ConfigError as exc:
            assert len(str(exc).splitlines()) == 1
            assert new != new.strip() or any(c in new for c in ",") or any(
                ord(c) < 32 or 0x7F <= ord(c) <= 0x9F for c in new), str(exc)
            continue
        again = loads_config(config_to_xml(config))
        assert again == config
        if text is nav_text:
            assert config.system.world == new
        else:
            assert config.network.layers[1].id == new
