"""A run directory while its owner runs: the owner stops when the directory is no longer the
one it locked; readers take a consistent snapshot; a resume clears a killed owner's
temporary files."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import senmp
from senmp.errors import RunError
from senmp.run import Hook, Run, load_run
from senmp.run.lock import DirectoryLock, owner_alive

CLI = [sys.executable, "-m", "senmp.cli"]
XOR = Path(__file__).resolve().parents[2] / "examples" / "thesis" / "xor.xml"


def _env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(Path(senmp.__file__).parents[1])}


@pytest.fixture
def xor():
    return senmp.load_config(XOR).with_epochs(8)


def _rows(d: Path) -> int:
    path = d / "generations.csv"
    return path.read_bytes().count(b"\n") - 1 if path.exists() else -1


def _running(d: Path, rows: int = 5) -> subprocess.Popen:
    """``senmp run`` of XOR into ``d`` that does not end by itself, once it recorded ``rows``."""
    proc = subprocess.Popen([*CLI, "run", str(XOR), "--epochs", "1000000", "--seed", "7",
                             "--out", str(d), "--quiet"], env=_env(),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 90
    while time.time() < deadline and _rows(d) < rows and proc.poll() is None:
        time.sleep(0.02)
    assert proc.poll() is None, proc.communicate()
    return proc


def _stop(proc: subprocess.Popen) -> tuple[int, str]:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    return proc.returncode, err


def _one_line(err: str) -> str:
    assert err.count("\n") == 1 and err.startswith("senmp: ") and "Traceback" not in err, err
    return err


def _whole(d: Path) -> int:
    """The generations of ``d``, checked to be 1..G with every record of the same length."""
    rec = load_run(d)
    g = len(rec.generations["generation"])
    assert rec.generations["generation"].tolist() == list(range(1, g + 1))
    assert rec.fitness.shape[0] == rec.ensembles.shape[0] == g and not rec.notes
    return g


# -- 2. the owner notices that its directory is no longer the one it locked -------------------
def test_removing_the_lock_of_a_running_run_stops_it_and_gives_no_second_owner(tmp_path):
    d = tmp_path / "d"
    first = _running(d)
    (d / ".lock").unlink()
    second = subprocess.Popen([*CLI, "resume", str(d), "--quiet"], env=_env(),
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        first.wait(timeout=30)  # it stops by itself
    finally:
        code, err = _stop(first)
    assert code == 2, err
    assert ".lock: the lock file was removed" in _one_line(err)
    g = _rows(d)
    # the second is refused while the first owns the directory, or owns it after it stopped
    deadline = time.time() + 60
    while time.time() < deadline and second.poll() is None and _rows(d) <= g:
        time.sleep(0.02)
    code, err = _stop(second)
    assert code in (2, 130), err
    if code == 2:
        assert "in use by" in _one_line(err)
    assert _whole(d) >= 5  # one owner at a time: rows 1..G, every record of G generations
    again = Run.resume(d)  # nobody owns it any more
    assert again.generation == _rows(d)
    again.close()


def test_a_lost_lock_file_keeps_a_second_owner_out(tmp_path, xor):
    """Between the owner's checks: the directory's own lock refuses the second process."""
    d = tmp_path / "h"
    Run(xor.with_epochs(2), seed=1, out=d).run()
    code = ("import sys; from senmp.run.records import RunDirectory\n"
            f"rd = RunDirectory.open({str(d)!r}); rd.truncate(2); print('held', flush=True)\n"
            "sys.stdin.readline()\n"
            "try:\n    rd.verify()\nexcept Exception as exc:\n    print(exc)\n")
    holder = subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True, env=_env())
    try:
        assert holder.stdout.readline() == "held\n"
        (d / ".lock").unlink()
        for attempt in (lambda: Run.resume(d), lambda: DirectoryLock(d).acquire()):
            with pytest.raises(RunError, match="in use by another process"):
                attempt()
        assert not (d / ".lock").exists()  # never re-created under the owner
        assert owner_alive(d)
        out, _ = holder.communicate("go\n", timeout=30)
    finally:
        if holder.poll() is None:
            holder.kill()
    assert ".lock: the lock file was removed" in out and f"Run.resume({str(d)!r})" in out
    assert not owner_alive(d)


def test_a_record_removed_under_a_running_run_stops_it_with_one_line(tmp_path):
    d = tmp_path / "r"
    proc = _running(d)
    (d / "generations.csv").unlink()
    try:
        proc.wait(timeout=30)  # it stops by itself
    finally:
        code, err = _stop(proc)
    assert code == 2, err
    assert f"{d / 'generations.csv'}: was removed under the running run" in _one_line(err)
    assert not (d / "generations.csv").exists() and not (d / "summary.json").exists()


def _remove(name):
    return lambda d: (d / name).unlink()


def _replace(name):
    def change(d):
        (d / "copy").write_bytes((d / name).read_bytes())
        os.replace(d / "copy", d / name)
    return change


def _cut(name):
    return lambda d: os.truncate(d / name, (d / name).stat().st_size - 8)


def _grow(name):
    def change(d):
        with open(d / name, "ab") as fh:
            fh.write(b"0" * 8)
    return change


DAMAGE = {
    "generations.csv removed": (_remove("generations.csv"), "generations.csv: was removed"),
    "ensembles.f64 removed": (_remove("ensembles.f64"), "ensembles.f64: was removed"),
    "fitness.f64 replaced": (_replace("fitness.f64"), "fitness.f64: was replaced"),
    "ensembles.f64 cut": (_cut("ensembles.f64"), "ensembles.f64: changed size"),
    "generations.csv appended to": (_grow("generations.csv"), "generations.csv: changed size"),
    "config.xml removed": (_remove("config.xml"), "config.xml: was removed"),
    "config.xml replaced": (_replace("config.xml"), "config.xml: was replaced"),
    "records.json removed": (_remove("records.json"), "records.json: was removed"),
    "checkpoint.npz replaced": (_replace("checkpoint.npz"), "checkpoint.npz: was replaced"),
    ".lock removed": (_remove(".lock"), ".lock: the lock file was removed"),
    ".lock replaced": (_replace(".lock"), ".lock: the lock file was removed or replaced"),
    "directory removed": (shutil.rmtree, "the directory was moved or removed"),
    "directory renamed": (lambda d: d.rename(d.with_name("moved")),
                          "the directory was moved or removed"),
}


class _Damage(Hook):
    def __init__(self, change, at: int = 3) -> None:
        self.change, self.at = change, at

    def after_generation(self, run, result) -> None:
        if result.generation == self.at:
            self.change(run.directory.path)


@pytest.mark.parametrize("case", list(DAMAGE))
def test_a_directory_changed_under_its_owner_stops_the_run(tmp_path, xor, case):
    change, words = DAMAGE[case]
    d = tmp_path / "d"
    with pytest.raises(RunError) as info:
        Run(xor, seed=2, out=d, hooks=[_Damage(change)]).run()
    message = str(info.value)
    assert "\n" not in message and words in message and "the run stopped" in message
    assert not DirectoryLock._held
    where = d if d.exists() else tmp_path / "moved"
    if not where.exists():
        return
    assert not (where / "summary.json").exists()
    if case in (".lock removed", ".lock replaced", "directory renamed", "config.xml replaced",
                "checkpoint.npz replaced"):  # the records are whole: they resume
        resumed = Run.resume(where)
        assert resumed.generation == 3
        summary = resumed.run()
        whole = Run(xor, seed=2, out=tmp_path / "w").run()
        assert summary["final_population_sha256"] == whole["final_population_sha256"]
        assert (where / "ensembles.f64").read_bytes() == (tmp_path / "w/ensembles.f64").read_bytes()


# -- 4. readers of a running run take a consistent snapshot ----------------------------------
def test_readers_of_a_running_run_see_the_generations_so_far(tmp_path, capsys):
    from senmp.cli import main

    d = tmp_path / "live"
    proc = _running(d, rows=10)
    seen = []
    capsys.readouterr()
    try:
        assert owner_alive(d)
        deadline = time.time() + 2.5
        while time.time() < deadline:
            rec = load_run(d)  # while the owner appends (a few ms a generation)
            g = len(rec.generations["generation"])
            assert rec.generations["generation"].tolist() == list(range(1, g + 1))
            assert rec.ensembles.shape[0] == rec.fitness.shape[0] == g and not rec.notes
            assert rec.summary == {} and rec.finite_networks().all()
            seen.append(g)
        for argv in (["plot", str(d), "--format", "png", "--generations", "1", "--out",
                      str(tmp_path / "fig")],
                     ["run", str(XOR), "--from", str(d), "--epochs", "2", "--seed", "1",
                      "--out", str(tmp_path / "from"), "--quiet"]):
            assert main(argv) == 0, capsys.readouterr().err
        assert owner_alive(d)
    finally:
        code, err = _stop(proc)
    assert code == 130, err
    assert len(seen) > 10 and seen == sorted(seen) and seen[-1] > seen[0]
    assert not owner_alive(d) and _whole(d) >= seen[-1]


# -- 11. a resume removes the temporary files a killed owner left -----------------------------
OURS = (".checkpoint.npz.0123456789ab", ".generations.csv.abcdef012345",
        ".summary.json.aaaaaaaaaaaa", ".records.json.000000000000", ".config.xml.fedcba987654")
NOT_OURS = (".checkpoint.npz.notours", ".checkpoint.npz.0123456789abc", ".fig.png.0123456789ab",
            "notes.txt", "checkpoint.npz.0123456789ab")


def test_resume_removes_stale_temporary_files_and_only_those(tmp_path, xor):
    d = tmp_path / "t"
    Run(xor, seed=4, out=d, hooks=[_Damage(lambda d: None, at=99)]).run(3)
    for name in OURS + NOT_OURS:
        (d / name).write_bytes(b"PK\x03\x04 half a checkpoint")
    (d / ".summary.json.0123456789ab").mkdir()  # not a file: left alone
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys; from senmp.run.lock import DirectoryLock\n"
         f"DirectoryLock({str(d)!r}).acquire(); print('held', flush=True); sys.stdin.read()"],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=_env())
    try:
        assert holder.stdout.readline() == "held\n"
        with pytest.raises(RunError, match="in use"):
            Run.resume(d)
        assert all((d / name).exists() for name in OURS)  # not while another owns it
    finally:
        holder.communicate("")
    with Run.resume(d) as run:
        assert run.generation == 3
    assert not any((d / name).exists() for name in OURS)
    assert all((d / name).exists() for name in NOT_OURS)
    assert (d / ".summary.json.0123456789ab").is_dir()


# -- 13. run --from checks its source ensemble like a checkpoint -------------------------------
@pytest.mark.parametrize(("gene", "value", "words"), [
    (0, float("nan"), "gene x is nan (genes must be finite)"),
    (3, float("inf"), "gene feedback is inf (genes must be finite)"),
    (5, -1.0, "gene sigma2x2 is -1.0 (2σ² must be > 0)"),
    (5, 0.0, "gene sigma2x2 is 0.0 (2σ² must be > 0)"),
])
def test_run_from_an_invalid_last_ensemble_is_one_line(tmp_path, xor, capsys, gene, value, words):
    import numpy as np

    from senmp.cli import main
    from senmp.model.genome import population_sha256

    src = tmp_path / "src"
    Run(xor, seed=5, out=src).run(3)
    ens = np.memmap(src / "ensembles.f64", dtype=np.float64, mode="r+", shape=(3, 24, 5, 6))
    ens[2, 7, 1, gene] = value
    ens.flush()
    summary = json.loads((src / "summary.json").read_text())  # as if the run had ended so
    summary["final_population_sha256"] = population_sha256(ens[-1])
    (src / "summary.json").write_text(json.dumps(summary))
    out = tmp_path / "new"
    capsys.readouterr()  # only what the command says
    assert main(["run", str(XOR), "--from", str(src), "--out", str(out), "--quiet"]) == 2
    err = _one_line(capsys.readouterr().err)
    assert f"{src / 'ensembles.f64'}: generation 3" in err and "network 8, neuron 2" in err
    assert words in err and not out.exists()
    with pytest.raises(RunError, match="the initial ensemble: network 8, neuron 2") as info:
        Run(xor, seed=1, initial_population=np.array(ens[-1]))  # the library's way
    assert words in str(info.value)
