"""Loggers (``--log``, ``Run(loggers=...)``): every generation once, read back with the tools'
own readers, across an interruption and a resume — also one that stopped between a
generation's checkpoint and its logging — and bad input as one line."""

from __future__ import annotations

import csv
import json

import pytest

import senmp
from senmp.cli import main
from senmp.errors import SenmpError
from senmp.run import Hook, Run
from senmp.run.loggers import LOGGERS, Logger, make_logger
from stop_at import StopAt

EPOCHS = 6


@pytest.fixture
def xor(thesis_file):
    # stopifoptimal off: all EPOCHS generations run, solved or not
    return senmp.load_config(thesis_file("xor")).with_epochs(EPOCHS).with_system(
        stopifoptimal=False)


def _rows(run_dir) -> dict[int, dict[str, str]]:
    with open(run_dir / "generations.csv", newline="") as fh:
        return {int(r["generation"]): r for r in csv.DictReader(fh)}


def _tensorboard(logdir) -> dict[str, list[tuple[int, float]]]:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(logdir))
    acc.Reload()
    return {tag: [(e.step, e.value) for e in acc.Scalars(tag)] for tag in acc.Tags()["scalars"]}


class Crash(Hook):
    """Ends the process's run after generation ``g`` is recorded and checkpointed but before
    the hooks after it (the loggers) see it: a crash in between."""

    def __init__(self, g: int) -> None:
        self.g = g

    def after_generation(self, run, result) -> None:
        if result.generation == self.g:
            raise RuntimeError("the machine went down")


@pytest.mark.parametrize("stop", [StopAt(3), Crash(3)], ids=["ctrl-c", "crash-before-log"])
def test_tensorboard_holds_each_generation_once_across_a_resume(xor, tmp_path, stop):
    pytest.importorskip("tensorboardX")
    out, tb = tmp_path / "run", tmp_path / "tb"
    with pytest.raises((KeyboardInterrupt, RuntimeError)):
        Run(xor, seed=5, out=out, hooks=[stop], loggers=[f"tensorboard:{tb}"]).run()
    before = _tensorboard(tb / "run")
    # the hook that stops comes before the logger: generation 3 is checkpointed, not logged
    assert [s for s, _ in before["best_fitness"]] == [1, 2]
    Run.resume(out, loggers=[f"tensorboard:{tb}"]).run()
    scalars = _tensorboard(tb / "run")
    rows = _rows(out)
    for tag in ("best_fitness", "mean_fitness", "evaluations", "mean_diameter"):
        assert [s for s, _ in scalars[tag]] == list(range(1, EPOCHS + 1)), tag
        for step, value in scalars[tag]:  # float32 in the event file
            assert value == pytest.approx(float(rows[step][tag]), rel=1e-6)
    meta = json.loads((tb / "run" / "senmp-run.json").read_text())
    assert meta == {"run": str(out.resolve()), "last": EPOCHS}


def test_two_runs_of_one_name_get_two_folders(xor, tmp_path):
    pytest.importorskip("tensorboardX")
    tb = tmp_path / "tb"
    for where in ("a", "b"):
        Run(xor.with_epochs(2), seed=5, out=tmp_path / where / "run",
            loggers=[f"tensorboard:{tb}"]).run()
    assert sorted(p.name for p in tb.iterdir()) == ["run", "run-2"]
    assert [s for s, _ in _tensorboard(tb / "run-2")["best_fitness"]] == [1, 2]


def _mlflow(monkeypatch, tmp_path) -> str:
    pytest.importorskip("mlflow")
    monkeypatch.setenv("MLFLOW_ALLOW_FILE_STORE", "true")  # MLflow 3's file store, opted in
    return (tmp_path / "mlruns").as_uri()


def test_mlflow_holds_each_generation_once_across_a_resume(xor, tmp_path, monkeypatch):
    uri = _mlflow(monkeypatch, tmp_path)
    from mlflow.tracking import MlflowClient

    out = tmp_path / "run"
    with pytest.raises(RuntimeError):
        Run(xor, seed=5, out=out, hooks=[Crash(4)], loggers=[f"mlflow:{uri}"]).run()
    Run.resume(out, loggers=[f"mlflow:{uri}"]).run()
    client = MlflowClient(tracking_uri=uri)
    exp = client.get_experiment_by_name("senmp")
    runs = client.search_runs([exp.experiment_id])
    assert len(runs) == 1  # the resumed run continued the same MLflow run
    run = runs[0]
    assert run.info.status == "FINISHED" and run.data.tags["senmp.run"] == str(out.resolve())
    rows = _rows(out)
    for key in ("best_fitness", "mean_fitness", "evaluations"):
        history = client.get_metric_history(run.info.run_id, key)
        assert sorted(m.step for m in history) == list(range(1, EPOCHS + 1)), key
        assert all(m.value == float(rows[m.step][key]) for m in history)
    assert run.data.params["senmp.configs"] == str(xor.senmp.configs)
    assert run.data.params["seed"] == "5"
    assert run.data.tags["summary.solved"] in ("True", "False")
    names = {a.path for a in client.list_artifacts(run.info.run_id)}
    assert {"config.xml", "summary.json", "generations.csv", "champion-policy.json"} <= names
    local = client.download_artifacts(run.info.run_id, "champion-policy.json", str(tmp_path))
    policy = senmp.load_policy(local)  # the champion leaves with the run's record
    assert policy.provenance["run"] == str(out.resolve())


