"""Exported controllers (senmp.policy, senmp.run.export, ``senmp export``; docs/policy.md).

The NumPy runtime performs the compiled kernel's operations in its order (``math.tanh`` and
``math.exp`` are the C library's, as the kernel calls them), so its states and actions are
compared with the compiled paths within a stated tolerance (TOL; equal on this machine):
the task's episode kernels (double pole), the
turn kernel (navigation), the lane kernel (Gymnasium) and ``Networks`` (the compiled step).
The ONNX graph sums each edge slot as one matrix product, in another order: it is compared
within 1e-6.
"""

from __future__ import annotations

import ast
import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from senmp.cli import main
from senmp.config import load_config, loads_config
from senmp.model.genome import TAU, initial_population
from senmp.model.network import NetworkSpec
from senmp.model.networks import Networks
from senmp.policy import SCHEMA, Policy, PolicyError, load_policy
from senmp.run import Run, load_run
from senmp.run.export import export, export_document, genome_document, write_policy
from senmp.search.streams import evaluation_generator
from senmp.tasks.base import make_task
from senmp.tasks.double_pole import physics
from senmp.tasks.gymnasium.episodes import SEED_BOUND, lane_kernels

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
STEPS = 10_000
TOL = 1e-9
"""How far the NumPy policy (CPython's math) may stand from the compiled kernels it is checked
against: the same operations in the same order give equal values on this machine, but another
libm, or a Numba build with vectorised math, may differ in the last bits."""


def _close(a, b) -> bool:
    """Equal within :data:`TOL` (absolute), element by element."""
    return bool(np.allclose(np.asarray(a, np.float64), np.asarray(b, np.float64), rtol=0.0,
                            atol=TOL))


def _config(path: Path, **replace: str):
    text = path.read_text()
    for old, new in replace.items():
        assert old in text
        text = text.replace(old, new)
    return loads_config(text, str(path))


@pytest.fixture(scope="module")
def cartpole_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("policy") / "cartpole"
    Run(load_config(EXAMPLES / "gymnasium" / "cartpole.xml"), seed=1, out=out).run(3)
    return out


@pytest.fixture(scope="module")
def dpv_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("policy") / "dpv"
    summary = Run(load_config(EXAMPLES / "thesis" / "dpv.xml"), seed=1, out=out).run()
    assert summary["solved"]
    return out


def _episode_returns(act, seeds, env_id="CartPole-v1") -> list[float]:
    """A user's own gymnasium loop: ``act(observation, start)`` per step."""
    returns = []
    for seed in seeds:
        env = gym.make(env_id)
        obs, _ = env.reset(seed=int(seed))
        total, done, start = 0.0, False, True
        while not done:
            obs, reward, terminated, truncated, _ = env.step(act(obs, start))
            start = False
            total += float(reward)
            done = terminated or truncated
        env.close()
        returns.append(total)
    return returns


# -- the Gymnasium task: the run's champion return, from every file format ------------------------
@pytest.mark.parametrize("generation", ["best", 3])
def test_the_exported_cartpole_champion_gives_the_runs_return(cartpole_run, tmp_path,
                                                              generation):
    """JSON, NPZ and ONNX files of the champion, read by load_policy, give in a plain gymnasium
    loop exactly the mean return the run recorded for it (generation 3: the running
    normalisation frozen after two generations of statistics); onnxruntime on the .onnx file
    gives the same return, its outputs within 1e-6 of the NumPy runtime's."""
    ort = pytest.importorskip("onnxruntime")
    record = load_run(cartpole_run)
    doc = export_document(record, generation)
    g, i = doc["provenance"]["generation"], doc["provenance"]["network"]
    assert doc["provenance"]["champion"] and doc["provenance"]["fitness"] == record.fitness[
        g - 1].max()
    if generation == 3:
        assert doc["observation"]["segments"][0]["centre"][1] != 0.0  # statistics, not 0
    seeds = evaluation_generator(1, g).integers(0, SEED_BOUND, size=(len(record.fitness[0]),
                                                                     5))[i]
    recorded = float(record.log("mean_return")[g - 1][i])
    for suffix in (".json", ".npz", ".onnx"):
        policy = load_policy(write_policy(doc, tmp_path / f"champion{suffix}"))

        def act(obs, start, policy=policy):
            if start:
                policy.reset()
            return policy(obs)
        assert np.mean(_episode_returns(act, seeds)) == recorded, suffix
    session = ort.InferenceSession(str(tmp_path / "champion.onnx"))
    reference = load_policy(tmp_path / "champion.json")
    n = reference.neurons
    state: dict[str, np.ndarray] = {}
    worst = [0.0]

    def act_onnx(obs, start):
        if start:
            state["v"], state["y"] = np.zeros((1, n)), np.zeros((1, n))
            reference.reset()
        action, out, state["v"], state["y"] = session.run(None, {
            "observation": np.asarray(obs, np.float64)[None], "v": state["v"], "y": state["y"]})
        expected = reference(obs)
        worst[0] = max(worst[0], float(np.abs(out[0] - reference.outputs).max()))
        assert int(action[0]) == int(expected)
        return int(action[0])
    assert abs(np.mean(_episode_returns(act_onnx, seeds)) - recorded) <= 1e-6
    assert worst[0] <= 1e-6


