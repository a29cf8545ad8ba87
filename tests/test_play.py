"""``senmp play``: a run's network or its exported file played on its task without evolving —
the double pole's 30-minute and 625-start tests, navigation with sonar rays in its video, a
Gymnasium env's return as the run recorded it — and its bad inputs, one line each."""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

import numpy as np
import pytest

from senmp.cli import main
from senmp.config import load_config, loads_config
from senmp.run import Run, load_run
from senmp.run.export import export
from senmp.tasks.base import make_task
from senmp.tasks.double_pole import gruau

ROOT = Path(__file__).parents[1]
EXAMPLES = ROOT / "examples"

pytest.importorskip("PIL")
from PIL import Image  # noqa: E402

from senmp.viz.play import RAY_COLOUR  # noqa: E402


@pytest.fixture(scope="module")
def dpv_run(tmp_path_factory) -> Path:
    """The thesis's DPV experiment, seed 1: solved in generation 38."""
    out = tmp_path_factory.mktemp("play") / "dpv"
    assert Run(load_config(EXAMPLES / "thesis" / "dpv.xml"), seed=1, out=out).run()["solved"]
    return out


@pytest.fixture(scope="module")
def nav_run(tmp_path_factory) -> Path:
    """Two generations of the thesis's navigation experiment, eight networks of 100 steps."""
    text = ((EXAMPLES / "thesis" / "navigation.xml").read_text()
            .replace("configs='48'", "configs='8'").replace("time='200'", "time='100'"))
    out = tmp_path_factory.mktemp("play") / "nav"
    Run(loads_config(text, "navigation.xml").with_seed(3), out=out).run(2)
    return out


@pytest.fixture(scope="module")
def cartpole_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("play") / "cartpole"
    Run(load_config(EXAMPLES / "gymnasium" / "cartpole.xml"), seed=1, out=out).run(2)
    return out


def _play(capsys, *argv: str) -> str:
    rc = main(["play", *map(str, argv)])
    out = capsys.readouterr()
    assert rc == 0, out.err
    return out.out


def _gif_frames(path: Path) -> list[np.ndarray]:
    with Image.open(path) as im:
        frames = []
        for k in range(im.n_frames):
            im.seek(k)
            frames.append(np.asarray(im.convert("RGB")))
    return frames


def test_play_a_solved_dpv_run_prints_both_tests_and_writes_a_video(dpv_run, tmp_path, capsys):
    """The champion's own episode balances the recorded 100,000 steps, the 30-minute test
    passes from the start the run drew for it, and the generalisation score is the task's own
    count for the champion's genome; the GIF decodes into many frames of a moving cart."""
    record = load_run(dpv_run)
    fitness = np.asarray(record.fitness)
    g, i = np.unravel_index(int(np.argmax(fitness)), fitness.shape)
    genome = np.array(record.ensembles[g, i])
    score = make_task(record.config, record.spec).generalisation_score(genome)
    theta1 = float(record.log("theta1")[g][i])
    video = tmp_path / "dpv.gif"
    out = _play(capsys, dpv_run, "--video", video)
    assert f"generation {g + 1} network {i} " in out
    assert re.search(r"^1  \S+  100000  2000$", out, re.M), out
    assert "mean balanced_steps: 100000" in out
    assert (f"30-minute test: passed, balanced 100000 of 100000 steps of 0.02 s from theta1 = "
            f"{theta1:.6g} rad") in out
    assert 0 <= score <= 625
    verdict = "passed" if score >= gruau.GENERALISATION_PASS else "failed"
    assert f"generalisation: {score} of 625 starts balanced for 1,000 steps ({verdict}" in out
    frames = _gif_frames(video)
    assert len(frames) == 501 and f"video: {video} (501 frames)" in out  # 20 s at 25 fps
    assert frames[0].shape == (320, 640, 3)
    assert any(not np.array_equal(frames[0], f) for f in frames[1:])


