"""`senmp sweep`: what ran is recorded, several --vary, continuing a sweep, its lock, the
first run's wall time apart, and one line for a bad --out."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import senmp
from senmp.cli import main
from senmp.run import Hook, Run
from senmp.run.records import load_run

ROOT = Path(__file__).resolve().parents[2]
XOR = ROOT / "examples/thesis/xor.xml"


def _rows(d: Path) -> dict[int, dict]:
    return {r["seed"]: r for r in json.loads((d / "sweep.json").read_text())["runs"]}


def test_epochs_are_recorded_so_a_seed_config_repeats_the_run(tmp_path, capsys):
    out = tmp_path / "sw"
    assert main(["sweep", str(XOR), "--seeds", "1-2", "--epochs", "6", "--workers", "1",
                 "--out", str(out)]) == 0
    summary = json.loads((out / "seed-2/summary.json").read_text())
    assert summary["epochs"] == 6 == summary["generations"]
    config = senmp.load_config(out / "seed-2/config.xml")
    assert config.epochs == 6 and config.senmp.seed == 2
    again = Run(config).run()  # rerunning the recorded config.xml repeats the run
    assert again["final_population_sha256"] == summary["final_population_sha256"]
    err = capsys.readouterr().err
    assert "[1/2]" in err and "[2/2]" in err and "[3/" not in err
    stats = json.loads((out / "sweep.json").read_text())["statistics"]
    # one worker: its first run (compiling) is apart from the other's wall time
    assert stats["first_run_wall_seconds"]["n"] == 1 and stats["wall_seconds"]["n"] == 1
    assert sorted(r["first_run"] for r in _rows(out).values()) == [False, True]


def test_several_vary_give_the_cross_product_counted_over_all_runs(tmp_path, capsys):
    out = tmp_path / "grid"
    assert main(["sweep", str(XOR), "--seeds", "1", "--epochs", "2", "--workers", "1",
                 "--vary", "configs=12,24", "--vary", "normalizephase=true,false",
                 "--out", str(out), "--quiet"]) == 0
    dirs = sorted(p.name for p in out.iterdir() if p.is_dir())
    assert dirs == ["configs=12,normalizephase=false", "configs=12,normalizephase=true",
                    "configs=24,normalizephase=false", "configs=24,normalizephase=true"]
    for name in dirs:
        config = senmp.load_config(out / name / "seed-1/config.xml")
        assert config.senmp.configs == int(name[8:10])
        assert config.senmp.normalizephase == name.endswith("true")
    assert main(["sweep", str(XOR), "--seeds", "1", "--epochs", "2", "--workers", "1",
                 "--vary", "configs=12", "--vary", "configs=24", "--out",
                 str(tmp_path / "twice")]) == 2
    assert "varied twice" in capsys.readouterr().err


def test_vary_a_layer_size(tmp_path, capsys):
    out = tmp_path / "sizes"
    assert main(["sweep", str(XOR), "--seeds", "1", "--epochs", "2", "--workers", "1",
                 "--vary", "layer1.size=3,5", "--out", str(out), "--quiet"]) == 0
    for size in (3, 5):
        config = senmp.load_config(out / f"layer1.size={size}" / "seed-1/config.xml")
        assert [layer.size for layer in config.network.layers][1] == size
        record = load_run(out / f"layer1.size={size}" / "seed-1")
        assert record.spec.n == size + 3  # the run's neurons: 2 inputs, 1 output, no bias
    for bad, says in (("layer0.size=3", "feeds 2 sensory inputs"),
                      ("layer7.size=3", "no layer id '7'"), ("layer1.size=0", "not a layer size")):
        assert main(["sweep", str(XOR), "--seeds", "1", "--epochs", "2", "--vary", bad,
                     "--out", str(tmp_path / "bad")]) == 2
        err = capsys.readouterr().err
        assert err.startswith("senmp: ") and says in err and err.count("\n") == 1


def test_sweeping_into_its_out_again_continues_the_sweep(tmp_path, capsys):
    xor = senmp.load_config(XOR).with_epochs(8)
    out = tmp_path / "sw"
    assert main(["sweep", str(XOR), "--seeds", "1", "--epochs", "8", "--workers", "1",
                 "--out", str(out), "--quiet"]) == 0
    first = (out / "seed-1/summary.json").read_text()

    class Stop(Hook):
        def after_generation(self, run, result):
            if result.generation == 3:
                raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):  # seed 2 interrupted after generation 3
        Run(xor, seed=2, out=out / "seed-2", hooks=[Stop()]).run()
    capsys.readouterr()
    assert main(["sweep", str(XOR), "--seeds", "1-3", "--epochs", "8", "--workers", "1",
                 "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "[1/3] seed 1" in err and "(finished earlier)" in err and "(resumed)" in err
    rows = _rows(out)
    assert [rows[s]["sweep_run"] for s in (1, 2, 3)] == ["reused", "resumed", "new"]
    assert (out / "seed-1/summary.json").read_text() == first  # not rerun
    for s in (2, 3):
        assert rows[s]["final_population_sha256"] == Run(xor, seed=s).run()[
            "final_population_sha256"]
    # another configuration in the same directory: refused, one line
    assert main(["sweep", str(XOR), "--seeds", "1-3", "--epochs", "9", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "a sweep of another configuration" in err[0]


def test_a_non_empty_directory_that_is_no_sweep_is_refused(tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("mine")
    for vary in ([], ["--vary", "configs=12"]):
        assert main(["sweep", str(XOR), "--seeds", "1", "--out", str(tmp_path), *vary]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith(f"senmp: {tmp_path}: the directory is not")
    assert sorted(p.name for p in tmp_path.iterdir()) == [".lock", "notes.txt"]


def test_a_second_sweep_on_one_directory_exits_2_naming_the_pid(tmp_path, capsys):
    out = tmp_path / "sw"
    out.mkdir()
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys, time\nfrom senmp.run.lock import DirectoryLock\n"
         f"DirectoryLock({str(out)!r}).acquire()\nprint('held', flush=True)\ntime.sleep(60)"],
        env=dict(os.environ, PYTHONPATH=str(ROOT / "src")), stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        assert main(["sweep", str(XOR), "--seeds", "1", "--out", str(out)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and f"process {holder.pid}" in err[0]
    finally:
        holder.kill()
        holder.wait()


@pytest.mark.parametrize("case", ["file", "under-a-file", "unwritable"])
def test_a_bad_out_is_one_line_exit_2(tmp_path, capsys, monkeypatch, case):
    blocker = tmp_path / "f"
    blocker.write_text("")
    out = {"file": blocker, "under-a-file": blocker / "x", "unwritable": tmp_path / "ro/x"}[case]
    if case == "unwritable":
        (tmp_path / "ro").mkdir(mode=0o500)
        if os.geteuid() == 0:  # root writes anywhere: the refusal a user would get, simulated
            real_mkdir = Path.mkdir

            def refuse(self, *args, **kwargs):
                if str(self).startswith(str(tmp_path / "ro")):
                    raise PermissionError(13, "Permission denied", str(self))
                return real_mkdir(self, *args, **kwargs)

            monkeypatch.setattr(Path, "mkdir", refuse)
    assert main(["sweep", str(XOR), "--seeds", "1", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"senmp: {out}")


def test_a_sweep_recorded_before_attributes_were_added_continues(tmp_path, capsys):
    """A config.xml an earlier version wrote leaves out the attributes added since (at their
    defaults): the same configuration, so the sweep continues; a changed value is refused."""
    out = tmp_path / "sw"
    args = ["sweep", str(XOR), "--seeds", "1", "--epochs", "3", "--workers", "1", "--quiet"]
    assert main([*args, "--out", str(out)]) == 0
    recorded = out / "config.xml"
    text = recorded.read_text()
    older = (text.replace("\n         crossover='1.0'", "").replace("\n         restart='0'", "")
             .replace("\n         restartdiameter='0.0'", ""))
    assert older != text and "restart" not in older
    recorded.write_text(older)
    assert main([*args, "--seeds", "1-2", "--out", str(out)]) == 0
    assert sorted(_rows(out)) == [1, 2] and recorded.read_text() == older
    recorded.write_text(older.replace("lambda='0.01'", "lambda='0.02'"))
    assert main([*args, "--out", str(out)]) == 2
    assert "a sweep of another configuration" in capsys.readouterr().err


def test_a_vary_sweep_writes_one_table_across_its_values(tmp_path, capsys):
    """vary.md, vary.csv and vary.json at the top level, one row per value; the two wall-time
    rows are explained; the same command again continues (the table is no stranger there)."""
    out = tmp_path / "vary"
    argv = ["sweep", str(XOR), "--seeds", "1-2", "--epochs", "40", "--workers", "1",
            "--vary", "configs=12,24", "--out", str(out)]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert printed.count("wall_seconds: the runs after each worker's first") == 2
    assert f"results: {out / 'vary.md'}, {out / 'vary.csv'}, {out / 'vary.json'}" in printed
    with open(out / "vary.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["value"] for r in rows] == ["configs=12", "configs=24"]
    summary = json.loads((out / "vary.json").read_text())
    for row, label in zip(rows, ("configs=12", "configs=24"), strict=True):
        stats = json.loads((out / label / "sweep.json").read_text())["statistics"]
        assert int(row["runs"]) == stats["runs"] == 2 and int(row["solved"]) == stats["solved"]
        assert int(row["generations_n"]) == stats["solved_generation"]["n"]
        assert summary["statistics"][label] == stats
    md = (out / "vary.md").read_text().splitlines()
    assert md[0].startswith("| value | solved | generations mean ± sd | median |")
    assert md[2].startswith(f"| configs=12 | {rows[0]['solved']}/2 |")
    assert main([*argv, "--quiet"]) == 0  # continued: every run reused