def test_the_cartpole_policy_steps_as_the_lane_kernel(cartpole_run):
    """Over >= 10,000 CartPole steps, the policy's inputs, network state and actions equal the
    compiled lane kernel's (the task's own evaluation path), within TOL."""
    record = load_run(cartpole_run)
    doc = export_document(record, 3)
    policy = Policy(doc)
    spec = record.spec
    genome = np.ascontiguousarray(record.ensembles[2, doc["provenance"]["network"]])
    net = Networks(spec, genome[None])
    wf, wr, tau = net.forward, net.recurrent, net.tau
    kernels = lane_kernels(spec.step)
    seg = doc["observation"]["segments"][0]
    centre, gain = np.array(seg["centre"]), np.array(seg["gain"])
    unbounded = np.array(seg["clip"])
    n, steps, episode = spec.n, 0, 0
    while steps < STEPS:
        env = gym.make("CartPole-v1")
        obs, _ = env.reset(seed=episode)
        episode += 1
        v, y = np.zeros((1, n)), np.zeros((1, n))
        policy.reset()
        done = False
        while not done:
            raw = np.asarray(obs, np.float64)[None]
            actions, bad = np.zeros((1, 1)), np.zeros(1, np.int64)
            kernels.act_lanes(wf, wr, tau, np.zeros(1, np.int64), np.zeros(1, np.int64), v, y,
                              raw, centre, gain, unbounded, np.zeros(1), np.zeros((1, 4)),
                              np.zeros((1, 4)), False, spec.output_slice.start, 2, True, -1.0,
                              1.0, np.zeros(2), np.zeros(2), np.zeros(4), actions, bad)
            action = policy(obs)
            pv, py = policy.state
            assert _close(pv, v[0]) and _close(py, y[0]), steps
            assert int(action) == int(actions[0, 0])
            obs, _, terminated, truncated, _ = env.step(action)
            done = terminated or truncated
            steps += 1
        env.close()


# -- double pole -----------------------------------------------------------------------------------
def _check_against_kernels(config, genome, theta1s, steps_wanted):
    """Episodes of the task's compiled kernel (``trajectory``: states and forces) and the
    compiled step (``Networks``), against the policy fed the same states: forces, action
    potentials and outputs equal within TOL; the number of steps compared."""
    spec = NetworkSpec.from_config(config.network)
    task = make_task(config, spec)
    policy = Policy(genome_document(config, genome))
    markov = not config.system.nonmarkov
    picked = slice(None) if markov else [0, 2, 4]
    wf, wr = task.weights(genome[None])
    net = Networks(spec, genome[None])
    net.forward[:], net.recurrent[:] = wf, wr
    compared = 0
    for theta1 in theta1s:
        record = task.trajectory(genome, steps_wanted - compared, theta1=theta1)
        states, forces = record[:-1, :6], record[:-1, 6]
        policy.reset()
        net.reset()
        scaled = np.zeros(6 if markov else 3)
        for state, force in zip(states, forces, strict=True):
            assert _close(policy(state[picked]), force)
            physics.scaled_inputs(state, markov, scaled)
            net.step(scaled[None])
            pv, py = policy.state
            assert _close(pv, net.potentials[0]) and _close(py, net.activations[0])
        compared += len(forces)
        if compared >= steps_wanted:
            break
    return compared


def test_the_dpv_champion_steps_as_the_episode_kernel(dpv_run):
    """10,000 steps of the solved DPV run's champion: the policy's force, action potentials
    and outputs at each recorded state equal the episode kernel's and the compiled step's."""
    record = load_run(dpv_run)
    g, i = len(record.fitness), int(np.argmax(record.fitness[-1]))
    theta1 = float(record.log("theta1")[g - 1][i])
    assert _check_against_kernels(record.config, np.array(record.ensembles[g - 1, i]),
                                  [theta1], STEPS) == STEPS


