"""``<doublepolesystem norecurrent='true'>``: §6.2's DPNV variant with the recurrent weights 0."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from senmp.config import config_to_xml, load_config, loads_config
from senmp.errors import ConfigError
from senmp.model import initial_population, lateral_weights
from senmp.model.genome import FEEDBACK
from senmp.model.network import NetworkSpec
from senmp.tasks import make_task

DPNV = Path(__file__).resolve().parents[2] / "examples/thesis/dpnv.xml"


def _ensemble(config, seed: int = 3) -> np.ndarray:
    """A spread-out ensemble with feedback, so that every kind of weight is non-zero."""
    spec = NetworkSpec.from_config(config.network)
    rng = np.random.default_rng(seed)
    pop = initial_population(12, spec.n, rng, lambda_=0.3)
    pop[..., FEEDBACK] = rng.uniform(-1, 1, pop.shape[:2])
    return pop


def test_the_thesis_file_keeps_its_recurrent_weights() -> None:
    config = load_config(DPNV)
    assert config.system.norecurrent is False
    task = make_task(config)
    pop = _ensemble(config)
    wf, wr = task.weights(pop)
    ref_f, ref_r = lateral_weights(task.spec, pop)
    assert np.array_equal(wf, ref_f) and np.array_equal(wr, ref_r)
    assert np.count_nonzero(wr) > 0


def test_norecurrent_zeroes_the_recurrent_weights_only() -> None:
    base = load_config(DPNV)
    config = loads_config(config_to_xml(base.with_system(norecurrent=True)), "<test>")
    assert config.system.norecurrent is True
    task, plain = make_task(config), make_task(base)
    pop = _ensemble(config)
    wf, wr = task.weights(pop)
    assert not wr.any()
    assert np.array_equal(wf, plain.weights(pop)[0])
    # the episodes differ from the thesis file's: the switch reaches the evaluation
    draws = task.draw(len(pop), np.random.default_rng(0))
    zeroed = task.evaluate(pop, draws).fitness
    assert not np.array_equal(zeroed, plain.evaluate(pop, draws).fitness)
    # the replay of a network (figures) uses the same weights as its evaluation
    best = int(np.argmax(zeroed))
    steps = len(task.trajectory(pop[best], 200, theta1=float(draws[best]))) - 1
    assert steps == min(200, int(zeroed.max()))


def test_norecurrent_is_checked_like_any_attribute(tmp_path) -> None:
    text = DPNV.read_text().replace("nonmarkov='true'", "nonmarkov='true' norecurrent='maybe'")
    path = tmp_path / "bad.xml"
    path.write_text(text)
    with pytest.raises(ConfigError, match="norecurrent"):
        load_config(path)
