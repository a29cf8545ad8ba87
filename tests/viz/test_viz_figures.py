"""Figure functions on plain arrays: what is drawn is what the statistics say, and the files
are real images."""

from __future__ import annotations

import math

import numpy as np
import pytest
from matplotlib.collections import LineCollection, PatchCollection
from matplotlib.colors import to_rgb
from viz_checks import assert_sensible_image, assert_valid_svg

from senmp.errors import SenmpError
from senmp.model.clusters import cluster_stats
from senmp.model.genome import FEEDBACK, PHASE, SIGMA, X, Y
from senmp.model.network import KIND_BIAS, KIND_HIDDEN, KIND_INPUT, KIND_OUTPUT
from senmp.viz._mpl import new_figure, png_bytes, save_figure
from senmp.viz.curves import Series, average_over_runs, cubic_fit, diameter_figure, fitness_figure
from senmp.viz.neurons import (
    draw_neuron_distribution,
    neuron_distribution_figure,
    plane_limits,
)
from senmp.viz.style import FEEDBACK_NEGATIVE, FEEDBACK_POSITIVE, KIND_COLOURS
from senmp.viz.trajectories import (
    Trace,
    WorldOutline,
    double_pole_figure,
    navigation_trace_figure,
)

KINDS = np.array([KIND_INPUT, KIND_INPUT, KIND_BIAS, KIND_HIDDEN, KIND_HIDDEN, KIND_OUTPUT])


def rgb(colour) -> tuple[float, ...]:
    return tuple(round(v, 4) for v in to_rgb(colour))


def hand_ensemble() -> np.ndarray:
    """Six clusters of four networks at known places with known σ, θ and φ."""
    pop = np.zeros((4, 6, 6))
    centres = np.array([[0, 0], [1, 0], [0, 1], [1, 1], [2, 0], [2, 1]], dtype=float)
    offsets = np.array([[0.05, 0], [-0.05, 0], [0, 0.05], [0, -0.05]])
    pop[:, :, X] = centres[:, 0] + offsets[:, [0]]
    pop[:, :, Y] = centres[:, 1] + offsets[:, [1]]
    pop[:, :, SIGMA] = 2 * np.array([0.1, 0.2, 0.1, 0.15, 0.1, 0.3]) ** 2
    pop[:, :, PHASE] = np.array([0.0, math.pi / 2, math.pi, 0.3 + 2 * math.pi, -1.0, 2.0])
    pop[:, :, FEEDBACK] = np.array([0.5, -0.5, 0.0, 2.0, -1.5, 0.25])
    return pop


def test_panel_draws_the_cluster_statistics() -> None:
    pop = hand_ensemble()
    fig = new_figure(4, 4)
    ax = fig.add_subplot()
    st = draw_neuron_distribution(ax, pop, KINDS)
    # dots: one scatter per kind present, coloured by kind, holding that kind's neurons
    offsets = {rgb(c.get_facecolor()[0]): c.get_offsets() for c in ax.collections
               if not isinstance(c, PatchCollection | LineCollection)}
    for kind in (KIND_INPUT, KIND_HIDDEN, KIND_OUTPUT, KIND_BIAS):
        pts = offsets[rgb(KIND_COLOURS[kind])]
        assert pts.shape[0] == 4 * int((KINDS == kind).sum())
    patches = [c for c in ax.collections if isinstance(c, PatchCollection)]
    sigma_circles, *feedback_sets = patches
    paths = sigma_circles.get_paths()
    assert len(paths) == 6
    for path, c, r in zip(paths, st.centre, st.sigma, strict=True):
        ext = path.get_extents()
        assert (ext.x0 + ext.x1) / 2 == pytest.approx(c[0], abs=1e-9)
        assert (ext.x1 - ext.x0) / 2 == pytest.approx(r, rel=1e-6)
    np.testing.assert_allclose(st.sigma, [0.1, 0.2, 0.1, 0.15, 0.1, 0.3])
    # phase lines: through the centre, length 2σ, at angle θ
    (lines,) = [c for c in ax.collections if isinstance(c, LineCollection)]
    for seg, c, r, th in zip(lines.get_segments(), st.centre, st.sigma, st.phase, strict=True):
        np.testing.assert_allclose(seg.mean(axis=0), c, atol=1e-12)
        d = seg[1] - seg[0]
        assert np.hypot(*d) == pytest.approx(2 * r)
        assert abs(math.sin(math.atan2(d[1], d[0]) - th)) < 1e-9
    # feedback circles: green for φ > 0 (clusters 0, 3, 5), red for φ < 0 (1, 4), none for 0
    colours = {rgb(s.get_edgecolor()[0]): s for s in feedback_sets}
    green = colours[rgb(FEEDBACK_POSITIVE)].get_paths()
    red = colours[rgb(FEEDBACK_NEGATIVE)].get_paths()
    radii = lambda ps: sorted((p.get_extents().x1 - p.get_extents().x0) / 2 for p in ps)  # noqa: E731
    assert radii(green) == pytest.approx(sorted([0.05, 0.15, 0.075]))
    assert radii(red) == pytest.approx(sorted([0.1, 0.1]))
    assert ax.get_aspect() == 1.0


