"""Every figure kind drawn from small real runs made here, through the functions and the
``senmp plot / animate / report`` commands."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from matplotlib.collections import LineCollection
from PIL import Image
from viz_checks import assert_sensible_image, assert_valid_svg, image_pixels, load_in_chromium

from senmp.cli import main
from senmp.config import load_config
from senmp.errors import SenmpError
from senmp.model.clusters import centre_of_gravity
from senmp.model.genome import diameters
from senmp.run import Run, load_run
from senmp.viz import runs as vr
from senmp.viz.generations import parse_generations

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "thesis"


def make_run(path: Path, file: str, seed: int, epochs: int, **system: object) -> Path:
    config = load_config(EXAMPLES / file).with_epochs(epochs)
    if system:
        config = config.with_system(**system)
    Run(config, seed=seed, out=path, workers=1).run()
    return path


@pytest.fixture(scope="module")
def xor_runs(tmp_path_factory) -> list[Path]:
    base = tmp_path_factory.mktemp("xor")
    return [make_run(base / "xor-a", "xor.xml", 3, 24), make_run(base / "xor-b", "xor.xml", 4, 16)]


@pytest.fixture(scope="module")
def dpv_run(tmp_path_factory) -> Path:
    # a short balance target keeps the run small; the figure replays up to 500 steps
    return make_run(tmp_path_factory.mktemp("dpv") / "dpv", "dpv.xml", 5, 4, time=600)


def test_default_generations_follow_the_thesis_or_spread_over_a_short_run(xor_runs) -> None:
    record = load_run(xor_runs[0])
    assert vr.choose_generations(record) == [1, 9, 16, 24]
    assert vr.choose_generations(record, [2, 5]) == [2, 5]
    with pytest.raises(SenmpError, match=r"generation 25 is not recorded .*1–24"):
        vr.choose_generations(record, [5, 25])
    assert parse_generations("600, 100,300,1000,100") == [100, 300, 600, 1000]
    with pytest.raises(SenmpError):
        parse_generations("100,x")


def test_distribution_draws_the_recorded_ensembles(xor_runs) -> None:
    record = load_run(xor_runs[0])
    fig = vr.distribution_of_runs([record], [3, 12, 24])
    panels = [ax for ax in fig.axes if ax.get_title().startswith("GEN")]
    assert [ax.get_title() for ax in panels] == ["GEN 3", "GEN 12", "GEN 24"]
    for ax, gen in zip(panels, (3, 12, 24), strict=True):
        (lines,) = [c for c in ax.collections if isinstance(c, LineCollection)]
        centres = np.array([seg.mean(axis=0) for seg in lines.get_segments()])
        np.testing.assert_allclose(centres, centre_of_gravity(record.ensembles[gen - 1]),
                                   atol=1e-12)
        assert ax.get_aspect() == 1.0


def test_diameter_curve_is_the_ensembles_diameter(xor_runs) -> None:
    record = load_run(xor_runs[0])
    fig = vr.diameter_of_runs([record])
    line = fig.axes[0].get_lines()[0]
    d = diameters(np.asarray(record.ensembles))
    np.testing.assert_allclose(line.get_ydata(), d.mean(axis=1), rtol=1e-9)
    np.testing.assert_allclose(record.generations["mean_diameter"], d.mean(axis=1), rtol=1e-9)


def test_plot_writes_every_xor_figure(xor_runs, tmp_path, capsys) -> None:
    out = tmp_path / "figs"
    assert main(["plot", str(xor_runs[0]), "--out", str(out)]) == 0
    printed = capsys.readouterr().out.split()
    stems = ("neuron_distribution", "fitness", "mse", "diameter")
    assert sorted(printed) == sorted(str(out / f"{s}.{x}") for s in stems for x in ("png", "svg"))
    for stem in stems:
        assert_sensible_image(out / f"{stem}.png", min_size=(600, 400))
        assert_valid_svg(out / f"{stem}.svg")
    width, _ = Image.open(out / "neuron_distribution.png").size
    assert width > 1200  # four panels side by side


def test_plot_overlays_several_runs_with_their_average(xor_runs, tmp_path) -> None:
    runs = vr.load_runs(xor_runs)
    fig = vr.fitness_of_runs(runs)
    labels = [ln.get_label() for ln in fig.axes[0].get_lines()]
    assert "xor-a: mean fitness" in labels and "xor-b: mean fitness" in labels
    assert "average of 2 runs" in labels
    avg = fig.axes[0].get_lines()[labels.index("average of 2 runs")]
    a, b = (r.generations["mean_fitness"] for r in runs)
    expected = np.concatenate([(a[:16] + b) / 2, a[16:]])
    np.testing.assert_allclose(avg.get_ydata(), expected)
    out = tmp_path / "both"
    assert main(["plot", *map(str, xor_runs), "--out", str(out), "--format", "png"]) == 0
    assert_sensible_image(out / "neuron_distribution.png", min_size=(1000, 600))
    assert not (out / "fitness.svg").exists()


def test_double_pole_trajectory_replays_the_best_network(dpv_run, tmp_path) -> None:
    from senmp.tasks.double_pole import physics
    from senmp.tasks.double_pole.task import DoublePoleTask

    record = load_run(dpv_run)
    g, i = vr.best_network(record)
    assert record.fitness[g - 1][i] == np.max(record.fitness[g - 1])
    fig = vr.double_pole_of_run(record)
    axes = [ax for ax in fig.axes if ax.get_ylabel()]
    states = DoublePoleTask(record.config, record.spec).trajectory(
        np.array(record.ensembles[g - 1][i]), 500, theta1=physics.ONE_DEGREE)
    np.testing.assert_allclose(axes[0].get_lines()[0].get_ydata(), states[:, physics.X])
    np.testing.assert_allclose(axes[2].get_lines()[0].get_ydata(),
                               np.degrees(states[:, physics.THETA2]))
    assert main(["plot", str(dpv_run), "--out", str(tmp_path)]) == 0
    for stem in ("neuron_distribution", "fitness", "diameter", "double_pole_trajectory"):
        assert_sensible_image(tmp_path / f"{stem}.png", min_size=(600, 400))
    assert not (tmp_path / "mse.png").exists()


def test_animate_command_writes_one_frame_per_generation(xor_runs, tmp_path) -> None:
    stem = tmp_path / "anim"
    assert main(["animate", str(xor_runs[1]), "--out", str(stem), "--frames", "6",
                 "--size", "320", "--no-mp4"]) == 0
    with Image.open(stem.with_suffix(".gif")) as gif:
        assert gif.n_frames == 6 and gif.size == (320, 320)
    assert not stem.with_suffix(".mp4").exists()


def test_report_of_an_unfinished_run_says_so(xor_runs, tmp_path) -> None:
    import shutil

    from senmp.viz.report import build_report

    run = tmp_path / "running"
    shutil.copytree(xor_runs[1], run)
    (run / "summary.json").unlink()
    page = build_report([run], animation=False).read_text()
    assert (run / "report.html").exists()
    assert "has not finished" in page and "No summary yet." in page
    assert page.count("<img ") == 4  # distribution, fitness, mse, diameter
    assert "<th>generation</th><td>16</td>" in page


def test_commands_report_bad_input_in_one_line(tmp_path, capsys) -> None:
    assert main(["plot", str(tmp_path / "missing")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("senmp:") and "does not exist" in err and "\n" not in err
    assert main(["animate", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert "not a run directory" in err and "\n" not in err


@pytest.mark.browser
def test_report_of_two_runs_renders_in_chromium(xor_runs, dpv_run, nav_run, chromium,
                                                tmp_path) -> None:
    page = tmp_path / "report.html"
    assert main(["report", *map(str, xor_runs), "--out", str(page), "--frames", "5"]) == 0
    text = page.read_text()
    assert "http://" not in text and "https://" not in text
    load = load_in_chromium(chromium, page)
    assert load.console_errors == [] and load.page_errors == [] and load.outside_requests == []
    # per run: distribution, fitness, mse, diameter, animation; comparison: 4 figures
    assert len(load.images) == 2 * 5 + 4
    for img in load.images:
        assert img["complete"] and img["naturalWidth"] > 0 and img["width"] > 0, img
    gifs = [i for i in load.images if i["alt"] == "migration animation"]
    assert len(gifs) == 2
    shot = assert_sensible_image(load.screenshot, min_size=(1400, 2000))
    (tmp_path / "report.png").write_bytes(load.screenshot)
    assert shot.shape[0] > 3000  # the whole page, not one viewport

    # runs of different systems: one section each, no comparison figures
    mixed = tmp_path / "mixed.html"
    assert main(["report", str(dpv_run), str(nav_run), "--out", str(mixed), "--frames", "3"]) == 0
    load = load_in_chromium(chromium, mixed)
    assert load.console_errors == [] and load.page_errors == [] and load.outside_requests == []
    alts = [i["alt"] for i in load.images]
    assert "double_pole_trajectory" in alts and "navigation_trace" in alts
    assert alts.count("migration animation") == 2 and "mse" not in alts
    assert all(i["naturalWidth"] > 0 and i["width"] > 0 for i in load.images)
    px = image_pixels(load.screenshot)
    assert px.std() > 10


@pytest.fixture(scope="module")
def nav_run(tmp_path_factory) -> Path:
    # short turns keep the run small: 4 generations of 48 networks, 40 control steps each
    return make_run(tmp_path_factory.mktemp("nav") / "nav", "navigation.xml", 6, 4, time=40)


def test_join_turns_breaks_the_line_where_the_robot_is_put_back() -> None:
    from senmp.viz.navigation import join_turns

    nan = np.nan
    paths = np.array([
        [[0, 0], [1, 0], [2, 0], [nan, nan]],
        [[2, 0], [2, 1], [nan, nan], [nan, nan]],  # ended early (collide and die)
        [[0, 0], [0, 1], [0, 2], [0, 3]],  # put back at the start
    ], dtype=float)
    pos, hand = join_turns(paths, np.array([2, 1, 3]))
    assert hand.tolist() == [0, 3, 6]
    np.testing.assert_array_equal(pos[:5], [[0, 0], [1, 0], [2, 0], [2, 0], [2, 1]])
    assert np.isnan(pos[5]).all()
    np.testing.assert_array_equal(pos[6:], paths[2])


def test_navigation_trace_replays_the_recorded_generation(nav_run, tmp_path) -> None:
    from senmp.viz.navigation import navigation_of_run, replay_generation

    record = load_run(nav_run)
    trace, turns, task = replay_generation(record, 1)
    # generation 1 starts at the world's start with neurons at rest: the replay is exact
    np.testing.assert_allclose(turns.fitness, record.fitness[0], rtol=1e-12, atol=1e-12)
    x0, y0, x1, y1 = task.world.bounds
    pos = trace.positions[np.isfinite(trace.positions).all(axis=1)]
    assert pos.shape[0] >= 48 and (pos[:, 0] >= x0).all() and (pos[:, 0] <= x1).all()
    assert (pos[:, 1] >= y0).all() and (pos[:, 1] <= y1).all()
    assert len(trace.handovers) == 48
    fig = navigation_of_run(record, [1, 4])
    panels = [ax for ax in fig.axes if ax.get_title().startswith("GEN")]
    assert [ax.get_title().split("\n")[0] for ax in panels] == ["GEN 1", "GEN 4"]
    assert all(ax.get_aspect() == 1.0 and ax.get_xlabel() == "x (m)" for ax in panels)
    assert main(["plot", str(nav_run), "--out", str(tmp_path), "--generations", "2,4"]) == 0
    for stem in ("neuron_distribution", "fitness", "diameter", "navigation_trace"):
        assert_sensible_image(tmp_path / f"{stem}.png", min_size=(600, 300))
        assert_valid_svg(tmp_path / f"{stem}.svg")
    fit = vr.fitness_of_runs([record])
    assert "(m)" in fit.axes[0].get_ylabel()
