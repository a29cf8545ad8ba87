"""Plotting is an optional extra: the core and the command line start without Matplotlib, and a
plotting command without it says how to install it, in one line."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

THESIS = Path(__file__).resolve().parents[2] / "examples" / "thesis"


def run_python(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True,
                          text=True, timeout=120)


def test_core_and_cli_do_not_import_matplotlib() -> None:
    done = run_python("""
        import sys
        import senmp, senmp.run, senmp.tasks, senmp.model.clusters
        from senmp.cli import build_parser
        build_parser().parse_args(["plot", "somewhere", "--generations", "1,5"])
        print(sorted(m for m in ("matplotlib", "PIL", "imageio") if m in sys.modules))
    """)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]"


def test_plot_without_the_extra_is_a_one_line_error(tmp_path) -> None:
    done = run_python(f"""
        import sys
        for name in ("matplotlib", "matplotlib.figure", "matplotlib.backends.backend_agg"):
            sys.modules[name] = None  # as if the extra were not installed
        from senmp.cli import main
        sys.exit(main(["plot", {str(tmp_path)!r}, "--generations", "1,2"]))
    """)
    assert done.returncode != 0
    assert done.stderr.strip() == (
        "senmp: plotting needs the optional viz extra: pip install 'senmp[viz]'")


VIZ_MODULES = ("matplotlib", "PIL", "imageio", "imageio_ffmpeg")


def run_without(modules: tuple[str, ...], argv: list[str], cwd=None) -> subprocess.CompletedProcess:
    """``senmp ARGV`` in a fresh interpreter where ``modules`` cannot be imported, as on an
    install without their extra."""
    return subprocess.run([sys.executable, "-c", textwrap.dedent(f"""
        import sys
        for name in {modules!r}:
            sys.modules[name] = None  # as if the extra were not installed
        from senmp.cli import main
        sys.exit(main({argv!r}))
    """)], capture_output=True, text=True, timeout=120, cwd=cwd)


def _analysis_dir(tmp_path):
    d = tmp_path / "an-analysis"
    d.mkdir()
    (d / "analysis.json").write_text("{}")
    return d


@pytest.mark.parametrize(("argv", "what"), [
    (lambda t: ["plot", str(t)], "plotting"),
    (lambda t: ["report", str(t)], "the HTML report"),
    (lambda t: ["report", str(_analysis_dir(t))], "the HTML report"),
    (lambda t: ["report", str(t), str(t)], "the HTML report"),
    (lambda t: ["animate", str(t)], "the animation"),
    (lambda t: ["analysis", "population", "--runs", "1", "--epochs", "1",
                "--out", str(t / "a")], "the analysis figures"),
], ids=["plot", "report", "report-analysis", "report-several", "animate", "analysis"])
def test_every_viz_command_without_the_extra_is_one_line(tmp_path, argv, what) -> None:
    done = run_without(VIZ_MODULES, argv(tmp_path))
    assert done.returncode == 2, done.stderr
    assert done.stderr.strip() == (
        f"senmp: {what} needs the optional viz extra: pip install 'senmp[viz]'")
    assert not (tmp_path / "a").exists()  # the analysis stopped before its first run


@pytest.mark.parametrize("argv", [
    lambda t: ["run", str(THESIS / "xor.xml"), "--backend", "ray", "--out", str(t / "r"),
               "--quiet"],
    lambda t: ["analysis", "population", "--runs", "1", "--epochs", "1", "--backend", "ray",
               "--out", str(t / "r")],
], ids=["run", "analysis"])
def test_the_ray_backend_without_its_extra_is_one_line(tmp_path, argv) -> None:
    done = run_without(("ray",), argv(tmp_path))
    assert done.returncode == 2, done.stderr
    assert done.stderr.strip() == (
        "senmp: the Ray backend needs the optional ray extra: pip install 'senmp[ray]'")
    assert not (tmp_path / "r").exists()  # nothing written: a retry with the same --out runs


def test_resume_on_ray_without_its_extra_leaves_the_directory_as_it_was(tmp_path) -> None:
    """Asked for Ray, a resume refuses before it locks, cuts or runs anything, rather than
    continuing in this process."""
    from senmp.cli import main

    d = tmp_path / "r"
    assert main(["run", str(THESIS / "xor.xml"), "--epochs", "2", "--seed", "1",
                 "--out", str(d), "--quiet"]) == 0
    before = {p.name: (p.stat().st_size, p.stat().st_mtime_ns) for p in d.iterdir()}
    done = run_without(("ray",), ["resume", str(d), "--backend", "ray", "--quiet"])
    assert done.returncode == 2, done.stderr
    assert done.stderr.strip() == (
        "senmp: the Ray backend needs the optional ray extra: pip install 'senmp[ray]'")
    assert {p.name: (p.stat().st_size, p.stat().st_mtime_ns) for p in d.iterdir()} == before


def test_an_unchecked_import_of_an_optional_package_is_still_one_line() -> None:
    """The command line's last resort: an optional package that a path imports without a
    check is the same one line, never an internal error."""
    from senmp._optional import missing_extra_of

    exc = ModuleNotFoundError("No module named 'PIL'", name="PIL")
    assert str(missing_extra_of(exc)) == (
        "plotting needs the optional viz extra: pip install 'senmp[viz]'")
    assert missing_extra_of(ModuleNotFoundError("x", name="numpy_nope")) is None