def test_plane_limits_are_square_and_hold_every_neuron_and_circle() -> None:
    pop = hand_ensemble()
    (x0, x1), (y0, y1) = plane_limits([pop])
    assert x1 - x0 == pytest.approx(y1 - y0)
    st = cluster_stats(pop)
    assert x0 < (st.centre[:, 0] - st.sigma).min() and x1 > (st.centre[:, 0] + st.sigma).max()
    assert y0 < (st.centre[:, 1] - st.sigma).min() and y1 > (st.centre[:, 1] + st.sigma).max()


def test_neuron_distribution_grid_writes_png_and_svg(tmp_path) -> None:
    pop = hand_ensemble()
    rows = [[pop, pop * 2, pop * 4], [pop * 3, pop]]
    fig = neuron_distribution_figure(rows, [100, 300, 600], KINDS, row_labels=["D1", "D2"])
    axes = [ax for ax in fig.axes if ax.get_visible() and ax.axison]
    assert len(axes) == 5
    assert [ax.get_title() for ax in axes[:3]] == ["D1 / GEN 100", "D1 / GEN 300", "D1 / GEN 600"]
    png, svg = save_figure(fig, tmp_path, "dist")
    assert_sensible_image(png, min_size=(800, 500))
    assert_valid_svg(svg)


def test_layer_kinds_must_match_the_ensemble() -> None:
    fig = new_figure(3, 3)
    with pytest.raises(SenmpError, match="layer kinds"):
        draw_neuron_distribution(fig.add_subplot(), hand_ensemble(), KINDS[:4])


def test_average_over_runs_uses_the_runs_present_at_each_generation() -> None:
    a = Series("a", np.array([1, 2, 3]), np.array([1.0, 2.0, 3.0]))
    b = Series("b", np.array([1, 2]), np.array([3.0, 6.0]))
    gens, mean, count = average_over_runs([a, b])
    np.testing.assert_array_equal(gens, [1, 2, 3])
    np.testing.assert_allclose(mean, [2.0, 4.0, 3.0])
    np.testing.assert_array_equal(count, [2, 2, 1])


def test_cubic_fit_recovers_a_cubic() -> None:
    g = np.arange(1.0, 101.0)
    v = 2 - 0.3 * g + 0.01 * g**2 - 1e-5 * g**3
    xs, ys = cubic_fit(g, v)
    np.testing.assert_allclose(ys, 2 - 0.3 * xs + 0.01 * xs**2 - 1e-5 * xs**3, atol=1e-8)
    assert cubic_fit(g[:3], v[:3])[0].size == 0


def test_series_shapes_are_checked() -> None:
    with pytest.raises(SenmpError, match="best"):
        Series("a", np.arange(3), np.zeros(3), best=np.zeros(2))


