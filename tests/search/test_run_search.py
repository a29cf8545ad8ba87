"""The run loop drives any search: CMA-ES runs record, resume exactly and sweep like SENMP."""

from __future__ import annotations

import io
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import senmp
from senmp.run import Run, load_run
from senmp.run.records import CHECKPOINT
from senmp.run.sweep import sweep
from senmp.search.cmaes import CmaEs
from stop_at import StopAt

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "cmaes" / "xor-cmaes.xml"
RECORDS = ("ensembles.f64", "fitness.f64", "generations.csv")


@pytest.fixture
def cmaes_xor():
    return senmp.load_config(EXAMPLE).with_senmp(configs=16).with_epochs(20)


def _strip(summary):
    """A summary without its timing and the sweep's bookkeeping (first_run, sweep_run)."""
    return {k: v for k, v in summary.items()
            if k not in ("wall_seconds", "first_run", "sweep_run")}



def test_the_example_is_a_cmaes_run_of_the_thesis_xor(thesis_file):
    example, thesis = senmp.load_config(EXAMPLE), senmp.load_config(thesis_file("xor"))
    assert example.senmp.method == "cmaes"
    assert example.with_senmp(method=thesis.senmp.method) == thesis


def test_cmaes_run_resumes_exactly_after_an_interruption(cmaes_xor, tmp_path):
    whole = Run(cmaes_xor, seed=4, out=tmp_path / "whole").run()
    assert isinstance(Run(cmaes_xor, seed=4).search, CmaEs)
    cut = Run(cmaes_xor, seed=4, out=tmp_path / "cut", hooks=[StopAt(7)])
    with pytest.raises(KeyboardInterrupt):
        cut.run()
    resumed = Run.resume(tmp_path / "cut")
    assert resumed.generation == 7 and resumed.search.generation == 7
    assert _strip(resumed.run()) == _strip(whole)
    for name in RECORDS:
        assert (tmp_path / "cut" / name).read_bytes() == (tmp_path / "whole" / name).read_bytes()
    assert whole["method"] == "cmaes" and whole["generations"] == 20
    again = Run.resume(tmp_path / "whole")  # finished: nothing more, the same summary
    assert _strip(again.run()) == _strip(whole)
    rec = load_run(tmp_path / "whole")
    assert rec.ensembles.shape == (20, 16, 5, 6) and rec.fitness.shape == (20, 16)
    assert rec.generations["best_fitness"].max() == whole["best_fitness"]


def test_checkpoints_of_the_earlier_format_still_resume(thesis_file, tmp_path):
    """Before the search protocol a checkpoint held ``search_population`` + header."""
    xor = senmp.load_config(thesis_file("xor")).with_epochs(12)
    whole = Run(xor, seed=3).run()
    with pytest.raises(KeyboardInterrupt):
        Run(xor, seed=3, out=tmp_path / "old", hooks=[StopAt(5)]).run()
    path = tmp_path / "old" / CHECKPOINT
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["search_population"] = arrays.pop("search__population")
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    path.write_bytes(buf.getvalue())
    assert _strip(Run.resume(tmp_path / "old").run()) == _strip(whole)


def test_sweep_runs_cmaes_seeds(cmaes_xor, tmp_path):
    config = cmaes_xor.with_senmp(configs=6).with_epochs(5)
    rows = sweep(config, [1, 2], tmp_path / "sw", workers=1)["runs"]
    assert [r["method"] for r in rows] == ["cmaes", "cmaes"]
    assert _strip(rows[1]) == _strip(Run(config, seed=2).run())
    assert rows[0]["final_population_sha256"] != rows[1]["final_population_sha256"]


def test_cli_cmaes_run_resumes_identically_after_ctrl_c(tmp_path):
    """``senmp run`` with method='cmaes', SIGINT after some generations, ``senmp resume``."""
    epochs = 400
    out = tmp_path / "cli"
    cmd = [sys.executable, "-m", "senmp.cli", "run", str(EXAMPLE), "--seed", "9",
           "--epochs", str(epochs), "--out", str(out), "--quiet"]
    proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    csv = out / "generations.csv"
    while time.time() < deadline and proc.poll() is None:
        if csv.exists() and len(csv.read_text().splitlines()) > 10:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    if proc.returncode == 0:
        pytest.skip("the run finished before it could be interrupted")
    assert proc.returncode == 130 and "senmp resume" in err and "Traceback" not in err
    done = len(csv.read_text().splitlines()) - 1
    assert 0 < done < epochs
    subprocess.run([sys.executable, "-m", "senmp.cli", "resume", str(out), "--quiet"],
                   check=True)
    resumed = json.loads((out / "summary.json").read_text())
    whole = Run(senmp.load_config(EXAMPLE).with_epochs(epochs), seed=9).run()
    assert _strip(resumed) == _strip(whole)
