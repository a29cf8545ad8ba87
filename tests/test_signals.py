"""Ctrl-C and SIGTERM at any moment of `senmp run` — importing, compiling the kernels,
creating the directory, running — end with 130/143, one line whose hint is true, and a
directory that resumes to the result of an uninterrupted run."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import senmp
from senmp import interrupts
from senmp.run import Run

ROOT = Path(__file__).resolve().parents[1]
XOR = ROOT / "examples/thesis/xor.xml"
EPOCHS = 3000
SEED = 3


@pytest.fixture(scope="module")
def reference() -> str:
    config = senmp.load_config(XOR).with_epochs(EPOCHS)
    return Run(config, seed=SEED).run()["final_population_sha256"]


def _env(tmp_path: Path) -> dict[str, str]:
    cache = tmp_path / "numba-cache"  # an empty cache: the kernels compile in this process
    return dict(os.environ, PYTHONPATH=str(ROOT / "src"), NUMBA_CACHE_DIR=str(cache))


@pytest.fixture(scope="module")
def startup(tmp_path_factory) -> float:
    """Seconds until Python could run the first line of senmp (before it, Python's own
    default SIGINT behaviour applies: no code of senmp has run)."""
    t = time.perf_counter()
    subprocess.run([sys.executable, "-c", "import sys"], check=True,
                   env=_env(tmp_path_factory.mktemp("startup")))
    return time.perf_counter() - t


def _interrupted_run(tmp_path: Path, delay: float, signum: int) -> tuple[Path, int, str]:
    out = tmp_path / "run"
    env = _env(tmp_path)
    proc = subprocess.Popen([sys.executable, "-m", "senmp.cli", "run", str(XOR), "--epochs",
                             str(EPOCHS), "--seed", str(SEED), "--out", str(out)],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(delay)
    proc.send_signal(signum)
    try:
        _, err = proc.communicate(timeout=120)
    except subprocess.TimeoutExpired:
        proc.kill()
        pytest.fail(f"signal at {delay} s: the run did not stop")
    return out, proc.returncode, err


@pytest.mark.parametrize("delay", [0.1, 1.0, 3.0, pytest.param(0.4, marks=pytest.mark.slow),
                                   pytest.param(1.8, marks=pytest.mark.slow)])
def test_ctrl_c_at_any_moment_ends_130_and_resumes_to_the_same_run(tmp_path, reference, startup,
                                                                   delay):
    """Delays after Python's startup: importing senmp, loading the file, creating the
    directory, compiling the kernels (a fresh Numba cache), running."""
    out, rc, err = _interrupted_run(tmp_path, startup + delay, signal.SIGINT)
    assert rc == 130, err
    lines = err.strip().splitlines()
    assert lines[-1].startswith("senmp: interrupted "), err
    assert "Traceback" not in err and "Exception ignored" not in err
    if out.exists():
        assert lines[-1].endswith(f"; resume with: senmp resume {out}")
        run = Run.resume(out)
    else:
        assert "before the run started" in lines[-1]
        run = Run(senmp.load_config(XOR).with_epochs(EPOCHS), seed=SEED, out=out)
    assert run.run()["final_population_sha256"] == reference


def test_sigterm_ends_143_with_a_resume_hint(tmp_path, reference):
    out, rc, err = _interrupted_run(tmp_path, 2.0, signal.SIGTERM)
    assert rc == 143, err
    last = err.strip().splitlines()[-1]
    assert last.startswith("senmp: terminated ")
    if out.exists():
        assert last.endswith(f"resume with: senmp resume {out}")
        assert Run.resume(out).run()["final_population_sha256"] == reference


def test_a_signal_inside_the_compiler_waits_for_it_to_return():
    """The mechanism: a frame of numba/llvmlite on the stack postpones the interrupt, which
    comes within RETRY_SECONDS of the compiler returning; a deferred section likewise."""
    numba_frame = {"__name__": "numba.core.compiler"}
    before = signal.getsignal(signal.SIGINT)
    with interrupts.handling():
        exec(compile("import os, signal\nos.kill(os.getpid(), signal.SIGINT)\nx = 1",
                     "<numba>", "exec"), numba_frame)  # no KeyboardInterrupt in there
        with pytest.raises(KeyboardInterrupt):
            time.sleep(10 * interrupts.RETRY_SECONDS)
        with pytest.raises(interrupts.Terminated):
            with interrupts.deferred():
                os.kill(os.getpid(), signal.SIGTERM)
                reached = True
        assert reached
    assert signal.getsignal(signal.SIGINT) is before


@pytest.mark.parametrize("command", ["run", "resume"])
def test_a_signal_held_while_the_directory_is_set_up_says_how_to_resume(tmp_path, monkeypatch,
                                                                         capsys, command):
    """A Ctrl-C arriving while the run directory is created (or a resume set up) is held until
    that is done; the run directory then exists, so the message must say how to resume it."""
    from senmp.cli import main
    from senmp.run import loop

    out = tmp_path / "d"
    if command == "resume":
        assert main(["run", str(XOR), "--epochs", "1", "--seed", "1", "--out", str(out),
                     "--quiet"]) == 0
    real_init = loop.Run.__init__

    def init(self, *args, **kwargs):
        real_init(self, *args, **kwargs)
        os.kill(os.getpid(), signal.SIGINT)

    monkeypatch.setattr(loop.Run, "__init__", init)
    argv = (["run", str(XOR), "--epochs", "2", "--seed", "1", "--out", str(out), "--quiet"]
            if command == "run" else ["resume", str(out), "--quiet"])
    assert main(argv) == 130
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert last.endswith(f"resume with: senmp resume {out}"), last
    from senmp.run.lock import DirectoryLock

    assert out.resolve() not in DirectoryLock._held  # the command gave its directory up


def test_a_signal_while_a_generation_is_recorded_waits_for_its_checkpoint(tmp_path, monkeypatch,
                                                                          capsys):
    """Ctrl-C in the middle of writing the checkpoint (there, inside the zip writer of
    ``np.savez``) is held until the generation is recorded and reported: the message names the
    generation the checkpoint holds, and nothing half-written complains at exit."""
    from senmp.cli import main
    from senmp.run.records import RunDirectory

    real = RunDirectory.write_checkpoint
    calls = {"n": 0}

    def write(self, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 3:  # generation 2 (after the generation-0 and generation-1 ones)
            os.kill(os.getpid(), signal.SIGINT)
        return real(self, *args, **kwargs)

    monkeypatch.setattr(RunDirectory, "write_checkpoint", write)
    out = tmp_path / "d"
    assert main(["run", str(XOR), "--epochs", "50", "--seed", "1", "--out", str(out),
                 "--quiet"]) == 130
    err = capsys.readouterr().err
    assert err.strip().splitlines()[-1] == (f"senmp: interrupted after generation 2; resume "
                                            f"with: senmp resume {out}")
    monkeypatch.setattr(RunDirectory, "write_checkpoint", real)
    with Run.resume(out) as again:
        assert again.generation == 2
