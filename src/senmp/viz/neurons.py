"""Neuron distributions of an ensemble (thesis Figs. 16, 22, 27, 36).

Every neuron of every network is a dot coloured by its layer; per cluster the mean σ is a grey
circle at the cluster's centre of gravity, the mean phase θ a line through it, and the mean
feedback factor φ a green (positive) or red (negative) circle of radius ``min(|φ|, 1)·σ``. The
plane is drawn in its own units (positions are never normalised) with equal aspect.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import cast

import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import LineCollection, PatchCollection
from matplotlib.lines import Line2D
from matplotlib.patches import Circle
from matplotlib.ticker import MaxNLocator

from senmp.errors import SenmpError
from senmp.model.clusters import ClusterStats, cluster_stats
from senmp.model.genome import X, Y
from senmp.viz._mpl import Figure, new_figure
from senmp.viz.style import (
    FEEDBACK_NEGATIVE,
    FEEDBACK_POSITIVE,
    KIND_COLOURS,
    KIND_LABELS,
    KIND_ORDER,
    PLANE_UNITS,
    SIGMA_COLOUR,
)

LABEL_CLUSTERS_UP_TO = 12


def plane_limits(
    populations: Sequence[np.ndarray], margin: float = 0.06, *, sigma: bool = True
) -> tuple[tuple[float, float], tuple[float, float]]:
    """Square limits holding every neuron and every circle drawn (the σ circles, or only the
    feedback circles when ``sigma`` is false) of the given ensembles."""
    lo = np.array([np.inf, np.inf])
    hi = -lo
    for pop in populations:
        st = cluster_stats(pop)
        pts = pop[:, :, [X, Y]].reshape(-1, 2)
        r = (st.sigma if sigma else st.feedback_radius)[:, None]
        lo = np.minimum(lo, np.minimum(pts.min(axis=0), (st.centre - r).min(0)))
        hi = np.maximum(hi, np.maximum(pts.max(axis=0), (st.centre + r).max(0)))
    centre = (lo + hi) / 2
    half = max(float((hi - lo).max()) / 2, 1e-9) * (1 + margin)
    return (centre[0] - half, centre[0] + half), (centre[1] - half, centre[1] + half)


SIGMA_ALPHA = 0.45
"""The σ circles and phase lines are drawn light, under the neurons."""

LABEL_POINTS = 7.0
"""Font size of the cluster labels."""


def _label_clusters(ax: Axes, centres: np.ndarray) -> None:
    """Each cluster's number beside its centre, at the first of a ring of offsets (growing
    outwards) where its box overlaps no label placed before, so close clusters stay legible."""
    fig = ax.get_figure()
    root = fig if isinstance(fig, Figure) else getattr(fig, "figure", None)
    assert isinstance(root, Figure)
    root.draw_without_rendering()  # the laid-out axes, so that points map onto data correctly
    to_points = 72.0 / root.dpi
    xy = ax.transData.transform(centres) * to_points  # centres in points
    placed: list[tuple[float, float, float, float]] = []
    angles = np.deg2rad([45, 135, 315, 225, 90, 0, 270, 180])
    for k, (px, py) in enumerate(xy):
        w, h = 0.62 * LABEL_POINTS * len(str(k)) + 1.0, LABEL_POINTS + 1.0
        choice = (3.0, 3.0)
        for dist in (4.0, 8.0, 12.0, 16.0, 22.0, 30.0):
            found = None
            for a in angles:
                dx, dy = dist * np.cos(a), dist * np.sin(a)
                bx = px + dx - (w if np.cos(a) < -1e-9 else 0.0 if np.cos(a) > 1e-9 else w / 2)
                by = py + dy - (h if np.sin(a) < -1e-9 else 0.0 if np.sin(a) > 1e-9 else h / 2)
                box = (bx, by, bx + w, by + h)
                if all(box[2] <= b[0] or b[2] <= box[0] or box[3] <= b[1] or b[3] <= box[1]
                       for b in placed):
                    found = (box, (bx - px, by - py))
                    break
            if found is not None:
                placed.append(found[0])
                choice = found[1]
                break
        ax.annotate(str(k), (centres[k, 0], centres[k, 1]), xytext=choice,
                    textcoords="offset points", fontsize=LABEL_POINTS, color="#000000",
                    ha="left", va="bottom", zorder=5)


def _check_kinds(population: np.ndarray, layer_kind: np.ndarray) -> np.ndarray:
    kinds = np.asarray(layer_kind)
    if population.ndim != 3 or kinds.shape != (population.shape[1],):
        raise SenmpError(
            f"layer kinds {kinds.shape} do not match an ensemble of shape {population.shape}"
        )
    return kinds


def draw_neuron_distribution(
    ax: Axes,
    population: np.ndarray,
    layer_kind: np.ndarray,
    *,
    title: str | None = None,
    limits: tuple[tuple[float, float], tuple[float, float]] | None = None,
    label_clusters: bool | None = None,
    stats: ClusterStats | None = None,
    dot_size: float | None = None,
    show_sigma: bool = True,
) -> ClusterStats:
    """Draw one ensemble ``(N, n, 6)`` on ``ax``; ``layer_kind`` is ``NetworkSpec.layer_kind``.

    ``show_sigma=False`` leaves out the σ circles and phase lines, as the thesis does for its
    large navigation networks (Fig. 36). Returns the cluster statistics drawn, so callers and
    tests can check what was shown.
    """
    pop = np.asarray(population, dtype=np.float64)
    kinds = _check_kinds(pop, layer_kind)
    st = stats if stats is not None else cluster_stats(pop)
    n_networks, n = pop.shape[:2]
    size = dot_size if dot_size is not None else float(np.clip(600.0 / (n_networks * n), 2, 14))
    for kind in KIND_ORDER:
        cols = np.flatnonzero(kinds == kind)
        if cols.size == 0:
            continue
        pts = pop[:, cols][:, :, [X, Y]].reshape(-1, 2)
        ax.scatter(pts[:, 0], pts[:, 1], s=size, c=KIND_COLOURS[kind], linewidths=0,
                   alpha=0.85, zorder=2, rasterized=pts.shape[0] > 4000)

    if show_sigma:
        ax.add_collection(PatchCollection(
            [Circle(tuple(c), r) for c, r in zip(st.centre, st.sigma, strict=True)],
            facecolor="none", edgecolor=SIGMA_COLOUR, linewidth=0.6, alpha=SIGMA_ALPHA,
            zorder=1,  # under the neurons: large early circles must not bury them
        ))
        direction = np.stack([np.cos(st.phase), np.sin(st.phase)], axis=1) * st.sigma[:, None]
        ax.add_collection(LineCollection(
            list(np.stack([st.centre - direction, st.centre + direction], axis=1)),
            colors=SIGMA_COLOUR, linewidths=0.7, alpha=SIGMA_ALPHA, zorder=1,
        ))
    radius = st.feedback_radius
    for sign, colour in ((1, FEEDBACK_POSITIVE), (-1, FEEDBACK_NEGATIVE)):
        pick = (np.sign(st.feedback) == sign) & (radius > 0)
        if pick.any():
            ax.add_collection(PatchCollection(
                [Circle(tuple(c), r) for c, r in zip(st.centre[pick], radius[pick], strict=True)],
                facecolor="none", edgecolor=colour, linewidth=1.2, zorder=4,
            ))
    if label_clusters is None:
        label_clusters = n <= LABEL_CLUSTERS_UP_TO

    (x0, x1), (y0, y1) = limits if limits is not None else plane_limits([pop], sigma=show_sigma)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal", adjustable="box")
    if label_clusters:
        _label_clusters(ax, st.centre)
    ax.set_xlabel(f"x ({PLANE_UNITS})")
    ax.set_ylabel(f"y ({PLANE_UNITS})")
    ax.tick_params(labelsize=7)
    # at most five ticks per axis, so that labels like -0.15 never run into each other
    ax.xaxis.set_major_locator(MaxNLocator(5))
    ax.yaxis.set_major_locator(MaxNLocator(5))
    if title:
        ax.set_title(title, fontsize=9)
    return st


def legend_handles(
    layer_kind: np.ndarray, feedback: bool = True, sigma: bool = True
) -> list[Line2D]:
    """Legend entries for the neuron kinds present and the cluster glyphs."""
    present = set(np.asarray(layer_kind).tolist())
    handles = [
        Line2D([], [], marker="o", linestyle="none", color=KIND_COLOURS[k], label=KIND_LABELS[k])
        for k in (0, 1, 2, 3) if k in present
    ]
    if sigma:
        handles.append(Line2D([], [], marker="o", markersize=9, linestyle="none",
                              markerfacecolor="none", color=SIGMA_COLOUR,
                              label="cluster mean σ (circle), mean θ (line)"))
    if feedback:
        handles.append(Line2D([], [], marker="o", markersize=7, linestyle="none",
                              markerfacecolor="none", color=FEEDBACK_POSITIVE,
                              label="mean φ > 0 (radius |φ|·σ)"))
        handles.append(Line2D([], [], marker="o", markersize=7, linestyle="none",
                              markerfacecolor="none", color=FEEDBACK_NEGATIVE,
                              label="mean φ < 0 (radius |φ|·σ)"))
    return handles


def neuron_distribution_figure(
    rows: Sequence[Sequence[np.ndarray]],
    generations: Sequence[Sequence[int]] | Sequence[int],
    layer_kind: np.ndarray,
    *,
    row_labels: Sequence[str] | None = None,
    title: str = "Neuron distribution of the ensemble",
    panel_inches: float = 2.9,
    show_sigma: bool = True,
) -> Figure:
    """A grid of neuron distributions: one row per run, one column per generation.

    ``rows[r][c]`` is the ensemble ``(N, n, 6)`` of run ``r`` at generation
    ``generations[c]`` (or ``generations[r][c]``). Each panel has its own square limits since
    the cloud grows by orders of magnitude during a run.
    """
    if not rows or not rows[0]:
        raise SenmpError("a neuron-distribution figure needs at least one ensemble")
    n_rows, n_cols = len(rows), max(len(r) for r in rows)
    gens = ([list(g) for g in cast(Sequence[Sequence[int]], generations)]
            if np.ndim(generations[0]) else None)
    fig = new_figure(panel_inches * n_cols + 0.6, panel_inches * n_rows + 1.1)
    axes = fig.subplots(n_rows, n_cols, squeeze=False)
    feedback_seen = False
    for r, row in enumerate(rows):
        for c in range(n_cols):
            ax = axes[r][c]
            if c >= len(row):
                ax.set_axis_off()
                continue
            gen = gens[r][c] if gens is not None else generations[c]
            label = f"{row_labels[r]} / " if row_labels else ""
            st = draw_neuron_distribution(ax, row[c], layer_kind, title=f"{label}GEN {gen}",
                                          show_sigma=show_sigma)
            feedback_seen |= bool(np.any(st.feedback_radius > 0))
            if c:
                ax.set_ylabel("")
            if r < n_rows - 1:
                ax.set_xlabel("")
    fig.suptitle(title, fontsize=11)
    fig.legend(handles=legend_handles(layer_kind, feedback_seen, show_sigma),
               loc="outside lower center",
               ncol=3, fontsize=8, frameon=False)
    return fig
