"""Table 1's adaptation and real-world networks as files that validate and run unchanged."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from senmp.cli import main
from senmp.config import load_config
from senmp.run import load_run

THESIS = Path(__file__).parents[2] / "examples" / "thesis"
SHAPES = {  # file: (inputs, hidden layers, outputs, bias), Table 1
    "adaptation-30.xml": (11, (30, 30), 4, 2),
    "adaptation-20.xml": (11, (20, 20), 4, 2),
    "navigation-real.xml": (13, (40,), 4, 0),
}


@pytest.mark.parametrize("name", sorted(SHAPES))
def test_the_file_has_table_1s_network(name):
    cfg = load_config(THESIS / name)
    n_in, hidden, n_out, bias = SHAPES[name]
    layers = cfg.network.layers
    assert [la.size for la in layers] == [n_in, *hidden, n_out]
    assert [la.function for la in layers] == ["linear", *["pulsed"] * len(hidden), "pulsed"]
    assert cfg.network.biasnodes == bias
    system = cfg.system
    assert system.sonarcount + system.infrared + system.bumpers == n_in
    if name.startswith("adaptation"):
        assert (system.world, system.nextworld, system.changeafter) == (
            "corridor-turns", "corridor-obstacles", 200)


@pytest.mark.parametrize("name", sorted(SHAPES))
def test_the_file_runs_two_generations(tmp_path, name, capsys):
    assert main(["validate", str(THESIS / name)]) == 0
    out = tmp_path / "r"
    assert main(["run", str(THESIS / name), "--epochs", "2", "--seed", "1", "--out", str(out),
                 "--quiet"]) == 0
    rec = load_run(out)
    assert rec.fitness.shape[0] == 2 and np.isfinite(rec.fitness).all()
    assert rec.fitness.max() > 0  # the integrate-and-fire outputs drive the wheels