def test_an_interrupted_mlflow_run_is_marked_killed(xor, tmp_path, monkeypatch):
    uri = _mlflow(monkeypatch, tmp_path)
    from mlflow.tracking import MlflowClient

    with pytest.raises(KeyboardInterrupt):
        Run(xor, seed=5, out=tmp_path / "run", hooks=[StopAt(2)],
            loggers=[f"mlflow:{uri}"]).run()
    client = MlflowClient(tracking_uri=uri)
    (run,) = client.search_runs([client.get_experiment_by_name("senmp").experiment_id])
    assert run.info.status == "KILLED"


def test_the_command_line_logs_a_run_and_its_resume(xor, thesis_file, tmp_path, capsys):
    pytest.importorskip("tensorboardX")
    out, tb = tmp_path / "run", tmp_path / "tb"
    assert main(["run", str(thesis_file("xor")), "--seed", "3", "--epochs", "2", "--quiet",
                 "--out", str(tmp_path / "first"), "--log", f"tensorboard:{tb}"]) == 0, \
        capsys.readouterr()
    assert [s for s, _ in _tensorboard(tb / "first")["best_fitness"]][:1] == [1]
    with pytest.raises(KeyboardInterrupt):
        Run(xor, seed=3, out=out, hooks=[StopAt(3)], loggers=[f"tensorboard:{tb}"]).run()
    assert main(["resume", str(out), "--quiet", "--log", f"tensorboard:{tb}"]) == 0, \
        capsys.readouterr()
    steps = [s for s, _ in _tensorboard(tb / "run")["best_fitness"]]
    assert steps == list(range(1, EPOCHS + 1))


@pytest.mark.parametrize("text, message", [
    ("tensorboard", "expected KIND:TARGET"),
    ("wandb:proj", "unknown logger 'wandb' (known: tensorboard, mlflow"),
    ("tensorboard:", "expected KIND:TARGET"),
])
def test_a_bad_log_option_is_one_line(text, message):
    with pytest.raises(SenmpError, match=message.replace("(", r"\(")):
        make_logger(text)


def test_a_bad_log_option_creates_no_run_directory(thesis_file, tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["run", str(thesis_file("xor")), "--quiet", "--out", str(out),
                 "--log", "nosuch:x"])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("senmp: ") and len(err.strip().splitlines()) == 1
    assert not out.exists()


class Lines(Logger):
    """A logger of this test: one line per step in a text file."""

    def open(self, run, name):
        self.file = open(self.target, "a")  # noqa: SIM115
        return 0

    def scalars(self, step, values):
        self.file.write(f"{step} {values['best_fitness']}\n")

    def close(self, status):
        self.file.write(f"{status}\n")
        self.file.close()


def test_a_logger_registered_from_outside_the_package_is_used_by_the_command(
        thesis_file, tmp_path, capsys):
    LOGGERS.register("lines", Lines)
    try:
        target = tmp_path / "lines.txt"
        assert main(["run", str(thesis_file("xor")), "--seed", "3", "--epochs", "3",
                     "--quiet", "--out", str(tmp_path / "run"), "--log",
                     f"lines:{target}"]) == 0, capsys.readouterr()
        lines = target.read_text().splitlines()
        assert [ln.split()[0] for ln in lines[:-1]] == ["1", "2", "3"][:len(lines) - 1]
        assert lines[-1] == "finished"
    finally:
        LOGGERS.unregister("lines")


def test_a_sweep_logs_each_seed_apart(thesis_file, tmp_path, capsys):
    pytest.importorskip("tensorboardX")
    sweep, tb = tmp_path / "sweep", tmp_path / "tb"
    assert main(["sweep", str(thesis_file("xor")), "--seeds", "1-2", "--epochs", "2",
                 "--workers", "1", "--quiet", "--out", str(sweep),
                 "--log", f"tensorboard:{tb}"]) == 0, capsys.readouterr()
    for seed in (1, 2):
        steps = [s for s, _ in _tensorboard(tb / "sweep" / f"seed-{seed}")["best_fitness"]]
        assert steps == list(range(1, len(_rows(sweep / f"seed-{seed}")) + 1))


def test_a_logger_without_its_extra_names_it(monkeypatch, thesis_file, tmp_path, capsys):
    import sys

    monkeypatch.setitem(sys.modules, "tensorboardX", None)  # as if not installed
    code = main(["run", str(thesis_file("xor")), "--quiet", "--out", str(tmp_path / "run"),
                 "--log", "tensorboard:tb"])
    err = capsys.readouterr().err
    assert code == 2 and not (tmp_path / "run").exists()
    assert err.strip() == ("senmp: --log tensorboard:tb needs the optional tensorboard extra: "
                           "pip install 'senmp[tensorboard]'")


def test_an_analysis_logs_each_of_its_runs(tmp_path, capsys):
    pytest.importorskip("tensorboardX")
    tb = tmp_path / "tb"
    assert main(["analysis", "population", "--systems", "dpnv", "--values", "6", "--runs", "2",
                 "--epochs", "2", "--workers", "1", "--quiet", "--out", str(tmp_path / "an"),
                 "--log", f"tensorboard:{tb}"]) == 0, capsys.readouterr()
    folders = sorted(str(p.parent.relative_to(tb)) for p in tb.rglob("senmp-run.json"))
    assert folders == ["dpnv-configs=6/seed-1", "dpnv-configs=6/seed-2"]
    for folder in folders:
        assert [s for s, _ in _tensorboard(tb / folder)["best_fitness"]][:1] == [1]


def test_a_bad_log_option_on_an_analysis_runs_nothing(tmp_path, capsys):
    out = tmp_path / "an"
    assert main(["analysis", "population", "--systems", "dpnv", "--values", "6", "--runs", "1",
                 "--epochs", "2", "--quiet", "--out", str(out), "--log", "nosuch:x"]) == 2
    assert "unknown logger 'nosuch'" in capsys.readouterr().err and not out.exists()
