"""The run directory under faults: one owner, an unchanged configuration, a resumable start,
one line ending, failed writes and tampered checkpoints as one clear line."""

from __future__ import annotations

import contextlib
import errno
import io
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import senmp
from senmp.errors import RunError
from senmp.run import Hook, Run, load_run
from senmp.run import records as records_module
from senmp.run.lock import DirectoryLock
from senmp.run.records import RunDirectory

CLI = [sys.executable, "-m", "senmp.cli"]
FILES = ("ensembles.f64", "fitness.f64", "generations.csv")


@pytest.fixture
def xor(thesis_file):
    return senmp.load_config(thesis_file("xor")).with_epochs(12)


def _strip(summary):
    return {k: v for k, v in summary.items() if k != "wall_seconds"}


def _same_records(a: Path, b: Path) -> None:
    for name in FILES:
        assert (a / name).read_bytes() == (b / name).read_bytes(), name


def _one_line(exc: pytest.ExceptionInfo) -> str:
    text = str(exc.value)
    assert "\n" not in text
    return text


class _StopAt(Hook):
    """Raise KeyboardInterrupt after generation ``g`` (as Ctrl-C would)."""

    def __init__(self, g):
        self.g = g

    def before_generation(self, run, generation):
        if generation == self.g + 1:
            raise KeyboardInterrupt


def _lock_is_free(directory: Path) -> bool:
    """Whether another process can take the directory's lock right now."""
    code = ("import fcntl, sys\n"
            f"fd = open({str(directory / '.lock')!r}, 'a')\n"
            "try:\n    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)\n"
            "except BlockingIOError:\n    sys.exit(1)\n")
    return subprocess.run([sys.executable, "-c", code]).returncode == 0


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = str(Path(senmp.__file__).parents[1])
    return env


def _slow_run(thesis_file, d: Path, workers: int) -> subprocess.Popen:
    """A process running XOR into ``d``, slowed to 50 ms a generation (never finishing)."""
    code = ("import sys, time, senmp\n"
            "from senmp.run import Hook, Run\n"
            "class Slow(Hook):\n"
            "    def after_generation(self, run, result):\n"
            "        time.sleep(0.05)\n"
            f"config = senmp.load_config({str(thesis_file('xor'))!r}).with_epochs(10**6)\n"
            "try:\n"
            f"    Run(config, seed=7, out={str(d)!r}, workers={workers}, hooks=[Slow()]).run()\n"
            "except KeyboardInterrupt:\n"
            "    sys.exit(130)\n")
    return subprocess.Popen([sys.executable, "-c", code], env=_env())


# -- 1. one process owns a run directory ----------------------------------------------------------
def test_a_second_process_is_refused_naming_the_holder(thesis_file, tmp_path):
    d = tmp_path / "d"
    holder = _slow_run(thesis_file, d, workers=1)
    try:
        deadline = time.time() + 90
        while time.time() < deadline and not (
                (d / "generations.csv").exists()
                and (d / "generations.csv").read_bytes().count(b"\n") > 5):
            time.sleep(0.05)
        for cmd in (["resume", str(d), "--quiet"],
                    ["run", str(thesis_file("xor")), "--out", str(d), "--quiet"]):
            second = subprocess.run([*CLI, *cmd], capture_output=True, text=True, env=_env())
            assert second.returncode == 2, second.stderr
            assert f"process {holder.pid}" in second.stderr
            assert second.stderr.count("\n") == 1 and "Traceback" not in second.stderr
    finally:
        holder.send_signal(signal.SIGINT)
        holder.communicate(timeout=60)
    assert holder.returncode == 130
    rec = load_run(d)
    g = len(rec.generations["generation"])
    assert rec.generations["generation"].tolist() == list(range(1, g + 1))  # no duplicates
    assert rec.fitness.shape == (g, 24) and rec.ensembles.shape[0] == g
    assert _lock_is_free(d)
    run = Run.resume(d)
    assert run.generation == g
    run.close()


