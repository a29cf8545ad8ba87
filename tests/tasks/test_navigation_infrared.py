"""Infrared proximity sensors (Fig. 44): readings contact/d, 1 at contact, 0 beyond 0.5 m."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from senmp.config import loads_config
from senmp.errors import ConfigError
from senmp.model.genome import TAU, initial_population
from senmp.model.kernel import network_step
from senmp.model.network import NetworkSpec
from senmp.model.weights import lateral_weights
from senmp.tasks.base import make_task
from senmp.tasks.navigation import Simulator, load_world
from senmp.tasks.navigation.robot import RobotSpec
from senmp.tasks.navigation.world import parse_world

THESIS = Path(__file__).parents[2] / "examples" / "thesis" / "navigation.xml"
BOX = parse_world("start 1 1.5 0\npolygon 0 0 4 0 4 3 0 3\n", "box.world")


def sim_at(x: float, y: float, heading: float = 0.0, infrared: int = 3) -> Simulator:
    return Simulator(BOX, RobotSpec(infrared=infrared), pose=(x, y, heading))


def test_a_wall_ahead_at_known_distances():
    """Robot at x, facing the wall x = 4: the centre sensor's rim is 4 − x − 0.2 m away, the
    ±22.5° sensors' rays 0.5/cos 22.5° − 0.2 m (for x = 3.5)."""
    inputs = sim_at(3.5, 1.5).inputs()
    ir = inputs[7:10]
    side = 0.5 / math.cos(math.radians(22.5)) - 0.2
    np.testing.assert_allclose(ir, [0.05 / side, 0.05 / 0.3, 0.05 / side], rtol=1e-12)
    assert inputs.size == 7 + 3 + 2
    assert sim_at(3.79, 1.5).inputs()[8] == 1.0  # 1 cm from the rim: at contact
    assert sim_at(3.2, 1.5).inputs()[8] == 0.0  # 0.6 m: beyond the 0.5 m range
    assert sim_at(1.0, 1.5).inputs()[7:10].tolist() == [0.0, 0.0, 0.0]


def test_left_sensor_and_order():
    """Nine sensors −90°…+90°, rightmost first: the last one looks left at the wall y = 3."""
    inputs = sim_at(2.0, 2.6, infrared=9).inputs()
    ir = inputs[7:16]
    assert ir[-1] == pytest.approx(0.05 / 0.2, rel=1e-12)
    assert ir[0] == 0.0  # right: 2.4 m to y = 0


def test_no_infrared_leaves_the_inputs_as_they_were():
    a = Simulator(BOX, RobotSpec(), pose=(3.5, 2.6, 0.3)).inputs()
    assert a.size == 9 and np.array_equal(a[7:], [0.0, 0.0])


def config(infrared: int = 3, size: int = 12):
    text = THESIS.read_text().replace("configs='48'", "configs='4'")
    text = text.replace("time='200'", f"time='40' infrared='{infrared}'")
    text = text.replace("size='9' type='input'", f"size='{size}' type='input'")
    return loads_config(text, "ir-test.xml")


def test_the_input_size_check_counts_the_infrared_sensors():
    with pytest.raises(ConfigError, match="12 sensory inputs.*7 sonars, 3 infrared, 2 bumpers"):
        config(3, 9)
    with pytest.raises(ConfigError, match="infrared"):
        loads_config(THESIS.read_text().replace("time='200'", "time='5' infrared='3' "
                                                "connect='true'"), "x.xml")


def test_compiled_turns_match_the_simulator_loop():
    """The compiled generation against the Python loop over the simulator's inputs()."""
    cfg = config()
    spec = NetworkSpec.from_config(cfg.network)
    task = make_task(cfg, spec)
    pop = initial_population(4, spec.n, np.random.default_rng(2), lambda_=0.05)
    sim = Simulator(load_world("corridor-turns"), RobotSpec(infrared=3))
    ev = task.evaluate(pop)
    wf, wr = lateral_weights(spec, pop)
    v, y = np.zeros(spec.n), np.zeros(spec.n)
    out = spec.output_slice
    top = 200 * 0.00254
    for i in range(pop.shape[0]):
        for _ in range(cfg.system.time):
            network_step(spec.program, wf[i], wr[i], pop[i, :, TAU], v, y, sim.inputs())
            o = np.clip(y[out], -1, 1)
            sim.step(o[0] * top, o[1] * top)
    assert np.array_equal(task.robot.pose, sim.pose)
    assert np.array_equal(task.v, v) and np.array_equal(task.y, y)
    assert ev.fitness.shape == (4,)
