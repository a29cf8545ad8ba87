"""Run hooks: the events a run calls, their order against its records and checkpoint, what a
logger needs to continue across a resume, and the run state a checkpoint holds."""

from __future__ import annotations

import dataclasses
import io
import json

import numpy as np
import pytest

import senmp
from senmp.errors import RunError
from senmp.run import Hook, Run, RunState, load_run
from stop_at import StopAt


@pytest.fixture
def xor(thesis_file):
    return senmp.load_config(thesis_file("xor")).with_epochs(6)


def _checkpointed(run) -> int:
    """The generation the run directory's checkpoint holds right now."""
    with np.load(run.directory.path / "checkpoint.npz") as z:
        return json.loads(str(z["run_header"]))["generation"]


class Log(Hook):
    """A logger: every event, and each generation's statistics by step."""

    def __init__(self) -> None:
        self.events: list[tuple] = []
        self.steps: dict[int, dict[str, float]] = {}

    def start_of_run(self, run):
        self.events.append(("start", run.generation, run.resumed, _checkpointed(run)))

    def before_generation(self, run, generation):
        self.events.append(("before", generation))

    def after_generation(self, run, result):
        self.events.append(("after", result.generation, _checkpointed(run)))
        self.steps[result.generation] = result.scalars

    def end_of_run(self, run, summary):
        written = (run.directory.path / "summary.json").exists()
        self.events.append(("end", summary["generations"], written))

    def interrupted(self, run, error):
        self.events.append(("interrupted", type(error).__name__))


def test_a_hook_sees_each_event_once_in_order_after_the_records(xor, tmp_path):
    log = Log()
    run = Run(xor, seed=1, out=tmp_path / "r")
    run.hooks.insert(0, log)  # first of the user's hooks: the records still come before it
    summary = run.run()
    n = summary["generations"]
    assert n >= 3
    expected = [("start", 0, False, 0)]
    for g in range(1, n + 1):
        expected += [("before", g), ("after", g, g)]  # generation g checkpointed when seen
    assert log.events == [*expected, ("end", n, True)]


def test_a_logger_continues_a_resumed_run_without_repeating_a_step(xor, tmp_path):
    """What issue 22's loggers rely on: the start generation and ``resumed`` at the start,
    then only generations that were never handed to a hook, with the statistics of
    ``generations.csv`` and no file read."""
    d = tmp_path / "r"
    first = Log()
    with pytest.raises(KeyboardInterrupt):
        Run(xor, seed=1, out=d, hooks=[first, StopAt(3)]).run()
    assert first.events[-1] == ("interrupted", "KeyboardInterrupt")
    assert not any(e[0] == "end" for e in first.events)
    second = Log()
    summary = Run.resume(d, hooks=[second]).run()
    assert second.events[0] == ("start", 3, True, 3)
    assert sorted(first.steps) == [1, 2, 3]
    assert sorted(second.steps) == list(range(4, summary["generations"] + 1))
    columns = load_run(d).generations
    for g, scalars in {**first.steps, **second.steps}.items():
        assert set(scalars) == set(columns) - {"generation"}
        for name, value in scalars.items():
            assert value == columns[name][g - 1], (g, name)


def test_a_failed_run_calls_interrupted_with_its_error(xor, tmp_path):
    class Broken(Hook):
        def after_generation(self, run, result):
            raise RunError("the logger's server is gone")

    log = Log()
    with pytest.raises(RunError, match="server is gone"):
        Run(xor, seed=1, out=tmp_path / "r", hooks=[Broken(), log]).run()
    assert log.events == [("start", 0, False, 0), ("before", 1), ("interrupted", "RunError")]


def test_an_object_with_some_hook_methods_still_works_and_one_with_none_is_refused(xor):
    seen = []

    class Old:  # not derived from Hook: only the methods it has are called
        def after_generation(self, run, result):
            seen.append(result.generation)

    summary = Run(xor, seed=1, hooks=[Old()]).run()
    assert seen == list(range(1, summary["generations"] + 1))

    class Misnamed:
        def on_generation(self, run, result):  # never called: refused rather than ignored
            pass

    with pytest.raises(RunError, match="has none of the methods start_of_run, "
                                       "before_generation") as exc:
        Run(xor, seed=1, hooks=[Misnamed()]).run()
    assert "\n" not in str(exc.value)


def test_the_run_state_is_the_checkpoints_run_header(xor, tmp_path):
    d = tmp_path / "r"
    with pytest.raises(KeyboardInterrupt):
        Run(xor, seed=1, out=d, hooks=[StopAt(2)]).run()
    with np.load(d / "checkpoint.npz") as z:
        header = json.loads(str(z["run_header"]))
    assert list(header) == [f.name for f in dataclasses.fields(RunState)]  # the file format
    state = RunState.from_header(header, d, seed=1, recorded=2)
    assert state.to_header() == header and state.generation == 2 and state.epochs == 6


def test_a_checkpoint_from_before_the_epochs_were_recorded_resumes(xor, tmp_path):
    whole = Run(xor, seed=1, out=tmp_path / "w").run()
    d = tmp_path / "old"
    with pytest.raises(KeyboardInterrupt):
        Run(xor, seed=1, out=d, hooks=[StopAt(3)]).run()
    with np.load(d / "checkpoint.npz") as z:
        arrays = {k: z[k] for k in z.files}
    header = json.loads(str(arrays["run_header"]))
    del header["epochs"]
    arrays["run_header"] = np.array(json.dumps(header))
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    (d / "checkpoint.npz").write_bytes(buf.getvalue())
    resumed = Run.resume(d)
    assert resumed.state.epochs is None and resumed.generation == 3
    again = resumed.run()
    assert again["final_population_sha256"] == whole["final_population_sha256"]
    assert again["epochs"] == whole["epochs"]