def test_kill_9_releases_the_directory(thesis_file, tmp_path):
    d = tmp_path / "k"
    holder = _slow_run(thesis_file, d, workers=2)
    deadline = time.time() + 90  # until the pool of workers has evaluated generations
    while time.time() < deadline and not (
            (d / "generations.csv").exists()
            and (d / "generations.csv").read_bytes().count(b"\n") > 3):
        time.sleep(0.05)
    assert not _lock_is_free(d)
    workers = [int(p) for t in Path(f"/proc/{holder.pid}/task").iterdir()
               for p in (t / "children").read_text().split()]
    assert len(workers) >= 2
    holder.kill()
    holder.wait()
    try:  # the orphaned pool workers live on, but hold no lock
        assert _lock_is_free(d)
    finally:
        for pid in workers:
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)


def test_resume_of_a_held_directory_changes_nothing(xor, tmp_path, monkeypatch):
    d = tmp_path / "h"
    original = RunDirectory.write_checkpoint

    def crashing(self, search, run, *args, **kwargs):
        if run["generation"] == 5:
            raise RuntimeError("power cut")
        return original(self, search, run, *args, **kwargs)

    monkeypatch.setattr(RunDirectory, "write_checkpoint", crashing)
    with pytest.raises(RuntimeError):
        Run(xor, seed=3, out=d).run()
    monkeypatch.undo()
    before = {p.name: p.read_bytes() for p in d.iterdir() if p.name != ".lock"}
    code = ("import sys; from senmp.run.lock import DirectoryLock\n"
            f"DirectoryLock({str(d)!r}).acquire(); print('held', flush=True); sys.stdin.read()")
    holder = subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True, env=_env())
    try:
        assert holder.stdout.readline() == "held\n"
        with pytest.raises(RunError, match=f"in use by process {holder.pid}"):
            Run.resume(d)
        with pytest.raises(RunError, match=f"in use by process {holder.pid}"):
            Run(xor, seed=3, out=d)
    finally:
        holder.communicate("")
    after = {p.name: p.read_bytes() for p in d.iterdir() if p.name != ".lock"}
    assert after == before and RunDirectory(d).recorded_generations() == 5  # not cut


def test_a_run_holds_its_directory_until_it_ends(xor, tmp_path):
    run = Run(xor.with_epochs(3), seed=1, out=tmp_path / "p", workers=2)
    assert not _lock_is_free(tmp_path / "p")
    run.run()  # with a forked pool of workers
    assert _lock_is_free(tmp_path / "p") and not DirectoryLock._held
    cut = Run(xor, seed=1, out=tmp_path / "q", hooks=[_StopAt(2)])
    with pytest.raises(KeyboardInterrupt):
        cut.run()
    assert _lock_is_free(tmp_path / "q")
    with Run.resume(tmp_path / "q") as again:
        assert not _lock_is_free(tmp_path / "q") and again.generation == 2
    assert _lock_is_free(tmp_path / "q")


# -- 4. resume refuses an edited configuration ---------------------------------------------------
@pytest.mark.parametrize("old, new, element, attribute", [
    ("configs='24'", "configs='12'", "senmp", "configs"),
    ("lambda='0.01'", "lambda='0.02'", "senmp", "lambda"),
    ("seed='4'", "seed='5'", "senmp", "seed"),
    ("size='2' type='hidden'", "size='3' type='hidden'", "layer", "size"),
    ("type='hidden' function='threshold'", "type='hidden' function='tanh'", "layer",
     "function"),
    ("epochs='12'", "epochs='20'", "controller", "epochs"),
])
def test_resume_of_an_edited_config_names_the_first_change(xor, tmp_path, old, new, element,
                                                           attribute):
    d = tmp_path / "e"
    with pytest.raises(KeyboardInterrupt):
        Run(xor, seed=4, out=d, hooks=[_StopAt(3)]).run()
    path = d / "config.xml"
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new, 1))
    with pytest.raises(RunError) as exc:
        Run.resume(d)
    message = _one_line(exc)
    line = next(i for i, t in enumerate(path.read_text().splitlines(), 1)
                if new.split()[-1] in t and (attribute != "size" or "size='3'" in t))
    assert f"{path}:{line}: attribute '{attribute}' of <{element}> changed" in message
    assert f"Run(load_config({str(path)!r}), out=NEW)" in message  # the API's remedy
    assert _lock_is_free(d)


def test_resume_accepts_a_reformatted_config(xor, tmp_path):
    whole = Run(xor, seed=4).run()
    d = tmp_path / "f"
    with pytest.raises(KeyboardInterrupt):
        Run(xor, seed=4, out=d, hooks=[_StopAt(5)]).run()
    path = d / "config.xml"
    text = re.sub(r"\s+", " ", path.read_text())  # one line, same configuration
    path.write_text("<?xml version='1.0'?>\n<!-- edited -->\n" + text.replace(
        "offsetsigma='0.05'", 'offsetsigma="0.050"'))
    assert _strip(Run.resume(d).run()) == _strip(whole)