def test_play_with_seeded_episodes_and_an_mp4(dpv_run, tmp_path, capsys):
    """--seed draws the thesis's start angles (U[-1°, 1°]); the MP4 decodes."""
    from senmp.viz.animation import mp4_encoder

    out = _play(capsys, dpv_run, "--seed", 4, "--episodes", 3)
    rows = re.findall(r"^(\d)  (\S+)  (\d+)  ", out, re.M)
    assert [r[0] for r in rows] == ["1", "2", "3"]
    angles = [float(r[1]) for r in rows]
    assert len(set(angles)) == 3 and all(abs(a) <= 0.0174532 for a in angles)
    if mp4_encoder() is None:
        pytest.skip("no ffmpeg encoder")
    import imageio.v3 as iio

    video = tmp_path / "dpv.mp4"
    _play(capsys, dpv_run, "--episodes", 1, "--seed", 0, "--video", video)
    frames = iio.imread(video)
    assert frames.shape[0] > 1 and frames.shape[1:] == (320, 640, 3)


def test_play_a_navigation_run_draws_its_sonar_rays(nav_run, tmp_path, capsys):
    """The video shows the robot's sonar rays: pixels of their colour outside the legend, in
    every frame, and the robot moves between frames; distance and collisions are printed."""
    video = tmp_path / "nav.gif"
    out = _play(capsys, nav_run, "--video", video, "--duration", 5)
    assert "1 drive of 50 steps (5 s) from the start of corridor-turns" in out
    assert re.search(r"^1  [0-9.]+  [0-9.]+  \d+  ", out, re.M), out
    frames = _gif_frames(video)
    assert len(frames) == 51
    for frame in frames:
        body = frame[24:].astype(int)  # below the legend's swatches
        ray = (np.abs(body - np.array(RAY_COLOUR)).sum(axis=2) <= 30)
        assert ray.sum() > 20
    assert not np.array_equal(frames[0][24:], frames[-1][24:])


def test_the_navigation_distance_is_the_simulator_path_of_the_run_controller(nav_run,
                                                                             capsys):
    """The printed drive is the robot server controller's path through the simulator (the
    path senmp drive takes), in another world too."""
    from senmp.run.controller import controller_from_run
    from senmp.tasks.navigation import Simulator, load_world

    out = _play(capsys, nav_run, "--world", "corridor-obstacles", "--duration", 8)
    controller = controller_from_run(nav_run)
    sim = Simulator(load_world("corridor-obstacles"), controller.robot)
    start = sim.pose[:2].copy()
    onsets = 0
    for _ in range(80):
        onsets += sim.step(*controller(sim.distances, sim.bumpers))
    distance = float(np.hypot(*(sim.pose[:2] - start)))
    row = re.search(r"^1  (\S+)  \S+  (\d+)  ", out, re.M)
    assert row and float(row.group(1)) == pytest.approx(distance, rel=1e-5)
    assert int(row.group(2)) == onsets
    assert "corridor-obstacles" in out


def test_play_cartpole_prints_the_runs_champion_return(cartpole_run, tmp_path, capsys):
    """Without --seed the episodes are the run's own for the champion: the mean return is the
    one the run recorded for it; the video holds the env's own rgb_array frames."""
    pytest.importorskip("pygame")
    record = load_run(cartpole_run)
    fitness = np.asarray(record.fitness)
    g, i = np.unravel_index(int(np.argmax(fitness)), fitness.shape)
    recorded = float(np.asarray(record.log("mean_return")[g])[i])
    video = tmp_path / "cartpole.gif"
    out = _play(capsys, cartpole_run, "--video", video)
    assert "the run's own 5 episodes" in out
    assert f"mean return: {recorded:.6g}," in out
    frames = _gif_frames(video)
    first = int(re.search(r"^1  \d+  (\d+)  ", out, re.M).group(1))
    assert f"video: {video} ({first + 1} frames)" in out  # one per step and the last state
    assert 1 < len(frames) <= first + 1  # the GIF merges frames that repeat the one before
    assert frames[0].shape[2] == 3 and frames[0].shape[0] % 16 == 0


