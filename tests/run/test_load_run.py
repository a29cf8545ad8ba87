"""``load_run`` on damaged, partial and odd run directories: a stopped run's unfinished last
generation is left out with a note; any other damage is refused in one line naming the file
(and line) — checked once here for every reader (plot, report, animate, analysis)."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from senmp.config import load_config
from senmp.errors import ConfigError, RunError
from senmp.model.genome import population_sha256
from senmp.run import Run, load_run
from senmp.run.records import ENSEMBLES, FITNESS, GENERATIONS, RECORDS, SUMMARY

THESIS = Path(__file__).resolve().parents[2] / "examples" / "thesis"
GENERATIONS_RUN = 3
NETWORKS = 24  # configs of xor.xml
BLOCK = NETWORKS * 5 * 6 * 8  # bytes of one ensemble of xor.xml (24 networks of 5 neurons)


@pytest.fixture(scope="module")
def finished(tmp_path_factory) -> Path:
    """A finished three-generation XOR run, never changed: tests damage copies of it."""
    out = tmp_path_factory.mktemp("load") / "xor"
    Run(load_config(THESIS / "xor.xml").with_epochs(GENERATIONS_RUN), seed=1, out=out,
        workers=1).run()
    return out


@pytest.fixture
def run_dir(finished, tmp_path) -> Path:
    return Path(shutil.copytree(finished, tmp_path / "copy"))


def refused(path: Path, *words: str) -> str:
    """The one-line RunError of load_run on ``path``, checked to contain ``words``."""
    with pytest.raises(RunError) as info:
        load_run(path)
    message = str(info.value)
    assert "\n" not in message and info.value.exit_code == 2
    for word in words:
        assert word in message, message
    return message


def csv_lines(run_dir: Path) -> list[str]:
    return (run_dir / GENERATIONS).read_text().splitlines(keepends=True)


def test_a_sound_run_loads_whole_without_notes(run_dir) -> None:
    record = load_run(run_dir)
    assert len(record.ensembles) == len(record.fitness) == GENERATIONS_RUN
    assert list(record.generations["generation"]) == [1, 2, 3]
    assert record.notes == [] and record.summary["generations"] == GENERATIONS_RUN
    assert record.finite_networks().all()


# -- the path ---------------------------------------------------------------------------------
def test_a_missing_path_is_said_not_to_exist(tmp_path) -> None:
    refused(tmp_path / "nonexistent", "nonexistent", "does not exist")


def test_a_file_is_not_a_run_directory(run_dir) -> None:
    refused(run_dir / GENERATIONS, "not a run directory", "is a file")


def test_a_directory_without_config_is_not_a_run_directory(tmp_path) -> None:
    refused(tmp_path, "not a run directory", "no config.xml")


@pytest.mark.parametrize("damage", ["garbage", "empty", "directory"])
def test_an_unreadable_config_names_the_file(run_dir, damage) -> None:
    config = run_dir / "config.xml"
    config.unlink()
    if damage == "directory":
        config.mkdir()
    else:
        config.write_bytes(b"" if damage == "empty" else b"\x00\xff<senmp garbage")
    with pytest.raises(ConfigError) as info:
        load_run(run_dir)
    assert "config.xml" in str(info.value) and info.value.exit_code == 2


# -- generations.csv --------------------------------------------------------------------------
@pytest.mark.parametrize("cut", [1, 25, "non-number", "short row"])
def test_a_last_row_cut_mid_write_is_left_out_with_a_note(run_dir, cut) -> None:
    (run_dir / SUMMARY).unlink()  # a run stopped while writing: it wrote no summary
    lines = csv_lines(run_dir)
    if isinstance(cut, int):  # bytes lost at the end: a row without its line end
        lines[-1] = lines[-1][:-cut]
    elif cut == "non-number":
        lines[-1] = lines[-1].replace(",", ",x", 1)
    else:
        lines[-1] = ",".join(lines[-1].split(",")[:3]) + "\r\n"
    (run_dir / GENERATIONS).write_text("".join(lines))
    record = load_run(run_dir)
    assert len(record.ensembles) == len(record.fitness) == GENERATIONS_RUN - 1
    assert all(len(v) == GENERATIONS_RUN - 1 for v in record.generations.values())
    (note,) = record.notes
    assert f"generation {GENERATIONS_RUN} is incomplete" in note and "generations.csv:4" in note


@pytest.mark.parametrize(("damage", "words"), [
    ("non-number", ("generations.csv:3", "'x", "not a number")),
    ("short row", ("generations.csv:3", "3 values where the header names")),
    ("repeated row", ("generations.csv:3", "generation 1 where 2 was expected")),
    ("blank line", ("generations.csv:3", "1 values")),
    ("header", ("generations.csv:1", "header")),
])
def test_damage_before_the_last_row_is_refused_naming_the_line(run_dir, damage, words) -> None:
    lines = csv_lines(run_dir)
    if damage == "non-number":
        lines[2] = lines[2].replace(",", ",x", 1)
    elif damage == "short row":
        lines[2] = ",".join(lines[2].split(",")[:3]) + "\r\n"
    elif damage == "repeated row":
        lines.insert(2, lines[1])
    elif damage == "blank line":
        lines.insert(2, "\r\n")
    else:
        lines[0] = "gen;evals\r\n"
    (run_dir / GENERATIONS).write_text("".join(lines))
    refused(run_dir, *words)


@pytest.mark.parametrize("content", ["", "header only"])
def test_an_empty_csv_beside_recorded_ensembles_is_damage(run_dir, content) -> None:
    text = csv_lines(run_dir)[0] if content else ""
    (run_dir / GENERATIONS).write_text(text)
    refused(run_dir, "generations.csv", "0 complete generations", "ensembles.f64 holds 3")


def test_a_run_stopped_in_its_first_generation_has_no_generation(run_dir) -> None:
    # header and first row written, nothing else yet (records.json comes last)
    for name in (ENSEMBLES, FITNESS, RECORDS, SUMMARY, "checkpoint.npz"):
        (run_dir / name).unlink()
    (run_dir / GENERATIONS).write_text("".join(csv_lines(run_dir)[:2]))
    record = load_run(run_dir)
    assert len(record.ensembles) == len(record.fitness) == 0
    assert record.ensembles.shape == (0, NETWORKS, 5, 6) and record.summary == {}
    assert "generation 1 is incomplete" in record.notes[0]


# -- raw records ------------------------------------------------------------------------------
@pytest.mark.parametrize(("name", "size"), [
    (ENSEMBLES, 2 * BLOCK + 1000),    # stopped while writing the last ensemble
    (ENSEMBLES, 2 * BLOCK),           # stopped after the csv row
    (FITNESS, 2 * NETWORKS * 8 + 8),  # stopped while writing the last fitness
])
def test_a_last_generation_missing_from_a_raw_file_is_left_out(run_dir, name, size) -> None:
    (run_dir / SUMMARY).unlink()  # a run stopped while writing: it wrote no summary
    os.truncate(run_dir / name, size)
    record = load_run(run_dir)
    assert len(record.ensembles) == len(record.fitness) == GENERATIONS_RUN - 1
    assert len(record.generations["mean_fitness"]) == GENERATIONS_RUN - 1
    assert len(record.notes) == 1 and name in record.notes[0]


@pytest.mark.parametrize(("name", "size"), [
    (ENSEMBLES, BLOCK + 100),  # a partial block in the middle of the run
    (ENSEMBLES, 0),
    (FITNESS, 8),
])
def test_raw_files_cut_by_more_than_a_generation_are_refused(run_dir, name, size) -> None:
    os.truncate(run_dir / name, size)
    refused(run_dir, name, "disagree")


@pytest.mark.parametrize("name", [ENSEMBLES, FITNESS, GENERATIONS])
def test_a_record_that_is_a_directory_is_refused(run_dir, name) -> None:
    (run_dir / name).unlink()
    (run_dir / name).mkdir()
    refused(run_dir, name)


def test_a_raw_file_longer_than_the_csv_is_refused(run_dir) -> None:
    with open(run_dir / ENSEMBLES, "ab") as fh:
        fh.write(b"\0" * 2 * BLOCK)
    refused(run_dir, "generations.csv", "ensembles.f64 holds 5", "disagree")


@pytest.mark.parametrize(("text", "words"), [
    ("{not json", ("records.json", "not valid JSON")),
    ("[]", ("records.json", "block_shapes")),
    ('{"block_shapes": {"ensembles.f64": "24x5x6", "fitness.f64": [24]}}',
     ("records.json", "list of positive integers")),
    ('{"block_shapes": {"ensembles.f64": [24, 5, -6], "fitness.f64": [24]}}',
     ("records.json", "list of positive integers")),
    ('{"block_shapes": {"ensembles.f64": [12, 5, 6], "fitness.f64": [24]}}',
     ("records.json", "12×5×6", "config.xml gives 24×5×6")),
    ('{"block_shapes": {"fitness.f64": [24]}}', ("records.json", "ensembles.f64 are missing")),
    ('{"dtype": "float32", "block_shapes": {"ensembles.f64": [24, 5, 6], "fitness.f64": [24]}}',
     ("records.json", "float64")),
    ('{"block_shapes": {"../x.f64": [1], "ensembles.f64": [24, 5, 6], "fitness.f64": [24]}}',
     ("records.json", "not a file of the run directory")),
])
def test_garbled_records_json_is_refused(run_dir, text, words) -> None:
    (run_dir / RECORDS).write_text(text)
    refused(run_dir, *words)


def test_without_records_json_the_shapes_follow_from_the_config(run_dir) -> None:
    (run_dir / RECORDS).unlink()
    record = load_run(run_dir)
    assert record.ensembles.shape == (GENERATIONS_RUN, NETWORKS, 5, 6) and not record.notes


# -- summary.json -----------------------------------------------------------------------------
def test_a_missing_summary_is_an_unfinished_run(run_dir) -> None:
    (run_dir / SUMMARY).unlink()
    record = load_run(run_dir)
    assert record.summary == {} and len(record.fitness) == GENERATIONS_RUN


@pytest.mark.parametrize(("text", "words"), [
    ("", ("summary.json", "not valid JSON")),
    ('{"seed": 1', ("summary.json", "not valid JSON")),
    ("[1, 2]", ("summary.json", "JSON object")),
    ('{"solved_generation": "3"}', ("summary.json", "solved_generation")),
    ('{"generations": -1}', ("summary.json", "generations")),
])
def test_an_empty_or_garbled_summary_is_refused(run_dir, text, words) -> None:
    (run_dir / SUMMARY).write_text(text)
    message = refused(run_dir, *words)
    assert "remove it" in message


@pytest.mark.parametrize(("key", "value", "words"), [
    ("generations", 99999, "'generations' is 99,999, but the records hold 3"),
    ("generations", 2, "'generations' is 2, but the records hold 3"),
    ("solved_generation", 99999, "'solved_generation' is 99,999, but the run has generations 1–3"),
    ("solved_generation", 0, "'solved_generation' is 0"),
    ("evaluations", 7, "'evaluations' is 7, but generations.csv ends at 72"),
    ("solved_evaluations", 5, "'solved_evaluations' is 5 but no 'solved_generation'"),
    ("epochs", 2, "'epochs' is 2, but the run has 3 generations"),
    ("seed", 8, "'seed' is 8, but config.xml gives 1"),
    ("population_size", 12, "'population_size' is 12, but config.xml gives 24"),
    ("system", "dpvsystem", "'system' is \"dpvsystem\""),
    ("best_fitness", 1e9, "'best_fitness' is 1000000000.0"),
    ("solved", "yes", "'solved' must be true or false"),
    ("milestones", {"perfect_network": 99}, "milestone 'perfect_network' at generation 99"),
    ("final_population_sha256", "0" * 64, "'final_population_sha256' is not the hash"),
])
def test_a_summary_that_does_not_fit_the_records_is_refused(run_dir, key, value, words) -> None:
    summary = json.loads((run_dir / SUMMARY).read_text())
    summary.update({key: value, **({"solved": False, "solved_generation": None}
                                   if key == "solved_evaluations" else {})})
    (run_dir / SUMMARY).write_text(json.dumps(summary))
    message = refused(run_dir, "summary.json", words)
    assert "remove it to read the run as unfinished" in message


def test_a_solved_summary_fits_the_generation_it_names(run_dir) -> None:
    summary = json.loads((run_dir / SUMMARY).read_text())
    summary.update(solved=True, solved_generation=2, solved_evaluations=30)
    (run_dir / SUMMARY).write_text(json.dumps(summary))
    assert load_run(run_dir).summary["solved_generation"] == 2  # evaluations 25–48
    summary.update(solved_evaluations=49)
    (run_dir / SUMMARY).write_text(json.dumps(summary))
    refused(run_dir, "'solved_evaluations' is 49, but generation 2 holds evaluations 25–48")
    summary.update(solved_evaluations=30, solved=False)
    (run_dir / SUMMARY).write_text(json.dumps(summary))
    refused(run_dir, "'solved' is false but 'solved_generation' is 2")


# -- non-finite networks ----------------------------------------------------------------------
def test_non_finite_networks_are_found_and_noted(run_dir) -> None:
    ens = np.memmap(run_dir / ENSEMBLES, dtype=np.float64, mode="r+",
                    shape=(GENERATIONS_RUN, NETWORKS, 5, 6))
    ens[1, 3, 2, 0] = np.nan
    ens[2, :2] = np.inf
    ens.flush()
    fit = np.memmap(run_dir / FITNESS, dtype=np.float64, mode="r+",
                    shape=(GENERATIONS_RUN, NETWORKS))
    fit[0, 7] = np.nan
    fit.flush()
    summary = json.loads((run_dir / SUMMARY).read_text())  # as a run with these genes ends
    summary["final_population_sha256"] = population_sha256(ens[-1])
    (run_dir / SUMMARY).write_text(json.dumps(summary))
    del ens, fit
    record = load_run(run_dir)
    finite = record.finite_networks()
    assert finite.shape == (GENERATIONS_RUN, NETWORKS)
    assert sorted(zip(*np.nonzero(~finite), strict=True)) == [(0, 7), (1, 3), (2, 0), (2, 1)]
    (note,) = record.notes
    assert "4 networks in 3 generations" in note and "generation 1" in note
    record.finite_networks()
    assert len(record.notes) == 1  # said once


def test_a_summary_json_written_by_a_run_is_accepted(run_dir) -> None:
    summary = json.loads((run_dir / SUMMARY).read_text())
    assert load_run(run_dir).summary == summary
