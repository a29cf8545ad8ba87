"""``senmp plot``, ``report`` and ``animate`` on damaged, partial or odd run directories and bad
``--out`` paths: one line ``senmp: …`` and exit code 2, never a traceback; a stopped run's
unfinished generation and non-finite networks are left out with a note."""

from __future__ import annotations

import errno
import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest
from viz_checks import assert_sensible_image

from senmp.cli import main
from senmp.config import load_config
from senmp.model.genome import population_sha256
from senmp.run import Run, load_run
from senmp.viz import runs as vr

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "thesis"
GENERATIONS = 3
SHAPE = (GENERATIONS, 24, 5, 6)  # xor.xml: 24 networks of 5 neurons
COMMANDS = ("plot", "report", "animate")
FAST = {"plot": ["--format", "png"], "report": ["--no-animation"],
        "animate": ["--frames", "2", "--size", "160", "--no-mp4"]}


@pytest.fixture(scope="module")
def finished(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("damaged") / "xor"
    Run(load_config(EXAMPLES / "xor.xml").with_epochs(GENERATIONS), seed=2, out=out,
        workers=1).run()
    return out


@pytest.fixture
def run_dir(finished, tmp_path) -> Path:
    return Path(shutil.copytree(finished, tmp_path / "run"))


def senmp(capsys, *argv: str) -> tuple[int, str, str]:
    rc = main(list(argv))
    out = capsys.readouterr()
    return rc, out.out, out.err


def assert_one_line(rc: int, err: str, *words: str) -> None:
    assert rc == 2, err
    assert err.startswith("senmp: ") and err.count("\n") == 1, err
    assert "Traceback" not in err
    for word in words:
        assert word in err, err


def set_genes(run_dir: Path, index: tuple, value: float) -> None:
    ens = np.memmap(run_dir / "ensembles.f64", dtype=np.float64, mode="r+", shape=SHAPE)
    ens[index] = value
    ens.flush()
    summary = json.loads((run_dir / "summary.json").read_text())  # as a run with them ends
    summary["final_population_sha256"] = population_sha256(ens[-1])
    (run_dir / "summary.json").write_text(json.dumps(summary))


# -- the run directory ------------------------------------------------------------------------
@pytest.mark.parametrize("command", COMMANDS)
@pytest.mark.parametrize(("where", "words"), [
    ("nonexistent", ("does not exist",)),
    ("file", ("not a run directory", "is a file")),
    ("empty directory", ("not a run directory", "no config.xml")),
])
def test_a_path_that_is_no_run_directory_is_one_line(command, where, words, tmp_path,
                                                     capsys) -> None:
    path = tmp_path / "nonexistent"
    if where == "file":
        path.write_text("x")
    elif where == "empty directory":
        path.mkdir()
    rc, _, err = senmp(capsys, command, str(path))
    assert_one_line(rc, err, str(path), *words)


@pytest.mark.parametrize("command", COMMANDS)
@pytest.mark.parametrize(("name", "content", "words"), [
    ("summary.json", "", ("summary.json", "not valid JSON")),
    ("records.json", "{garbled", ("records.json", "not valid JSON")),
    ("records.json", '{"block_shapes": {"ensembles.f64": [12, 5, 6], "fitness.f64": [12]}}',
     ("records.json", "config.xml gives 24×5×6")),
    ("generations.csv", "generation,evaluations\n1,24\n1,24\n3,72\n", ("generations.csv:3",)),
    ("ensembles.f64", b"\0" * 100, ("ensembles.f64", "disagree")),
])
def test_damaged_records_are_one_line_naming_the_file(command, name, content, words, run_dir,
                                                      capsys) -> None:
    path = run_dir / name
    path.write_bytes(content) if isinstance(content, bytes) else path.write_text(content)
    rc, _, err = senmp(capsys, command, str(run_dir), *FAST[command])
    assert_one_line(rc, err, *words)


@pytest.mark.parametrize("command", COMMANDS)
def test_a_run_with_no_recorded_generation_is_one_line(command, run_dir, capsys) -> None:
    for name in ("ensembles.f64", "fitness.f64", "records.json", "summary.json"):
        (run_dir / name).unlink()
    (run_dir / "generations.csv").write_text("generation,evaluations\n")
    rc, _, err = senmp(capsys, command, str(run_dir), *FAST[command])
    assert_one_line(rc, err, "no completely recorded generation")


def test_a_generation_not_recorded_is_bad_input(run_dir, capsys) -> None:
    rc, _, err = senmp(capsys, "plot", str(run_dir), "--generations", "1,9")
    assert_one_line(rc, err, "generation 9 is not recorded")


def test_a_bad_frame_size_is_refused_at_the_argument(run_dir, capsys) -> None:
    with pytest.raises(SystemExit) as info:
        main(["animate", str(run_dir), "--size", "300"])
    assert info.value.code == 2 and "multiple of 16" in capsys.readouterr().err


@pytest.mark.parametrize("command", COMMANDS)
def test_a_run_stopped_mid_generation_draws_what_is_complete(command, run_dir, tmp_path,
                                                             capsys) -> None:
    csv = run_dir / "generations.csv"
    csv.write_bytes(csv.read_bytes()[:-20])  # the last row cut mid-write
    os.truncate(run_dir / "ensembles.f64", 2 * 24 * 5 * 6 * 8 + 500)
    os.truncate(run_dir / "fitness.f64", 2 * 24 * 8)
    (run_dir / "summary.json").unlink()
    out = tmp_path / ("out.html" if command == "report" else "out")
    rc, printed, err = senmp(capsys, command, str(run_dir), "--out", str(out), *FAST[command])
    assert rc == 0, err
    assert err.startswith("senmp: note: ") and "generation 3 is incomplete" in err
    assert "generations.csv:4" in err and err.count("\n") == 1
    if command == "report":
        page = out.read_text()
        assert "Left out: generation 3 is incomplete" in page
        assert "<th>generation</th><td>2</td>" in page
    else:
        assert all(Path(p).stat().st_size > 0 for p in printed.split())


# -- non-finite networks ----------------------------------------------------------------------
@pytest.mark.parametrize("command", COMMANDS)
def test_non_finite_networks_are_left_out_with_a_note(command, run_dir, tmp_path,
                                                      capsys) -> None:
    set_genes(run_dir, (1, 3, 2, 0), np.nan)
    set_genes(run_dir, (2, slice(0, 2)), np.inf)
    out = tmp_path / ("out.html" if command == "report" else "out")
    rc, _, err = senmp(capsys, command, str(run_dir), "--out", str(out), *FAST[command])
    assert rc == 0, err
    assert "senmp: note: " in err and "3 networks in 2 generations" in err
    assert "ensembles.f64" in err and "generation 2" in err


def test_figures_of_non_finite_networks_show_the_finite_ones(run_dir, tmp_path) -> None:
    set_genes(run_dir, (2, slice(0, 23)), np.nan)  # one network left in the last generation
    record = load_run(run_dir)
    assert vr.ensemble(record, 3).shape == (1, 5, 6)
    series = vr._diameter_series(record, "d")
    assert np.isfinite(series.values).all() and np.isfinite(series.low).all()
    assert series.low[2] == series.high[2] == series.values[2]
    written = vr.plot_runs([run_dir], out_dir=tmp_path / "f", formats=["png"])
    for path in written:
        assert_sensible_image(path)


def test_a_generation_without_a_finite_network_is_refused(run_dir, capsys) -> None:
    set_genes(run_dir, 2, np.nan)
    rc, _, err = senmp(capsys, "plot", str(run_dir), "--generations", "1,3")
    assert_one_line(rc, err, "ensembles.f64", "generation 3", "no network has finite genes")


def test_the_replayed_network_is_a_finite_one(run_dir) -> None:
    fit = np.memmap(run_dir / "fitness.f64", dtype=np.float64, mode="r+", shape=SHAPE[:2])
    best = int(np.argmax(fit[2]))
    set_genes(run_dir, (2, best), np.nan)
    fit[2, (best + 1) % 24] = np.nan
    fit.flush()
    g, i = vr.best_network(load_run(run_dir))
    assert g == 3 and i not in (best, (best + 1) % 24)
    assert np.isfinite(fit[2, i])


# -- --out --------------------------------------------------------------------------------------
@pytest.mark.parametrize(("command", "kind", "words"), [
    ("plot", "file", ("is a file", "output directory")),
    ("plot", "under a file", ("cannot create the output directory",)),
    ("report", "directory", ("is a directory", "output file")),
    ("report", "under a file", ("cannot create the output directory",)),
    ("animate", "under a file", ("cannot create the output directory",)),
    ("animate", "directory", ("is a directory", "output file")),
])
def test_an_out_of_the_wrong_kind_is_one_line(command, kind, words, run_dir, tmp_path,
                                              capsys) -> None:
    blocker = tmp_path / "blocker"
    if kind == "file":
        blocker.write_text("x")
        out = blocker
    elif kind == "under a file":
        blocker.write_text("x")
        out = blocker / "sub" / "out"
    else:  # an existing directory where the report's file or the animation's GIF should go
        out = tmp_path / "taken"
        (tmp_path / ("taken" if command == "report" else "taken.gif")).mkdir()
    rc, _, err = senmp(capsys, command, str(run_dir), "--out", str(out), *FAST[command])
    assert_one_line(rc, err, *words)


@pytest.mark.parametrize("command", COMMANDS)
def test_a_full_disk_is_one_line(command, run_dir, tmp_path, capsys, monkeypatch) -> None:
    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(tmp_path / "o"))

    from matplotlib.figure import Figure
    from PIL import Image

    from senmp import _atomic

    writer = {"plot": (Figure, "savefig"), "report": (_atomic, "_fsync"),
              "animate": (Image.Image, "save")}[command]
    monkeypatch.setattr(*writer, full)
    rc, _, err = senmp(capsys, command, str(run_dir), "--out", str(tmp_path / "o"),
                       *FAST[command])
    assert_one_line(rc, err, "cannot write", "No space left on device")


@pytest.mark.parametrize("command", COMMANDS)
def test_a_missing_parent_of_out_is_created(command, run_dir, tmp_path, capsys) -> None:
    out = tmp_path / "new" / "deeper" / ("r.html" if command == "report" else "o")
    rc, printed, err = senmp(capsys, command, str(run_dir), "--out", str(out), *FAST[command])
    assert rc == 0 and err == "", err
    assert printed.split() and all(Path(p).is_file() for p in printed.split())
    assert all(Path(p).is_relative_to(tmp_path / "new" / "deeper") for p in printed.split())