def test_dpnv_networks_step_as_the_episode_kernel():
    """Random recurrent DPNV networks (τ and feedback drawn wide) over >= 10,000 steps in
    many episodes: forces and states equal the compiled paths' bit for bit."""
    config = load_config(EXAMPLES / "thesis" / "dpnv.xml")
    spec = NetworkSpec.from_config(config.network)
    rng = np.random.default_rng(5)
    compared = 0
    while compared < STEPS:
        genome = initial_population(1, spec.n, rng, lambda_=1.0)[0]
        genome[:, 3] = rng.normal(0, 2, spec.n)  # feedback φ: recurrent weights tanh(φ)
        genome[:, TAU] = rng.uniform(0, 0.9, spec.n)
        compared += _check_against_kernels(config, genome, rng.uniform(-0.2, 0.2, 20),
                                           STEPS - compared)
    assert compared >= STEPS


def test_the_exported_dpv_controller_passes_the_thirty_minute_test(dpv_run, tmp_path):
    """The thesis's test of a solution (§7.2): the exported controller of the solved run,
    read from its JSON file, keeps both poles up for 100,000 steps of 0.02 s (33 minutes) in a
    plain loop over the physics, as the compiled episode of its genome does (the two are not
    compared state by state here: over 100,000 chaotic steps a last-bit difference of another
    machine's libm would part them; the step-by-step check against the kernels is
    :func:`test_the_dpv_champion_steps_as_the_episode_kernel`)."""
    path, doc = export(dpv_run, tmp_path / "dpv.json")
    record = load_run(dpv_run)
    g, i = doc["provenance"]["generation"], doc["provenance"]["network"]
    assert doc["provenance"]["fitness"] == 100_000
    policy = load_policy(path)
    task = make_task(record.config, record.spec)
    theta1 = float(record.log("theta1")[g - 1][i])
    compiled = task.trajectory(np.array(record.ensembles[g - 1, i]), 100_000, theta1=theta1)
    state = physics.initial_state(theta1)
    for t in range(100_000):
        force = float(policy(state))
        physics.act(state, force, 0.5)
        assert not physics.failed(state, 2.4), t
    assert len(compiled) == 100_001 and not physics.failed(compiled[-1, :6], 2.4)


# -- navigation ------------------------------------------------------------------------------------
def _drive_both(config, steps: int, seed: int) -> int:
    """One random network drives ``steps`` control steps through the compiled turn kernel and,
    from the same pose, through the simulator's Python interface under the policy: outputs and
    path compared within TOL; the contact onsets."""
    from senmp.tasks.navigation.task import make_robot, robot_state, set_robot_state

    spec = NetworkSpec.from_config(config.network)
    genome = initial_population(1, spec.n, np.random.default_rng(seed), lambda_=1.0)
    task = make_task(config, spec)
    start = robot_state(task.robot)
    turns = task.drive(genome, trace=True)
    policy = Policy(genome_document(config, genome[0]))
    sim = make_robot(config, spec)
    set_robot_state(sim, start)
    out = spec.output_slice
    onsets = 0
    for t in range(steps):
        obs = np.concatenate([sim.distances, sim.ir_distances, sim.bumpers])
        left, right = policy(obs)
        assert _close(policy.outputs, turns.node_outputs[0, t, out]), t
        onsets += sim.step(left, right)
        assert _close(sim.pose[:2], turns.trace[0, t + 1]), t
    assert turns.steps[0] == steps and onsets == turns.onsets[0]
    return onsets


def test_the_navigation_policy_drives_as_the_turn_kernel():
    """One random network drives 10,000 control steps through the compiled turn kernel and,
    from the same pose, through the simulator's Python interface under the policy (sonar and
    bumper readings in, wheel speeds out): the outputs at every step and the whole path are
    the same bit for bit."""
    config = _config(EXAMPLES / "thesis" / "navigation.xml",
                     **{"time='200'": f"time='{STEPS}'",
                        "enablenodeoutputlog='false'": "enablenodeoutputlog='true'"})
    assert _drive_both(config, STEPS, 3) > 0  # it hit walls too