def test_fitness_overlay_draws_each_run_and_their_average(tmp_path) -> None:
    g = np.arange(1, 51)
    runs = [Series(f"run {i}", g[: 30 + 10 * i], np.sqrt(g[: 30 + 10 * i]) + i) for i in range(3)]
    fig = fitness_figure(runs)
    ax = fig.axes[0]
    labels = [ln.get_label() for ln in ax.get_lines()]
    assert labels[:3] == [f"run {i}: mean fitness" for i in range(3)]
    assert "average of 3 runs" in labels and "cubic fit of the average" in labels
    avg = ax.get_lines()[labels.index("average of 3 runs")]
    _, mean, _ = average_over_runs(runs)
    np.testing.assert_allclose(avg.get_ydata(), mean)
    assert ax.get_xlabel() == "generation" and ax.get_title()
    assert_sensible_image(png_bytes(fig))


def test_single_run_fitness_shows_best_and_log_scale() -> None:
    g = np.arange(1, 41)
    fig = fitness_figure([Series("r", g, 1 / g, best=1 / g**2)], ylabel="mean MSE", log=True)
    ax = fig.axes[0]
    assert [ln.get_label() for ln in ax.get_lines()] == ["mean fitness", "best fitness"]
    assert ax.get_yscale() == "log" and ax.get_ylabel() == "mean MSE"


def test_diameter_figure_has_band_and_cubic(tmp_path) -> None:
    g = np.arange(1, 61)
    fig = diameter_figure([Series("r", g, 0.03 + 0.01 * g, low=0.02 + 0.008 * g,
                                  high=0.04 + 0.012 * g)])
    ax = fig.axes[0]
    assert "plane units" in ax.get_ylabel()
    assert [ln.get_label() for ln in ax.get_lines()] == ["mean diameter", "cubic fit"]
    png, svg = save_figure(fig, tmp_path, "diameter")
    assert_sensible_image(png)
    assert_valid_svg(svg)


def test_double_pole_figure_plots_metres_and_degrees(tmp_path) -> None:
    t = np.arange(500)
    x, a1, a2 = 0.2 * np.sin(t / 25), 0.02 * np.sin(t / 10), -0.05 * np.sin(t / 7)
    fig = double_pole_figure(x, a1, a2, track_limit=2.4)
    axes = [ax for ax in fig.axes if ax.get_ylabel()]
    np.testing.assert_allclose(axes[0].get_lines()[0].get_ydata(), x)
    np.testing.assert_allclose(axes[1].get_lines()[0].get_ydata(), np.degrees(a1))
    np.testing.assert_allclose(axes[2].get_lines()[0].get_ydata(), np.degrees(a2))
    assert "(m)" in axes[0].get_ylabel() and "(°)" in axes[1].get_ylabel()
    png, svg = save_figure(fig, tmp_path, "dp")
    assert_sensible_image(png)
    assert_valid_svg(svg)
    with pytest.raises(SenmpError, match="equal length"):
        double_pole_figure(x, a1[:10], a2)


def test_navigation_trace_figure(tmp_path) -> None:
    walls = np.array([[[0, 0], [10, 0]], [[10, 0], [10, 4]], [[10, 4], [0, 4]],
                      [[0, 4], [0, 0]], [[0, 2], [7, 2]]], dtype=float)
    box = np.array([[4, 0.5], [4.3, 0.5], [4.3, 0.8], [4, 0.8]])
    world = WorldOutline(walls, obstacles=(box,), start=(0.5, 1.0))
    path = np.stack([np.linspace(0.5, 9, 300), 1 + 0.3 * np.sin(np.linspace(0, 10, 300))], 1)
    traces = [Trace(path, handovers=np.arange(0, 300, 50), contacts=np.array([[3.0, 1.2]])),
              Trace(path[:120])]
    fig = navigation_trace_figure(world, traces, [10, 50])
    axes = [ax for ax in fig.axes if ax.get_title().startswith("GEN")]
    assert [ax.get_title() for ax in axes] == ["GEN 10", "GEN 50"]
    for ax, tr in zip(axes, traces, strict=True):
        assert ax.get_aspect() == 1.0 and ax.get_xlabel() == "x (m)"
        np.testing.assert_allclose(ax.get_lines()[0].get_xydata(), tr.positions)
    png, svg = save_figure(fig, tmp_path, "nav")
    assert_sensible_image(png, min_size=(500, 150))
    assert_valid_svg(svg)
    with pytest.raises(SenmpError, match="segments"):
        navigation_trace_figure(WorldOutline(walls[:, 0]), traces, [10, 50])
