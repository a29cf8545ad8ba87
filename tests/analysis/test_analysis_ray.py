"""``senmp analysis --backend ray``: the runs as Ray tasks give the local pool's results."""

from __future__ import annotations

import json

import pytest

from senmp.analysis.chapter8 import Options, design
from senmp.commands.analysis import run_analysis

ray = pytest.importorskip("ray")


@pytest.fixture
def local_ray():
    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False)
    try:
        yield
    finally:
        ray.shutdown()


def _runs(directory):
    out = {}
    for path in sorted(directory.glob("runs/*/seed-*/summary.json")):
        s = json.loads(path.read_text())
        out[str(path.relative_to(directory))] = (s["final_population_sha256"], s["solved"],
                                                 s["generations"], s["evaluations"])
    return out


def test_ray_tasks_give_the_local_results(local_ray, tmp_path) -> None:
    d = design("population", Options(values=["2", "4"], runs=1, epochs=2))
    ray_result = run_analysis(d, tmp_path / "ray", workers=2, backend="ray", quiet=True)
    local_result = run_analysis(d, tmp_path / "local", workers=2, quiet=True)
    assert len(_runs(tmp_path / "ray")) == 2
    assert _runs(tmp_path / "ray") == _runs(tmp_path / "local")
    assert ray_result.table.csv() == local_result.table.csv()
    assert (tmp_path / "ray" / "table.md").read_text() == (
        tmp_path / "local" / "table.md").read_text()