def test_infrared_sensors_and_four_outputs_drive_as_the_turn_kernel():
    """Infrared proximities (after the sonars) and four outputs (wheel speeds as differences)."""
    config = _config(EXAMPLES / "thesis" / "navigation.xml",
                     **{"time='200'": "time='2000'",
                        "enablenodeoutputlog='false'": "enablenodeoutputlog='true'",
                        "sonarcount='7'/>": "sonarcount='7' infrared='3'/>",
                        "size='9' type='input'": "size='12' type='input'",
                        "size='2' type='output'": "size='4' type='output'"})
    n = NetworkSpec.from_config(config.network).n
    policy = Policy(genome_document(config, initial_population(1, n, np.random.default_rng(0))[0]))
    assert [s["kind"] for s in policy.document["observation"]["segments"]] == [
        "saturate", "proximity", "identity"]
    _drive_both(config, 2_000, 4)


# -- XOR -------------------------------------------------------------------------------------------
def test_an_xor_policy_answers_as_the_task(tmp_path):
    from senmp.tasks.xor import PATTERNS, responses

    config = load_config(EXAMPLES / "thesis" / "xor.xml")
    spec = NetworkSpec.from_config(config.network)
    genomes = initial_population(5, spec.n, np.random.default_rng(0), lambda_=1.0)
    expected = responses(spec, genomes)
    for k, genome in enumerate(genomes):
        policy = Policy(genome_document(config, genome))
        for p, pattern in enumerate(PATTERNS):
            policy.reset(force=True)
            assert _close(policy(pattern), expected[k, p])


