"""Ctrl-C during ``senmp analysis``: status 130, one line saying how to continue, and the same
command continues the analysis (finished runs reused, the interrupted one resumed)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

from senmp.analysis.chapter8 import Options, design
from senmp.analysis.runner import run_cases

ROOT = Path(__file__).resolve().parents[2]


def test_ctrl_c_ends_130_and_the_same_command_continues(tmp_path) -> None:
    out = tmp_path / "a"
    argv = ["analysis", "population", "--values", "8", "--runs", "3", "--epochs", "300",
            "--workers", "1", "--out", str(out)]
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    proc = subprocess.Popen([sys.executable, "-m", "senmp.cli", *argv], env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert proc.stderr is not None
    first = proc.stderr.readline()  # the first finished run
    proc.send_signal(signal.SIGINT)
    _, rest = proc.communicate(timeout=120)
    err = first + rest
    assert "[1/3]" in first, err
    assert proc.returncode == 130, err
    last = err.strip().splitlines()[-1]
    assert last == (f"senmp: interrupted during the population analysis (3 runs); continue "
                    f"it with the same command (--out {out})"), err
    assert "Traceback" not in err
    done = sorted(p.parent.name for p in out.glob("runs/*/seed-*/summary.json"))
    assert len(done) == 1 and not (out / "table.md").exists()
    d = design("population", Options(values=["8"], runs=3, epochs=300))
    seen: dict[int, str] = {}
    rows = run_cases(d.cases, d.seeds, out, workers=1,
                     progress=lambda case, row: seen.update({row["seed"]: row["sweep_run"]}))
    finished = int(done[0].split("-")[1])
    assert seen[finished] == "reused" and sorted(seen) == [1, 2, 3]
    assert "resumed" in seen.values() or list(seen.values()).count("new") == 2
    summaries = [json.loads(p.read_text()) for p in out.glob("runs/*/seed-*/summary.json")]
    assert len(summaries) == 3 and len(rows[d.cases[0].label]) == 3
