"""Errors of the Python API name Python remedies, those of the command line its commands; and
``Run(out=D, exist_ok='resume')`` continues the run already in ``D``."""

from __future__ import annotations

import pytest

from senmp import load_config
from senmp.cli import main
from senmp.errors import RunError
from senmp.run import Run


@pytest.fixture
def xor(thesis_file):
    return load_config(thesis_file("xor")).with_epochs(3)


def test_a_second_run_into_a_run_directory_says_how_to_resume_in_python(xor, tmp_path) -> None:
    d = tmp_path / "xor-api"
    Run(xor, seed=1, out=d).run()
    with pytest.raises(RunError) as caught:
        Run(xor, seed=1, out=d)
    message = str(caught.value)
    assert f"Run.resume({str(d)!r})" in message
    assert "exist_ok='resume'" in message and "out=" in message
    assert "senmp resume" not in message and "--out" not in message


def test_the_command_line_says_it_in_commands(thesis_file, tmp_path, capsys) -> None:
    d = tmp_path / "xor-cli"
    argv = ["run", str(thesis_file("xor")), "--seed", "1", "--epochs", "3", "--out", str(d),
            "--quiet"]
    assert main(argv) == 0
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert f"resume it with 'senmp resume {d}' or choose another --out" in err
    assert "Run.resume" not in err and "exist_ok" not in err


def test_exist_ok_resume_continues_the_same_run(xor, tmp_path) -> None:
    d = tmp_path / "again"
    first = Run(xor, seed=1, out=d, exist_ok="resume").run()  # nothing there: a new run
    again = Run(xor, seed=1, out=d, exist_ok="resume").run()
    assert again["final_population_sha256"] == first["final_population_sha256"]
    assert again["generations"] == first["generations"]


def test_exist_ok_resume_refuses_another_run(xor, tmp_path) -> None:
    d = tmp_path / "seed1"
    Run(xor, seed=1, out=d).run()
    with pytest.raises(RunError, match=r"attribute 'seed' of <senmp> changed '1' -> '2'.*"
                                       r"exist_ok='resume' cannot continue it"):
        Run(xor, seed=2, out=d, exist_ok="resume")
    Run(xor, seed=1, out=d, exist_ok="resume").close()  # the refusal left the directory free
    with pytest.raises(ValueError, match="exist_ok='overwrite'"):
        Run(xor, seed=1, out=tmp_path / "x", exist_ok="overwrite")
    assert not (tmp_path / "x").exists()