def test_old_checkpoint_without_a_stored_config_resumes(xor, tmp_path):
    whole = Run(xor, seed=4, out=tmp_path / "w").run()
    d = tmp_path / "o"
    with pytest.raises(KeyboardInterrupt):
        Run(xor, seed=4, out=d, hooks=[_StopAt(5)]).run()
    with np.load(d / "checkpoint.npz") as z:
        arrays = {k: z[k] for k in z.files if k != "config"}
    np.savez(d / "checkpoint.npz", **arrays)
    assert _strip(Run.resume(d).run()) == _strip(whole)
    _same_records(d, tmp_path / "w")


# -- 5. resumable before the first generation ----------------------------------------------------
@pytest.mark.parametrize("stage", ["config only", "partial first generation",
                                   "interrupted in generation 1"])
def test_resume_before_the_first_generation_equals_an_uninterrupted_run(xor, tmp_path, stage,
                                                                        monkeypatch):
    whole = Run(xor, seed=5, out=tmp_path / "w").run()
    d = tmp_path / "x"
    if stage == "interrupted in generation 1":
        with pytest.raises(KeyboardInterrupt):
            Run(xor, seed=5, out=d, hooks=[_StopAt(0)]).run()
    else:  # stopped before any checkpoint (an older senmp, or killed while starting)
        RunDirectory.create(d, xor.with_seed(5)).close()
        if stage == "partial first generation":
            (d / "ensembles.f64").write_bytes(b"\0" * 100)
            (d / "generations.csv").write_text("generation,evaluations\n1,2")
    with pytest.raises(RunError, match=re.escape(f"resume it with Run.resume({str(d)!r})")):
        Run(xor, seed=5, out=d)
    resumed = Run.resume(d)
    assert resumed.generation == 0
    assert _strip(resumed.run()) == _strip(whole)
    _same_records(d, tmp_path / "w")


def test_cli_resume_of_a_directory_without_checkpoint(xor, thesis_file, tmp_path):
    d = tmp_path / "c"
    config = senmp.load_config(thesis_file("xor")).with_epochs(6)
    RunDirectory.create(d, config.with_seed(9)).close()
    proc = subprocess.run([*CLI, "resume", str(d), "--quiet"], capture_output=True, text=True,
                          env=_env())
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((d / "summary.json").read_text())
    assert _strip(summary) == _strip(Run(config, seed=9).run())


# -- 14. one line ending -------------------------------------------------------------------------
def test_cut_back_generations_csv_keeps_one_line_ending(xor, tmp_path, monkeypatch):
    Run(xor, seed=6, out=tmp_path / "w").run()
    original = RunDirectory.write_checkpoint

    def crashing(self, search, run, *args, **kwargs):
        if run["generation"] == 7:
            raise RuntimeError("power cut")
        return original(self, search, run, *args, **kwargs)

    monkeypatch.setattr(RunDirectory, "write_checkpoint", crashing)
    with pytest.raises(RuntimeError):
        Run(xor, seed=6, out=tmp_path / "c").run()
    monkeypatch.undo()
    whole = (tmp_path / "w/generations.csv").read_bytes()
    assert b"\r" not in whole and whole.count(b"\n") == 13
    resumed = Run.resume(tmp_path / "c")
    cut = (tmp_path / "c/generations.csv").read_bytes()
    assert cut == b"".join(whole.splitlines(keepends=True)[:7])  # header and 6 rows
    resumed.run()
    assert (tmp_path / "c/generations.csv").read_bytes() == whole


def test_truncate_drops_a_partial_row(xor, tmp_path):
    Run(xor.with_epochs(4), seed=1, out=tmp_path / "t").run()
    path = tmp_path / "t/generations.csv"
    full = path.read_bytes()
    path.write_bytes(full + b"5,120,0.5")
    directory = RunDirectory(tmp_path / "t")
    assert directory.recorded_generations() == 4
    directory.truncate(3)
    assert path.read_bytes() == b"".join(full.splitlines(keepends=True)[:4])