@pytest.mark.parametrize("which", ["dpv", "nav", "cartpole"])
def test_play_of_the_exported_file_equals_play_of_the_run(which, dpv_run, nav_run,
                                                          cartpole_run, tmp_path, capsys):
    run = {"dpv": dpv_run, "nav": nav_run, "cartpole": cartpole_run}[which]
    extra = ["--seed", "2", "--episodes", "2"] if which != "nav" else ["--duration", "6"]
    from_run = _play(capsys, run, *extra).splitlines()
    for suffix in (".json", ".npz"):
        path, _ = export(run, tmp_path / f"policy{suffix}")
        from_file = _play(capsys, path, *extra).splitlines()
        assert from_file[1:] == from_run[1:], suffix
        assert from_file[0].startswith(str(path))
    if which == "dpv":
        assert any(line.startswith("30-minute test:") for line in from_run)


def test_bad_play_inputs_are_one_line_exit_2(dpv_run, nav_run, tmp_path, capsys,
                                             monkeypatch):
    path, doc = export(dpv_run, tmp_path / "dpv.json")
    other = tmp_path / "other.json"
    other.write_text(json.dumps({**doc, "schema": "senmp-policy/9"}))
    bare = tmp_path / "bare.json"
    bare.write_text(json.dumps({**doc, "provenance": {}}))
    damaged = tmp_path / "damaged.npz"
    damaged.write_bytes(b"PK\x03\x04 not a zip")
    cases = [
        (["play", tmp_path / "missing"], f"{tmp_path / 'missing'}: no such run directory"),
        (["play", other], f"{other}: "),
        (["play", bare], f"{bare}: the policy has no provenance.config_xml"),
        (["play", damaged], f"{damaged}"),
        (["play", path, "--world", "corridor-turns"],
         "--world is for navigation controllers, this one is <doublepolesystem>"),
        (["play", path, "--generation", "3"], "a policy file is one network already"),
        (["play", dpv_run, "--generation", "999"], "generation 999 is not recorded"),
        (["play", nav_run, "--world", "no-such-world"], "unknown world 'no-such-world'"),
        (["play", nav_run, "--seed", "1"], "--seed is for the double pole's and Gymnasium's"),
        (["play", path, "--video", tmp_path / "out.avi"],
         f"{tmp_path / 'out.avi'}: a video ends in .gif or .mp4, not '.avi'"),
        (["play", path, "--video", tmp_path / "no" / "out.gif"], "no directory"),
    ]
    for argv, text in cases:
        rc = main([str(a) for a in argv])
        err = capsys.readouterr().err
        assert rc == 2, (argv, err)
        assert err.startswith("senmp: ") and text in err, (argv, err)
        assert err.count("\n") == 1, err
    with monkeypatch.context() as m:  # the viz extra missing: what to install, before playing
        m.setitem(sys.modules, "PIL", None)
        rc = main(["play", str(path), "--video", str(tmp_path / "x.gif")])
        err = capsys.readouterr()
        assert rc == 2 and err.out == ""
        assert err.err == "senmp: a video needs the optional viz extra: pip install 'senmp[viz]'\n"
    for argv in (["--episodes", "0"], ["--seed", "-1"], ["--network", "x"]):
        with pytest.raises(SystemExit) as exit_:
            main(["play", str(path), *argv])
        assert exit_.value.code == 2
        capsys.readouterr()


def test_play_an_xor_run_prints_the_tasks_responses(tmp_path, capsys):
    """The four patterns' outputs are the XOR task's own responses of the champion's genome;
    an XOR controller has no video (one line)."""
    from senmp.tasks.xor import PATTERNS, responses

    out_dir = tmp_path / "xor"
    Run(load_config(EXAMPLES / "thesis" / "xor.xml"), seed=1, out=out_dir).run(2)
    record = load_run(out_dir)
    fitness = np.asarray(record.fitness)
    g, i = np.unravel_index(int(np.argmax(fitness)), fitness.shape)
    expected = responses(record.spec, np.array(record.ensembles[g, i])[None])[0]
    out = _play(capsys, out_dir)
    rows = re.findall(r"^\d  (\S+)  (\S+)  (\S+)  (\S+)  (\S+)$", out, re.M)
    assert [(float(a), float(b)) for a, b, *_ in rows] == [tuple(p) for p in PATTERNS]
    outputs = np.array([float(r[3]) for r in rows])
    assert outputs == pytest.approx(expected[:, 0], rel=1e-5, abs=1e-12)
    mse = float(np.mean((expected[:, 0] - np.array([0.0, 1.0, 1.0, 0.0])) ** 2))
    assert f"mean squared_error: {mse:.6g}" in out
    rc = main(["play", str(out_dir), "--video", str(tmp_path / "x.gif")])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "an XOR controller has nothing to draw" in err


