"""The installed package: ``python -m senmp``, ``py.typed``, and a read-only install.

The read-only test copies the package into a directory nobody may write, with a ``HOME`` that
cannot be written either, and runs senmp from there in a child process. Root ignores write
permission bits, so under root the child gives up the capability that lets it (Linux
``CAP_DAC_OVERRIDE``, dropped from the bounding set before ``exec``): the tree and ``HOME`` are
then really unwritable for it.
"""

from __future__ import annotations

import ctypes
import importlib.resources
import json
import os
import shutil
import stat
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

import senmp
from senmp import _numba_cache
from senmp.model.codegen import COMPILING_NOTICE

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src" / "senmp"

PR_CAPBSET_DROP = 24
CAP_DAC_OVERRIDE, CAP_DAC_READ_SEARCH = 1, 2


def test_python_m_senmp_runs_the_command_line():
    env = {**os.environ, "PYTHONPATH": str(SRC.parent)}
    done = subprocess.run([sys.executable, "-m", "senmp", "--version"], capture_output=True,
                          text=True, env=env, timeout=120)
    assert done.returncode == 0, done.stderr
    assert senmp.__version__ in done.stdout
    bad = subprocess.run([sys.executable, "-m", "senmp", "validate", str(ROOT / "nowhere.xml")],
                         capture_output=True, text=True, env=env, timeout=120)
    assert bad.returncode == 2  # the exit code of main() is the process's


def test_package_ships_py_typed():
    assert importlib.resources.files("senmp").joinpath("py.typed").is_file()
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert "py.typed" in project["tool"]["setuptools"]["package-data"]["senmp"]


# --- the Numba cache directory ------------------------------------------------------------


def test_cache_dir_left_alone_when_set(monkeypatch, tmp_path):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    assert _numba_cache.choose_cache_dir() is None


def test_user_cache_dir_first(monkeypatch, tmp_path):
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    assert _numba_cache.choose_cache_dir() == str(tmp_path / "cache" / "senmp" / "numba")


@pytest.mark.skipif(not hasattr(os, "getuid"), reason="POSIX ownership")
def test_foreign_or_shared_temp_dir_is_refused(monkeypatch, tmp_path):
    """A ``senmp-<uid>`` directory that others may write is not used (it could feed us compiled
    code); with no user cache either, Numba is left to its own choice."""
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    (tmp_path / "a-file").write_text("")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "a-file"))  # no directory can go here
    monkeypatch.setattr(_numba_cache.tempfile, "tempdir", str(tmp_path))
    shared = tmp_path / f"senmp-{os.getuid()}"
    shared.mkdir()
    shared.chmod(0o777)
    assert _numba_cache.choose_cache_dir() is None
    shared.chmod(0o700)
    assert _numba_cache.choose_cache_dir() == str(shared / "numba")


def _drop_dac_override() -> None:  # pragma: no cover - runs in the child before exec
    libc = ctypes.CDLL(None, use_errno=True)
    for cap in (CAP_DAC_OVERRIDE, CAP_DAC_READ_SEARCH):
        if libc.prctl(PR_CAPBSET_DROP, cap, 0, 0, 0) != 0:
            raise OSError(ctypes.get_errno(), "prctl(PR_CAPBSET_DROP)")


def _read_only_preexec():
    """How the child is made unable to write: nothing for a normal user, dropped capabilities
    for root; None when that is impossible here."""
    if not hasattr(os, "geteuid"):
        return None
    if os.geteuid() != 0:
        return lambda: None
    if not sys.platform.startswith("linux"):
        return None
    probe = subprocess.run([sys.executable, "-c", "import os; print(os.access('/', os.W_OK))"],
                           preexec_fn=_drop_dac_override, capture_output=True, text=True)
    if probe.returncode != 0:
        return None
    return _drop_dac_override


CHILD = """
import sys
import numpy as np
import senmp
from senmp.cli import main
from senmp.search import Senmp

config = senmp.load_config("xor.xml")
fitness = senmp.evaluate(config, Senmp.from_config(config, seed=1).ask(), seed=0)
assert fitness.shape == (24,) and np.all(np.isfinite(fitness)), fitness
sys.exit(main(["run", "xor.xml", "--epochs", "2", "--seed", "1", "--quiet", "--out", sys.argv[1]]))
"""


