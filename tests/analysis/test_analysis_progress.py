"""One progress display for a whole analysis: plain lines off a terminal, a Rich bar on one."""

from __future__ import annotations

import io

from senmp.analysis.chapter8 import Options, design
from senmp.analysis.runner import AnalysisProgress


def _row(seed: int, solved: bool, how: str = "new") -> dict:
    return {"seed": seed, "solved": solved, "solved_generation": 7 if solved else None,
            "generations": 7 if solved else 10, "sweep_run": how}


def test_plain_lines_count_the_runs_of_every_row() -> None:
    d = design("population", Options(values=["2", "4"], runs=2))
    stream = io.StringIO()
    progress = AnalysisProgress("population", d.cases, 2, stream=stream, rich=False)
    progress(d.cases[1], _row(1, True))
    progress(d.cases[0], _row(2, False, "reused"))
    lines = stream.getvalue().splitlines()
    assert lines == [
        "senmp: population [1/4] dpnv 4 seed 1: solved in generation 7; this row 1/2 done, "
        "1 solved",
        "senmp: population [2/4] dpnv 2 seed 2: not solved in 10 generations (finished "
        "earlier); this row 1/2 done, 0 solved",
    ]
    assert progress.count_text() == "dpnv 2 1/2 (0)  dpnv 4 1/2 (1)"


def test_the_rich_bar_shows_all_runs_and_the_per_row_counts() -> None:
    d = design("population", Options(values=["2", "4"], runs=2))
    stream = io.StringIO()
    progress = AnalysisProgress("population", d.cases, 2, stream=stream, rich=True)
    progress(d.cases[0], _row(1, True))
    progress.stop()
    text = stream.getvalue()
    assert "1/4" in text and "dpnv 2 1/2 (1)" in text and "senmp:" not in text