def test_a_users_own_double_pole_loop_is_plays_episode(dpv_run, tmp_path, capsys):
    """The exported DPV controller in a user's own ``gymnasium.make('senmp/DoublePole-v0')``
    loop (docs/policy.md) goes through the very states of the episode ``senmp play --seed 0``
    plays: the same start angle from the same seed, the same cart and forces, its states within
    1e-9 (the policy's NumPy step against the compiled one: equal on this machine, another
    libm may differ in the last bits)."""
    import gymnasium as gym

    import senmp
    from senmp.run.play import open_source
    from senmp.tasks.double_pole import physics

    path, _ = export(dpv_run, tmp_path / "dpv.json")
    out = _play(capsys, path, "--seed", 0, "--episodes", 1)
    theta1 = float(re.search(r"^1  (\S+)  100000  ", out, re.M).group(1))
    controller = senmp.load_policy(path)
    cart = gym.make("senmp/DoublePole-v0", markov=True, protocol="thesis")
    _, info = cart.reset(seed=0)
    assert info["state"][2] == pytest.approx(theta1, rel=1e-5)  # printed to 6 digits
    source = open_source(path)
    task = make_task(source.config, source.spec)
    played = task.trajectory_of(*controller.weights, controller.tau, 2000,
                                physics.initial_state(float(info["state"][2])))
    controller.reset()
    for t in range(2000):
        assert np.allclose(info["state"], played[t, :6], rtol=0.0, atol=1e-9), t
        force = controller(info["state"])
        assert force == played[t, 6]
        _, _, terminated, _, info = cart.step(0 if force > 0 else 1)
        assert not terminated
    cart.close()


def test_play_under_the_real_robots_conditions_drives_with_the_sim_to_real_model(
        nav_run, tmp_path, capsys):
    """``--sim-to-real FILE``: the champion drives FILE's world with its sim-to-real model
    (thesis §7.3.3), the drive of ``drive_world`` with the model on, episode k's noise seeded
    by k; the exported file's weights drive the same; a video is refused in one line."""
    from senmp.run.controller import controller_from_run
    from senmp.tasks.navigation.realworld import drive_world

    conditions = EXAMPLES / "navigation" / "real-world.xml"
    out = _play(capsys, nav_run, "--sim-to-real", conditions, "--duration", 20,
                "--episodes", 2)
    assert "with the sim-to-real model (sonarnoise" in out and "corridor-80m" in out
    drive = loads_config(load_config(nav_run / "config.xml").to_xml(), "x")
    real = load_config(conditions).system
    from senmp.tasks.navigation.spec import SIM_TO_REAL

    drive = drive.with_system(world=real.world, **{a: getattr(real, a) for a in SIM_TO_REAL})
    rows = re.findall(r"^(\d)  (\S+)  (\S+)  (\d+)  ", out, re.M)
    assert [r[0] for r in rows] == ["1", "2"]
    for k, (_, along, _, collisions) in enumerate(rows):
        want = drive_world(drive, controller_from_run(nav_run), None, 20.0,
                           np.random.default_rng(k + 1), sim_to_real=True)
        assert float(along) == pytest.approx(want.distance, rel=1e-5)
        assert int(collisions) == want.collisions
    policy = tmp_path / "nav.json"
    assert main(["export", str(nav_run), "--out", str(policy)]) == 0
    capsys.readouterr()
    again = _play(capsys, policy, "--sim-to-real", conditions, "--duration", 20,
                  "--episodes", 2)
    assert again.splitlines()[1:] == out.splitlines()[1:]  # the weights drive the same
    assert main(["play", str(nav_run), "--sim-to-real", str(conditions), "--video",
                 str(tmp_path / "v.gif")]) == 2
    err = capsys.readouterr().err
    assert "--video draws the ideal simulator" in err and len(err.strip().splitlines()) == 1