NUMBA_FIRST = """
import numba
import numpy as np
from senmp.tasks.double_pole import physics

state = np.zeros(6)
physics.act(state, 10.0)  # a cache=True kernel, compiled and cached
assert state[1] > 0.0
"""


def _make_read_only(path: Path) -> None:
    for p in [path, *path.rglob("*")]:
        p.chmod(p.stat().st_mode & ~(stat.S_IWUSR | stat.S_IWGRP | stat.S_IWOTH))


def test_imports_and_runs_from_a_read_only_install(tmp_path):
    """senmp imports, evaluates and runs with its tree and HOME unwritable and no
    NUMBA_CACHE_DIR (also when Numba was imported first); the compiled kernels, the generated
    kernel modules among them, are cached in the per-user temporary directory."""
    preexec = _read_only_preexec()
    if preexec is None:
        if os.environ.get("CI") == "true":
            pytest.fail("cannot make a directory read-only for a child process here")
        pytest.skip("cannot make a directory read-only for a child process here")
    tree, home, tmp, work = (tmp_path / d for d in ("tree", "home", "tmp", "work"))
    shutil.copytree(SRC, tree / "senmp", ignore=shutil.ignore_patterns("__pycache__"))
    home.mkdir()
    tmp.mkdir()
    work.mkdir()
    shutil.copy(ROOT / "examples" / "thesis" / "xor.xml", work / "xor.xml")
    _make_read_only(tree)
    _make_read_only(home)
    env = {k: v for k, v in os.environ.items()
           if not k.startswith(("NUMBA_", "XDG_", "PYTHON")) and k not in ("HOME", "TMPDIR")}
    env.update(HOME=str(home), TMPDIR=str(tmp), PYTHONPATH=str(tree),
               PYTHONDONTWRITEBYTECODE="1")
    errors = []
    try:
        for script, args in ((NUMBA_FIRST, []), (CHILD, [str(work / "run")]),
                             (CHILD, [str(work / "again")])):
            done = subprocess.run([sys.executable, "-c", script, *args], cwd=work, env=env,
                                  preexec_fn=preexec, capture_output=True, text=True,
                                  timeout=600)
            assert done.returncode == 0, done.stderr[-3000:]
            errors.append(done.stderr)
    finally:
        for p in [tree, home, *tree.rglob("*")]:
            p.chmod(p.stat().st_mode | stat.S_IWUSR)
    assert (work / "run" / "summary.json").is_file()
    cached = tmp / f"senmp-{os.getuid()}" / "numba"
    assert any(cached.rglob("*.nbi")), "the kernels were not cached in the temporary directory"
    assert any((cached / "senmp-kernels").glob("k*.py")), "no generated kernel module"
    assert not any(tree.rglob("__pycache__"))
    # the generated kernels compiled once: the second run loads them and computes the same
    assert COMPILING_NOTICE in errors[1] and COMPILING_NOTICE not in errors[2]
    summaries = [json.loads((work / d / "summary.json").read_text()) for d in ("run", "again")]
    assert summaries[0]["final_population_sha256"] == summaries[1]["final_population_sha256"]


def test_the_default_outputs_in_the_working_directory_are_ignored_by_git():
    """What senmp writes where it is run, when no ``--out`` is given, never shows up in
    ``git status`` of a clone: runs, figures of several runs, analyses, the report of several
    runs and the bench results."""
    from senmp.cli import _default_out, build_parser

    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    parser = build_parser()
    defaults = [_default_out("examples/thesis/xor.xml", 1) / "summary.json",
                Path("figures") / "fitness.png",  # senmp plot A B
                Path("analyses") / "population" / "table.md",  # senmp analysis population
                Path("report.html")]  # senmp report A B
    defaults += [Path(parser.parse_args(["bench", *argv]).out) / "runs.csv"
                 for argv in (["double-pole"], ["gymnasium", "--env", "CartPole-v1"],
                              ["ablation"])]
    for path in defaults:
        done = subprocess.run(["git", "-C", str(ROOT), "check-ignore", "--no-index", "-q",
                               str(path)], capture_output=True, text=True, timeout=60)
        assert done.returncode == 0, f"{path} is not in .gitignore ({done.stderr.strip()})"
