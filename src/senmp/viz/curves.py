"""Per-generation curves: mean (and best) fitness of the ensemble (thesis Figs. 15, 21, 26, 35)
and the ensemble's diameter (Fig. 14), one or several runs overlaid with their average."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from senmp.errors import SenmpError
from senmp.viz._mpl import Figure, new_figure
from senmp.viz.style import PLANE_UNITS, run_colour


@dataclass(frozen=True)
class Series:
    """One run's curve: ``values[i]`` at ``generation[i]``; ``best``, ``low`` and ``high`` are
    optional companion curves (the best network; a band such as min–max)."""

    label: str
    generation: np.ndarray
    values: np.ndarray
    best: np.ndarray | None = None
    low: np.ndarray | None = None
    high: np.ndarray | None = None

    def __post_init__(self) -> None:
        g = np.asarray(self.generation)
        for name in ("values", "best", "low", "high"):
            arr = getattr(self, name)
            if arr is not None and np.shape(arr) != g.shape:
                raise SenmpError(
                    f"series '{self.label}': {name} has shape {np.shape(arr)}, "
                    f"generations {g.shape}"
                )


def average_over_runs(series: Sequence[Series]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean of the runs' values per generation over the runs that reached that generation.

    Returns ``(generation, mean, count)``; runs that stopped early (solved) simply drop out of
    the later generations, as the thesis plots each run "until a solution is found".
    """
    gens = np.unique(np.concatenate([np.asarray(s.generation) for s in series]))
    total = np.zeros(gens.shape)
    count = np.zeros(gens.shape, dtype=np.int64)
    for s in series:
        idx = np.searchsorted(gens, np.asarray(s.generation))
        np.add.at(total, idx, np.asarray(s.values, dtype=np.float64))
        np.add.at(count, idx, 1)
    return gens, total / count, count


def cubic_fit(generation: np.ndarray, values: np.ndarray, *, clip: bool = False
              ) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares cubic through the curve (the thesis's "cubic interpolation", Figs. 14, 35);
    ``clip``: held within the curve's own range, since a cubic overshoots a curve that
    saturates (XOR's mean fitness would climb to 1,300 where 1,000 is the maximum)."""
    g = np.asarray(generation, dtype=np.float64)
    v = np.asarray(values, dtype=np.float64)
    ok = np.isfinite(v)
    if ok.sum() < 4:
        return g[:0], v[:0]
    poly = np.polynomial.Polynomial.fit(g[ok], v[ok], 3)
    xs = np.linspace(g[ok].min(), g[ok].max(), 200)
    ys = poly(xs)
    return xs, np.clip(ys, v[ok].min(), v[ok].max()) if clip else ys


def spread_over_runs(series: Sequence[Series], quantiles: tuple[float, float] = (0.25, 0.75)
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Median and the ``quantiles`` of the runs' values per generation, over the runs that
    reached it: ``(generation, median, low, high)``."""
    gens = np.unique(np.concatenate([np.asarray(s.generation) for s in series]))
    table = np.full((len(series), gens.size), np.nan)
    for i, s in enumerate(series):
        table[i, np.searchsorted(gens, np.asarray(s.generation))] = s.values
    low, median, high = np.nanquantile(table, [quantiles[0], 0.5, quantiles[1]], axis=0)
    return gens, median, low, high


def curves_figure(
    series: Sequence[Series],
    *,
    title: str,
    ylabel: str,
    value_label: str = "mean",
    best_label: str = "best",
    log: bool = False,
    show_best: bool | None = None,
    show_average: bool | None = None,
    show_cubic: bool = False,
    band: bool = False,
) -> Figure:
    """Overlay the runs' curves on one axis, with the average over runs when there are several.

    ``show_best`` defaults to a single run only (it clutters an overlay); ``show_average`` to
    several runs. ``band`` draws several runs as their median and interquartile band instead
    (noisy curves such as the MSE overlay into a field of spikes).
    """
    if not series:
        raise SenmpError("a curve figure needs at least one run")
    several = len(series) > 1
    show_best = (not several) if show_best is None else show_best
    show_average = several if show_average is None else show_average
    fig = new_figure(7.0, 4.2)
    ax = fig.add_subplot()
    if band and several:
        gens, median, low, high = spread_over_runs(series)
        ax.fill_between(gens, low, high, color="#1f4e9c", alpha=0.25, linewidth=0,
                        label=f"25–75 % of {len(series)} runs")
        ax.plot(gens, median, color="#1f4e9c", linewidth=1.6,
                label=f"median of {len(series)} runs: {value_label}")
        series, show_average = [], False
    for i, s in enumerate(series):
        colour = run_colour(i) if several else "#1f4e9c"
        name = f"{s.label}: {value_label}" if several else value_label
        if s.low is not None and s.high is not None:
            ax.fill_between(s.generation, s.low, s.high, color=colour, alpha=0.15, linewidth=0,
                            label=None if several else "min–max over the ensemble")
        ax.plot(s.generation, s.values, color=colour, linewidth=1.2 if several else 1.6,
                alpha=0.85 if several else 1.0, label=name)
        if show_best and s.best is not None:
            ax.plot(s.generation, s.best, color=colour, linestyle="--", linewidth=1.0,
                    label=f"{s.label}: {best_label}" if several else best_label)
    target_g, target_v = ((series[0].generation, series[0].values) if series
                          else (gens, median))
    if show_average and several:
        target_g, target_v, _ = average_over_runs(series)
        ax.plot(target_g, target_v, color="#000000", linestyle=":", linewidth=2.0,
                label=f"average of {len(series)} runs")
    if show_cubic:
        xs, ys = cubic_fit(target_g, np.log10(target_v) if log else target_v, clip=True)
        if xs.size:
            ax.plot(xs, 10**ys if log else ys, color="#000000", linewidth=1.4,
                    label="cubic fit" + (" of the average" if several and show_average else ""))
    if log:
        ax.set_yscale("log")
    ax.set_xlabel("generation")
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=11)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="best", ncol=2 if len(series) > 5 else 1)  # series: [] if band
    return fig


def fitness_figure(
    series: Sequence[Series], *, ylabel: str = "fitness", title: str | None = None,
    log: bool = False,
) -> Figure:
    """Mean (and, for one run, best) fitness of the ensemble per generation."""
    return curves_figure(
        series, title=title or "Fitness of the ensemble per generation", ylabel=ylabel,
        value_label="mean fitness", best_label="best fitness", log=log,
        show_cubic=len(series) > 1,
    )


def diameter_figure(series: Sequence[Series], *, title: str | None = None) -> Figure:
    """Mean network diameter per generation (Fig. 14): the annealing schedule of SENMP."""
    return curves_figure(
        series, title=title or "Diameter of the neuron distribution per generation",
        ylabel=f"network diameter d ({PLANE_UNITS})", value_label="mean diameter",
        show_best=False, show_cubic=True,
    )
