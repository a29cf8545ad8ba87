"""Plotting is an optional extra: the core and the command line start without Matplotlib, and a
plotting command without it says how to install it, in one line."""

from __future__ import annotations

import subprocess
import sys
import textwrap


def run_python(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True,
                          text=True, timeout=120)


def test_core_and_cli_do_not_import_matplotlib() -> None:
    done = run_python("""
        import sys
        import senmp, senmp.run, senmp.tasks, senmp.analysis.clusters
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
