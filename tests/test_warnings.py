"""Warnings on the command line: each distinct one once, as one plain ``senmp: warning:`` line
(no source location, no colour), and none where senmp already counts the condition."""

from __future__ import annotations

import os
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np

import senmp
from senmp.cli import plain_warnings
from senmp.config import load_config
from senmp.model.genome import SIGMA, X, diameters
from senmp.model.network import NetworkSpec
from senmp.model.weights import lateral_weights

ROOT = Path(__file__).resolve().parents[1]
SRC = Path(senmp.__file__).resolve().parents[1]


def test_each_warning_is_one_plain_line_shown_once(capsys):
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        with plain_warnings():
            for _ in range(3):
                warnings.warn("\x1b[33mWARN: The obs is not\n within the space.\x1b[0m",
                              UserWarning, stacklevel=1)
            warnings.warn("overflow encountered in square", RuntimeWarning, stacklevel=1)
    assert capsys.readouterr().err == (
        "senmp: warning: UserWarning: The obs is not within the space.\n"
        "senmp: warning: RuntimeWarning: overflow encountered in square\n")


def test_weights_that_overflow_raise_no_numpy_warning():
    """The networks' weights are NaN/inf and the tasks count them as failed: NumPy's own
    overflow and invalid-value notes would only repeat that."""
    config = load_config(ROOT / "examples/thesis/xor.xml")
    spec = NetworkSpec.from_config(config.network)
    pop = np.zeros((3, spec.n, 6))
    pop[..., SIGMA] = 0.05
    pop[0, :, SIGMA] = 1e-320  # dist²/σ overflows
    pop[1, 0, X] = 1e200  # the diameter overflows
    pop[2, :, SIGMA] = -1.0  # exp of a positive distance overflows
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        wf, wr = lateral_weights(spec, pop)
        d = diameters(pop)
    assert np.isinf(d[1]) and not np.all(np.isfinite(wf[1]))


def test_a_run_whose_weights_overflow_prints_only_senmp_lines(tmp_path):
    text = (ROOT / "examples/thesis/xor.xml").read_text()
    start = text.index("offsetsigma='")
    end = text.index("'", start + len("offsetsigma='")) + 1
    (tmp_path / "x.xml").write_text(text[:start] + "offsetsigma='1e-320'" + text[end:])
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    done = subprocess.run([sys.executable, "-m", "senmp.cli", "run", "x.xml", "--epochs", "2",
                           "--quiet", "--seed", "1", "--out", "r"], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert all(line.startswith("senmp: ") for line in done.stderr.splitlines()), done.stderr
    assert "Warning" not in done.stderr