# -- 11. the run directory's bad inputs and failed writes ----------------------------------------
def test_out_that_cannot_be_a_run_directory(xor, tmp_path):
    afile = tmp_path / "file"
    afile.write_text("x")
    for out, message in ((afile, "exists and is not a directory"),
                         (afile / "sub", "cannot create the run directory")):
        with pytest.raises(RunError, match=message) as exc:
            Run(xor, seed=1, out=out)
        _one_line(exc)
    Run(xor.with_epochs(1), seed=1, out=tmp_path / "missing/parents/r").run()  # made
    assert (tmp_path / "missing/parents/r/summary.json").exists()


def test_cli_out_is_a_file_is_one_line(thesis_file, tmp_path):
    (tmp_path / "f").write_text("x")
    proc = subprocess.run([*CLI, "run", str(thesis_file("xor")), "--out", str(tmp_path / "f"),
                           "--quiet"], capture_output=True, text=True, env=_env())
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1
    assert proc.stderr.startswith("senmp: ") and "not a directory" in proc.stderr


@pytest.mark.parametrize("code", [errno.ENOSPC, errno.EFBIG, errno.EACCES, errno.EROFS])
@pytest.mark.parametrize("target", ["ensembles.f64", "generations.csv", "checkpoint.npz"])
def test_failed_write_is_one_line_and_the_run_resumes(xor, tmp_path, monkeypatch, code, target):
    whole = Run(xor, seed=2, out=tmp_path / "w").run()
    state = {"g": 0}
    append, atomic = records_module._append_bytes, records_module.atomic_write_bytes

    def failing_append(path: Path, data: bytes, seen):
        if path.name == "ensembles.f64":
            state["g"] += 1
        if path.name == target and state["g"] == 6:  # a partial write, then the error
            append(path, data[: len(data) // 2], seen)
            raise OSError(code, os.strerror(code))
        return append(path, data, seen)

    def failing_atomic(path: Path, data: bytes):
        if path.name == target and state["g"] == 6:
            raise OSError(code, os.strerror(code))
        return atomic(path, data)

    monkeypatch.setattr(records_module, "_append_bytes", failing_append)
    monkeypatch.setattr(records_module, "atomic_write_bytes", failing_atomic)
    d = tmp_path / "d"
    with pytest.raises(RunError) as exc:
        Run(xor, seed=2, out=d).run()
    message = _one_line(exc)
    assert f"{d / target}:" in message and os.strerror(code) in message
    assert f"resume with: Run.resume({str(d)!r})" in message  # the API, not the command line
    assert _lock_is_free(d)
    monkeypatch.undo()
    resumed = Run.resume(d)
    assert resumed.generation == 5
    assert _strip(resumed.run()) == _strip(whole)
    _same_records(d, tmp_path / "w")


def test_file_size_limit_is_one_line_and_resumable(thesis_file, tmp_path):
    """A real ``ulimit -f``: EFBIG instead of death by SIGXFSZ, then a complete resume."""
    import resource

    d = tmp_path / "l"
    limit = 24 * 5 * 6 * 8 * 10 + 100  # ensembles.f64 fills up in generation 11

    def limited():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    cmd = [*CLI, "run", str(thesis_file("xor")), "--seed", "3", "--epochs", "20", "--out",
           str(d), "--quiet", "--workers", "1"]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=_env(), preexec_fn=limited)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count("\n") == 1 and "File too large" in proc.stderr
    assert f"senmp resume {d}" in proc.stderr and "ensembles.f64" in proc.stderr
    resumed = subprocess.run([*CLI, "resume", str(d), "--quiet"], capture_output=True,
                             text=True, env=_env())
    assert resumed.returncode == 0, resumed.stderr
    config = senmp.load_config(thesis_file("xor")).with_epochs(20)
    Run(config, seed=3, out=tmp_path / "w").run()
    assert _strip(json.loads((d / "summary.json").read_text())) == _strip(
        json.loads((tmp_path / "w/summary.json").read_text()))
    _same_records(d, tmp_path / "w")


def test_read_only_records_on_resume_are_one_line(xor, tmp_path, monkeypatch):
    d = tmp_path / "r"
    with pytest.raises(KeyboardInterrupt):
        Run(xor, seed=2, out=d, hooks=[_StopAt(3)]).run()

    def read_only(path, data, seen):
        raise PermissionError(errno.EACCES, "Permission denied")

    monkeypatch.setattr(records_module, "_append_bytes", read_only)
    run = Run.resume(d)
    with pytest.raises(RunError, match="ensembles.f64: cannot append .Permission denied") as exc:
        run.run()
    _one_line(exc)


# -- 11. tampered checkpoints --------------------------------------------------------------------
def _tamper(d: Path, change) -> None:
    with np.load(d / "checkpoint.npz") as z:
        arrays = {k: z[k] for k in z.files}
    change(arrays)
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    (d / "checkpoint.npz").write_bytes(buf.getvalue())


def _run_header(**changes):
    def change(arrays):
        header = json.loads(str(arrays["run_header"]))
        header.update(changes)
        arrays["run_header"] = np.array(json.dumps(header))
    return change


def _population(fn):
    def change(arrays):
        arrays["search__population"] = fn(arrays["search__population"])
    return change


def _nan(pop):
    pop = pop.copy()
    pop[3, 1, 2] = np.nan
    return pop


def _negative_sigma(pop):
    pop = pop.copy()
    pop[5, 0, 5] = -1.0
    return pop


@pytest.mark.parametrize("change, message", [
    (lambda a: a.pop("run_header"), "checkpoint without run_header"),
    (lambda a: a.pop("search__population"), "search state cannot be restored"),
    (_run_header(generation=-1), "'generation' is -1, not a count"),
    (_run_header(generation=2.5), "'generation' is 2.5, not a count"),
    (_run_header(generation=9), "generation 9 but the records hold only 4"),
    (_run_header(seed=8), "seed 8 but config.xml says 1"),
    (_run_header(finished="no"), "'finished' is 'no'"),
    (_run_header(best_fitness=float("nan")), "'best_fitness' is nan"),
    (_run_header(solved_generation="3"), "'solved_generation' is '3', not a count"),
    (_run_header(milestones={"solved": 1.5}), "milestone 'solved' is 1.5, not a generation"),
    (_population(lambda p: p[:12]), r"ensemble of shape \(12, 5, 6\)"),
    (_population(lambda p: p.astype(np.float32)), "dtype float32"),
    (_population(_nan), "network 4, neuron 2: gene phase is nan .genes must be finite"),
    (_population(_negative_sigma), "network 6, neuron 1: gene sigma2x2 is -1.0 .2σ² must be > 0"),
    (lambda a: a.update(search_header=np.array("{}")), "search state cannot be restored"),
    (lambda a: a.update(run_header=np.array("[1]")), "headers are not JSON objects"),
    (lambda a: a.update(config=np.array("<controller/>")), "damaged stored configuration"),
])
def test_tampered_checkpoint_is_refused(xor, tmp_path, change, message):
    d = tmp_path / "t"
    with pytest.raises(KeyboardInterrupt):
        Run(xor, seed=1, out=d, hooks=[_StopAt(4)]).run()
    _tamper(d, change)
    with pytest.raises(RunError, match=message) as exc:
        Run.resume(d)
    assert _one_line(exc).startswith(str(d / "checkpoint.npz"))
    assert _lock_is_free(d)


# -- the epochs a run used, the umask ------------------------------------------------------------
def test_summary_says_the_epochs_the_run_used(xor, tmp_path):
    assert Run(xor, seed=1).run(5)["epochs"] == 5
    d = tmp_path / "e"
    with pytest.raises(KeyboardInterrupt):
        Run(xor, seed=1, out=d, hooks=[_StopAt(3)]).run(8)
    summary = Run.resume(d).run()
    assert summary["epochs"] == 8 and summary["generations"] == 8
    assert _strip(summary) == _strip(Run(xor.with_epochs(8), seed=1).run())


def test_records_leave_the_umask_alone(tmp_path):
    code = ("import os\ncalls = []\nreal = os.umask\n"
            "os.umask = lambda m: (calls.append(m), real(m))[1]\n"
            "from pathlib import Path\nimport senmp.run.records as r\n"
            f"r.atomic_write_text(Path({str(tmp_path / 'a')!r}), 'x')\nprint(calls)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=_env(), check=True).stdout
    assert out == "[]\n"
    for umask, mode in ((0o027, 0o640), (0o002, 0o664)):
        old = os.umask(umask)
        try:
            records_module.atomic_write_text(tmp_path / f"m{umask}", "x")
        finally:
            os.umask(old)
        assert (tmp_path / f"m{umask}").stat().st_mode & 0o777 == mode
