"""The figures stay readable where a new user found them not to: σ circles under the neurons,
cluster labels that do not overlap, a cubic fit within the curve's range, several noisy runs as
a median and a band."""

from __future__ import annotations

import numpy as np
from matplotlib.collections import LineCollection, PatchCollection, PolyCollection

from senmp.model.genome import SIGMA, X, Y
from senmp.model.network import KIND_HIDDEN
from senmp.viz._mpl import new_figure
from senmp.viz.curves import Series, cubic_fit, curves_figure, fitness_figure
from senmp.viz.neurons import draw_neuron_distribution


def crowded_ensemble(sigma: float = 0.5) -> np.ndarray:
    """Eight clusters packed close together (an early generation), each with a large σ."""
    pop = np.zeros((3, 8, 6))
    centres = np.array([[0.0, 0.0], [0.01, 0.0], [0.0, 0.01], [0.01, 0.01],
                        [0.02, 0.0], [0.02, 0.01], [0.005, 0.005], [0.3, 0.3]])
    pop[:, :, X] = centres[:, 0]
    pop[:, :, Y] = centres[:, 1]
    pop[:, :, SIGMA] = 2 * sigma**2
    return pop


def test_sigma_circles_are_light_and_under_the_neurons() -> None:
    fig = new_figure(4, 4)
    ax = fig.add_subplot()
    draw_neuron_distribution(ax, crowded_ensemble(), np.full(8, KIND_HIDDEN))
    dots = [c for c in ax.collections if not isinstance(c, PatchCollection | LineCollection)]
    circles = [c for c in ax.collections if isinstance(c, PatchCollection)]
    assert dots and circles
    assert max(c.get_zorder() for c in circles) < min(d.get_zorder() for d in dots)
    assert all(c.get_alpha() is not None and c.get_alpha() <= 0.5 for c in circles)
    assert all(max(c.get_linewidths()) <= 0.6 for c in circles)


def test_cluster_labels_do_not_overlap() -> None:
    fig = new_figure(4, 4)
    ax = fig.add_subplot()
    draw_neuron_distribution(ax, crowded_ensemble(0.01), np.full(8, KIND_HIDDEN),
                             label_clusters=True)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    boxes = [t.get_window_extent(renderer) for t in ax.texts]
    assert len(boxes) == 8
    for i, a in enumerate(boxes):
        for b in boxes[i + 1:]:
            overlap_w = min(a.x1, b.x1) - max(a.x0, b.x0)
            overlap_h = min(a.y1, b.y1) - max(a.y0, b.y0)
            assert overlap_w <= 0.5 or overlap_h <= 0.5, (a, b)


def test_the_cubic_fit_stays_within_the_curve() -> None:
    g = np.arange(1, 201, dtype=float)
    v = np.minimum(1000.0, 100 + 12 * g)  # XOR's mean fitness: climbs, then sits at the maximum
    assert cubic_fit(g, v)[1].max() > 1000.0  # the cubic itself overshoots
    xs, ys = cubic_fit(g, v, clip=True)
    assert xs.size and ys.max() <= 1000.0 and ys.min() >= v.min()
    runs = [Series(f"seed {s}", g, np.minimum(1000.0, 100 + (10 + s) * g)) for s in range(3)]
    fig = fitness_figure(runs)
    fit = next(ln for ln in fig.axes[0].lines if ln.get_label().startswith("cubic fit"))
    assert np.max(fit.get_ydata()) <= 1000.0


def test_several_noisy_runs_are_a_median_and_a_band() -> None:
    rng = np.random.default_rng(0)
    g = np.arange(1, 101, dtype=float)
    runs = [Series(f"seed {s}", g[: 100 - 10 * s], 10 ** rng.uniform(-4, 0, 100 - 10 * s))
            for s in range(4)]
    ax = curves_figure(runs, title="MSE", ylabel="MSE", log=True, band=True).axes[0]
    bands = [c for c in ax.collections if isinstance(c, PolyCollection)]
    assert len(bands) == 1
    median = [ln for ln in ax.lines if ln.get_label().startswith("median of 4 runs")]
    assert len(median) == 1 and len(ax.lines) == 1  # no spiky curve per run
    y = median[0].get_ydata()
    table = np.full((4, 100), np.nan)
    for i, s in enumerate(runs):
        table[i, : s.values.size] = s.values
    np.testing.assert_allclose(y, np.nanmedian(table, axis=0))