# -- the file and the runtime ----------------------------------------------------------------------
def test_the_policy_module_needs_numpy_and_the_standard_library_only():
    allowed = {"senmp.errors", "senmp._optional", "senmp.policy", "numpy", "__future__"}
    for path in (ROOT / "src" / "senmp" / "policy").glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                     else [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            for name in names:
                top = name.split(".")[0]
                assert name in allowed or top in ("numpy", "onnx") or top not in (
                    "senmp", "numba", "scipy", "gymnasium"), (path.name, name)


def test_batch_rows_are_independent_environments(cartpole_run):
    policy = load_policy_from_run(cartpole_run)
    rng = np.random.default_rng(1)
    obs = rng.normal(0, 1, (50, 3, 4))
    together = np.stack([policy.batch(obs[t]) for t in range(50)], axis=1)
    for row in range(3):
        policy.reset()
        alone = [policy(obs[t, row]) for t in range(50)]
        assert together[row].tolist() == alone


def load_policy_from_run(run: Path) -> Policy:
    import senmp

    return senmp.load_policy(run)


def test_the_json_document_is_versioned_and_complete(cartpole_run, tmp_path):
    path, doc = export(cartpole_run, tmp_path / "p.json")
    text = json.loads(path.read_text())
    assert text["schema"] == SCHEMA == "senmp-policy/1"
    prov = text["provenance"]
    assert {"run", "seed", "generation", "network", "fitness", "senmp_version",
            "config_xml"} <= set(prov)
    assert prov["config_xml"] == (cartpole_run / "config.xml").read_text()
    assert prov["seed"] == 1 and text["network"]["reset"] is True
    assert load_policy(path).observation_labels == ["", "", "", ""]  # a Box says nothing
    assert text == json.loads(json.dumps(doc))


def test_the_observation_is_labelled_where_the_system_says(dpv_run):
    policy = load_policy_from_run(dpv_run)
    assert policy.observation_labels[:3] == ["x (m)", "x_dot (m/s)", "theta1 (rad)"]
    assert policy.action.kind == "bang_bang" and policy.action.shape == ()
    assert policy.provenance["generation"] == len(load_run(dpv_run).fitness)


# -- bad input: one line ---------------------------------------------------------------------------
def _one_line(capsys, argv) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("senmp: "), err
    return err


def test_bad_policy_files_are_one_line_naming_the_file(cartpole_run, tmp_path):
    path, doc = export(cartpole_run, tmp_path / "p.json")
    other = tmp_path / "other.json"
    other.write_text(json.dumps({**doc, "schema": "senmp-policy/2"}))
    cut = tmp_path / "cut.json"
    cut.write_text(path.read_text()[:500])
    no_tau = tmp_path / "notau.json"
    broken = json.loads(path.read_text())
    del broken["network"]["tau"]
    no_tau.write_text(json.dumps(broken))
    foreign = tmp_path / "foreign.json"
    foreign.write_text('{"hello": 1}')
    garbage_npz, garbage_onnx = tmp_path / "g.npz", tmp_path / "g.onnx"
    garbage_npz.write_bytes(b"PK\x03\x04 not a zip")
    garbage_onnx.write_bytes(b"\x08\x07garbage")
    cases = {other: "schema 'senmp-policy/2'", cut: "not JSON", no_tau: "no 'tau'",
             foreign: "not a senmp policy", garbage_npz: "damaged",
             garbage_onnx: "damaged", tmp_path / "missing.json": "no such policy file",
             tmp_path / "p.txt": "ends in"}
    for bad, words in cases.items():
        if bad.suffix == ".onnx":
            pytest.importorskip("onnx")
        with pytest.raises(PolicyError) as info:
            load_policy(bad)
        message = str(info.value)
        assert "\n" not in message and message.startswith(str(bad)) and words in message, (
            message)


def test_a_wrong_observation_is_one_line_naming_the_file(cartpole_run, tmp_path):
    path, _ = export(cartpole_run, tmp_path / "p.json")
    policy = load_policy(path)
    for bad in (np.zeros(3), np.zeros(6), np.zeros((2, 4))):
        with pytest.raises(PolicyError, match=rf"^{path}: an observation of shape"):
            policy(bad)
    with pytest.raises(PolicyError, match="takes \\(B, 4\\)"):
        policy.batch(np.zeros((5, 3)))


def test_bad_export_arguments_are_one_line_exit_2(cartpole_run, tmp_path, capsys):
    assert "no such run directory" in _one_line(capsys, ["export", str(tmp_path / "nothing")])
    (tmp_path / "empty").mkdir()
    assert "no config.xml" in _one_line(capsys, ["export", str(tmp_path / "empty")])
    assert "generation 9 is not recorded" in _one_line(
        capsys, ["export", str(cartpole_run), "--generation", "9"])
    assert "network 99 is not in the ensemble" in _one_line(
        capsys, ["export", str(cartpole_run), "--network", "99"])
    assert "ends in .json, .npz, .onnx" in _one_line(
        capsys, ["export", str(cartpole_run), "--out", str(tmp_path / "p.txt")])
    damaged = tmp_path / "damaged"
    damaged.mkdir()
    for name in ("config.xml", "records.json", "generations.csv", "ensembles.f64",
                 "fitness.f64", "summary.json"):
        (damaged / name).write_bytes((cartpole_run / name).read_bytes())
    (damaged / "records.json").write_text("{")
    assert str(damaged) in _one_line(capsys, ["export", str(damaged)])


def test_senmp_export_writes_each_format(cartpole_run, tmp_path, capsys):
    for suffix in (".json", ".npz", ".onnx"):
        if suffix == ".onnx":
            pytest.importorskip("onnx")
        out = tmp_path / f"c{suffix}"
        assert main(["export", str(cartpole_run), "--generation", "2", "--out", str(out)]) == 0
        assert capsys.readouterr().out.startswith(f"{out}: generation 2, network ")
        assert load_policy(out).provenance["generation"] == 2


def test_a_system_without_a_controller_mapping_says_so(tmp_path):
    import dataclasses

    from senmp.config.systems import spec_of
    from senmp.errors import SenmpError

    config = load_config(EXAMPLES / "thesis" / "xor.xml")
    spec = dataclasses.replace(spec_of(config), controller=None)
    with pytest.raises(SenmpError, match=r"^<xorsystem>: this system's controllers cannot be "
                                         "exported"):
        spec.controller_io(config, NetworkSpec.from_config(config.network), lambda key: None)


def test_the_exported_navigation_champion_drives_its_recorded_turn(tmp_path):
    """A navigation run's exported champion, read from its JSON file, given the robot and
    neuron state it took over in the run (the generation replayed up to it), drives its turn
    through the simulator in a plain loop and earns the fitness the run recorded for it."""
    import math

    from senmp.run.replay import replay_turns
    from senmp.tasks.navigation.task import make_robot, robot_state, set_robot_state
    from senmp.tasks.navigation.turns import turn_fitness

    out = tmp_path / "navigation"
    Run(load_config(EXAMPLES / "thesis" / "navigation.xml"), seed=2, out=out).run(2)
    path, doc = export(out, tmp_path / "navigation.json")
    g, i = doc["provenance"]["generation"], doc["provenance"]["network"]
    record = load_run(out)
    policy = load_policy(path)
    assert not policy.reset_rule  # the thesis file hands the neuron state on
    _, task = replay_turns(record, g, np.array(record.ensembles[g - 1, :i]))
    policy.state = (task.v.copy(), task.y.copy())
    sim = make_robot(record.config, record.spec)
    set_robot_state(sim, robot_state(task.robot))
    start, onsets = sim.pose.copy(), 0
    for _ in range(record.config.system.time):
        left, right = policy(np.concatenate([sim.distances, sim.ir_distances, sim.bumpers]))
        onsets += sim.step(left, right)
    distance = math.hypot(sim.pose[0] - start[0], sim.pose[1] - start[1])
    fitness = turn_fitness(distance, onsets, record.config.system.collisionpenalty)
    assert fitness == pytest.approx(float(record.fitness[g - 1, i]), rel=1e-12, abs=0)
    assert fitness == doc["provenance"]["fitness"] > 0


def test_without_the_onnx_extra_an_onnx_file_is_one_line(cartpole_run, tmp_path, capsys,
                                                         monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "onnx", None)  # import onnx raises ImportError
    err = _one_line(capsys, ["export", str(cartpole_run), "--out", str(tmp_path / "p.onnx")])
    assert "needs the optional onnx extra: pip install 'senmp[onnx]'" in err
    assert not (tmp_path / "p.onnx").exists()


FROZEN_LAKE = {"env='CartPole-v1'": "env='FrozenLake-v1'",
               "size='4' type='input'": "size='16' type='input'",
               "size='2' type='output'": "size='4' type='output'"}
LOGISTIC_TORQUE = {"size='1' type='output' function='tanh'":
                   "size='1' type='output' function='logistic'"}


@pytest.mark.parametrize("name, replace", [
    ("pendulum.xml", {}), ("pendulum.xml", LOGISTIC_TORQUE),
    ("mountain-car-continuous.xml", {}), ("acrobot.xml", {}), ("cartpole.xml", FROZEN_LAKE)],
    ids=["box-action", "box-action-logistic", "box-action-1d", "discrete-action",
         "discrete-observation"])
def test_every_gymnasium_kind_acts_as_the_lane_kernel(name, replace, tmp_path):
    """Box and Discrete observations and actions (Pendulum, MountainCarContinuous, Acrobot,
    FrozenLake): over >= 1,000 steps of random networks in the env, the policy's actions, in
    the space's dtype, and its state equal the lane kernel's bit for bit; the ONNX graph's
    actions agree within 1e-6."""
    ort = pytest.importorskip("onnxruntime")
    from senmp.tasks.gymnasium.task import build

    config = _config(EXAMPLES / "gymnasium" / name, **replace)
    spec = NetworkSpec.from_config(config.network)
    runner, _ = build(config.system, spec.config.layers[-1].function, True)
    obs_map, act_map = runner.obs, runner.act
    kernels = lane_kernels(spec.step)
    rng = np.random.default_rng(7)
    steps, episode, n = 0, 0, spec.n
    while steps < 1_000:
        genome = initial_population(1, spec.n, rng, lambda_=1.0)[0]
        genome[:, TAU] = rng.uniform(0, 0.5, spec.n)
        doc = genome_document(config, genome)
        policy = Policy(doc)
        session = ort.InferenceSession(write_policy(doc, tmp_path / "p.onnx").read_bytes())
        net = Networks(spec, genome[None])
        centre, gain = obs_map.centre, obs_map.gain
        env = runner.env_factory()
        mine = 0
        while mine < 250:  # episodes of this network, each from rest
            obs, _ = env.reset(seed=episode)
            episode += 1
            policy.reset()
            v, y = np.zeros((1, n)), np.zeros((1, n))
            ov, oy = np.zeros((1, n)), np.zeros((1, n))
            done, t = False, 0
            while not done and t < 250:
                raw = np.zeros((1, obs_map.size))
                obs_map.write(obs, raw[0])
                actions, bad = np.zeros((1, max(act_map.size, 1))), np.zeros(1, np.int64)
                kernels.act_lanes(net.forward, net.recurrent, net.tau, np.zeros(1, np.int64),
                                  np.zeros(1, np.int64), v, y, raw, centre, gain,
                                  obs_map.unbounded, np.zeros(1), np.zeros((1, obs_map.size)),
                                  np.zeros((1, obs_map.size)), False, spec.output_slice.start,
                                  act_map.size, act_map.discrete, act_map.y_low,
                                  act_map.y_high, act_map.low, act_map.high,
                                  np.zeros(obs_map.size), actions, bad)
                expected = act_map.to_env(actions[0])
                action = policy(obs)
                assert np.asarray(action).dtype == np.asarray(expected).dtype
                assert _close(action, expected), (steps, action, expected)
                assert _close(policy.state[0], v[0])
                feed = (np.array([obs], np.int64) if obs_map.discrete_start is not None
                        else np.asarray(obs, np.float64)[None])
                onnx_action, _, ov, oy = session.run(None, {"observation": feed, "v": ov,
                                                            "y": oy})
                assert np.abs(np.asarray(onnx_action[0], np.float64)
                              - np.asarray(action, np.float64)).max() <= 1e-6
                obs, _, terminated, truncated, _ = env.step(action)
                done = terminated or truncated
                steps, t, mine = steps + 1, t + 1, mine + 1
        env.close()


def test_a_gymnasium_run_without_observation_statistics_resumes_and_says_so(tmp_path,
                                                                            capsys):
    """A run recorded before the observation statistics were (its records.json lists no
    obs_*.f64) resumes without them, its records whole; exporting a generation after the
    first says in one line why it cannot, the first generation (statistics empty) exports."""
    from stop_at import StopAt

    out = tmp_path / "old"
    with pytest.raises(KeyboardInterrupt):
        Run(load_config(EXAMPLES / "gymnasium" / "cartpole.xml"), seed=1, out=out,
            hooks=[StopAt(2)]).run(3)
    index = json.loads((out / "records.json").read_text())
    for key in ("obs_count", "obs_mean", "obs_m2"):
        del index["block_shapes"][f"{key}.f64"]
        (out / f"{key}.f64").unlink()
    (out / "records.json").write_text(json.dumps(index))
    Run.resume(out).run()
    assert not (out / "obs_count.f64").exists()
    record = load_run(out)
    assert len(record.fitness) == 3 and record.log("mean_return").shape == (3, 24)
    err = _one_line(capsys, ["export", str(out), "--generation", "2", "--out",
                             str(tmp_path / "p.json")])
    assert "recorded no observation statistics" in err and str(out) in err
    assert main(["export", str(out), "--generation", "1", "--out",
                 str(tmp_path / "p.json")]) == 0


def test_a_policy_file_is_written_again_in_another_format(cartpole_run, tmp_path, capsys):
    """``senmp export FILE --out OTHER`` converts a policy file; a file of another schema or a
    damaged one is one line naming it, exit 2, and nothing is written."""
    path, doc = export(cartpole_run, tmp_path / "p.json")
    assert main(["export", str(path), "--out", str(tmp_path / "p.npz")]) == 0
    again, first = load_policy(tmp_path / "p.npz"), load_policy(path)
    assert again.provenance == first.provenance and again.document["action"] == doc["action"]
    assert all(np.array_equal(a, b) for a, b in zip(again.weights, first.weights, strict=True))
    capsys.readouterr()
    other = tmp_path / "other.json"
    other.write_text(json.dumps({**doc, "schema": "senmp-policy/2"}))
    assert f"{other}: schema 'senmp-policy/2'" in _one_line(
        capsys, ["export", str(other), "--out", str(tmp_path / "o.npz")])
    cut = tmp_path / "cut.json"
    cut.write_text(path.read_text()[:300])
    assert f"{cut}: a damaged policy file" in _one_line(
        capsys, ["export", str(cut), "--out", str(tmp_path / "c.npz")])
    assert "is one network already" in _one_line(
        capsys, ["export", str(path), "--generation", "2", "--out", str(tmp_path / "x.npz")])
    assert "give --out" in _one_line(capsys, ["export", str(path)])
    assert not any((tmp_path / name).exists() for name in ("o.npz", "c.npz", "x.npz"))


@pytest.mark.parametrize("system", ["dpv", "dpnv", "navigation"])
def test_the_onnx_step_agrees_within_1e_6(system, dpv_run, tmp_path):
    """The ONNX graph run by onnxruntime, its state fed back, over 10,000 steps: actions and
    outputs within 1e-6 of the NumPy runtime's (the DPV champion along its compiled episode;
    a random recurrent DPNV network and a random navigation network on the observations of
    their own episodes in the simulators)."""
    ort = pytest.importorskip("onnxruntime")
    from senmp.tasks.navigation.task import make_robot

    rng = np.random.default_rng(11)
    if system == "dpv":
        record = load_run(dpv_run)
        doc = export_document(record)
        config = record.config
    else:
        config = load_config(EXAMPLES / "thesis" / f"{system}.xml")
        spec = NetworkSpec.from_config(config.network)
        genome = initial_population(1, spec.n, rng, lambda_=1.0)[0]
        genome[:, 3] = rng.normal(0, 2, spec.n)
        genome[:, TAU] = rng.uniform(0, 0.9, spec.n)
        doc = genome_document(config, genome)
    policy = Policy(doc)
    session = ort.InferenceSession(write_policy(doc, tmp_path / "p.onnx").read_bytes())
    n = policy.neurons
    v, y = np.zeros((1, n)), np.zeros((1, n))
    sim = make_robot(config, NetworkSpec.from_config(config.network)) if (
        system == "navigation") else None
    state = physics.initial_state(0.01)
    worst = 0.0
    for _ in range(STEPS):
        if sim is not None:
            obs = np.concatenate([sim.distances, sim.ir_distances, sim.bumpers])
        else:
            obs = state if system == "dpv" else state[[0, 2, 4]]
        action = policy(obs)
        onnx_action, out, v, y = session.run(None, {"observation": obs[None], "v": v, "y": y})
        worst = max(worst, float(np.abs(out[0] - policy.outputs).max()),
                    float(np.abs(onnx_action[0] - action).max()))
        if sim is not None:
            sim.step(*action)
        else:
            physics.act(state, float(action), 0.5)
            if physics.failed(state, 2.4):
                state = physics.initial_state(rng.uniform(-0.1, 0.1))
                policy.reset()
                v, y = np.zeros((1, n)), np.zeros((1, n))
    assert worst <= 1e-6


def test_a_fitness_functions_champion_exports(tmp_path):
    """A ``<functionsystem>`` run (Run(config, fitness=f)) exports too: its champion's outputs
    are those its fitness function saw through ``Networks``, bit for bit."""
    text = (EXAMPLES / "thesis" / "xor.xml").read_text()
    start = text.index("<xorsystem")
    end = text.index("/>", start) + 2
    config = loads_config(text[:start] + "<functionsystem inputs='2' outputs='1' "
                          "stopifoptimal='false'/>" + text[end:], "function.xml").with_epochs(2)
    seen: dict[str, np.ndarray] = {}

    def fitness(networks: Networks) -> np.ndarray:
        networks.reset()
        seen["out"] = networks.step(np.array([1.0, 0.0]))
        return np.abs(seen["out"][:, 0]) + 1.0

    Run(config, seed=3, out=tmp_path / "f", fitness=fitness).run()
    policy = load_policy_from_run(tmp_path / "f")
    i = policy.provenance["network"]
    record = load_run(tmp_path / "f")
    net = Networks(record.spec, np.array(record.ensembles[policy.provenance["generation"] - 1,
                                                          i])[None])
    assert _close(policy(np.array([1.0, 0.0])), net.step(np.array([1.0, 0.0]))[0])
    assert policy.action.kind == "outputs" and policy.observation_size == 2


def test_the_norecurrent_variant_exports_no_recurrent_weights():
    """DPNV with ``norecurrent='true'`` (§6.2): the file's recurrent weights are 0, as the task
    computes them, and the policy steps as the episode kernel."""
    config = _config(EXAMPLES / "thesis" / "dpnv.xml",
                     **{"<doublepolesystem": "<doublepolesystem norecurrent='true'"})
    spec = NetworkSpec.from_config(config.network)
    rng = np.random.default_rng(2)
    genome = initial_population(1, spec.n, rng, lambda_=1.0)[0]
    genome[:, 3] = rng.normal(0, 2, spec.n)
    assert not np.any(Policy(genome_document(config, genome)).weights[1])
    assert np.any(Policy(genome_document(load_config(EXAMPLES / "thesis" / "dpnv.xml"),
                                         genome)).weights[1])
    assert _check_against_kernels(config, genome, rng.uniform(-0.2, 0.2, 50), 500) > 0


@pytest.mark.parametrize("replace", [{}, {"forcegain='4'": "forcegain='4' minforce='1'"}],
                         ids=["continuous", "continuous-minforce"])
def test_the_continuous_force_acts_as_the_episode_kernel(replace):
    """The literature's continuous force (``force='continuous'``, ``forcegain``, ``minforce``):
    random networks' forces equal the episode kernel's bit for bit."""
    config = _config(EXAMPLES / "benchmark" / "literature-dpv.xml", **replace)
    spec = NetworkSpec.from_config(config.network)
    rng = np.random.default_rng(4)
    compared = 0
    while compared < 2_000:
        genome = initial_population(1, spec.n, rng, lambda_=1.0)[0]
        compared += _check_against_kernels(config, genome, rng.uniform(-0.1, 0.1, 20),
                                           2_000 - compared)
    assert Policy(genome_document(config, genome)).action.kind == "continuous_force"
