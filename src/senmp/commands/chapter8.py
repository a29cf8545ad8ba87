"""The figures of the chapter 8 analyses (`senmp analysis`), drawn from their run directories
(the designs and statistics of ``senmp.analysis``, drawn with ``senmp.viz``).

Fig. 45 (initial neuron distributions D1–D6 for ro = 0…0.5), Fig. 47 (average fitness of the
F1 and F2 runs), Figs. 48 and 49 (average fitness per normalisation set, DPV and DPNV), Fig. 46
(a navigation ensemble's distribution in generation 1 and the last, with its mirror axis), and
for every table its solved percentages beside the thesis's.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from senmp.analysis.chapter8 import F2, SYSTEM_NAMES, Design, case_records
from senmp.analysis.tables import Table
from senmp.run.records import RunRecord
from senmp.viz._mpl import Figure, new_figure
from senmp.viz.curves import Series, average_over_runs
from senmp.viz.neurons import draw_neuron_distribution, legend_handles, plane_limits
from senmp.viz.style import run_colour

FIG48_SETS = ("()", "(θ)", "(θ;φ)", "(θ;φ;τ)")


def records(design: Design, base: Path, row: str, system: str) -> list[RunRecord]:
    """The finished-or-not runs of one case that recorded at least one generation."""
    return case_records(design, base, row, system)


def solved_figure(design: Design, table: Table, key: str, xlabel: str) -> Figure:
    """Solved % per value, ours and the thesis's, one panel per system."""
    fig = new_figure(max(6.0, 1.2 + len(design.systems) * (2.0 + 0.45 * len(table.rows))), 3.8)
    axes = fig.subplots(1, len(design.systems), squeeze=False)[0]
    x = np.arange(len(table.rows))
    labels = [str(r[key]).split(" ")[0].rstrip(":") for r in table.rows]
    for ax, system in zip(axes, design.systems, strict=True):
        prefix = "" if design.name in ("population", "radius") else f"{system}_"
        ours = [r[f"{prefix}solved_pct"] for r in table.rows]
        thesis = [r.get(f"{prefix}thesis_solved_pct") for r in table.rows]
        ax.bar(x - 0.2, ours, 0.4, color="#1f4e9c", label=f"ours ({len(design.seeds)} runs)")
        ax.bar(x + 0.2, [np.nan if t is None else t for t in thesis], 0.4, color="#bbbbbb",
               label="thesis")
        ax.set_xticks(x, labels, rotation=45 if len(x) > 6 else 0, fontsize=8)
        ax.set_xlabel(xlabel)
        ax.set_ylabel("solved %")
        ax.set_title(SYSTEM_NAMES[system], fontsize=10)
        ax.set_ylim(0, 125)
        ax.set_yticks(range(0, 101, 20))
        ax.legend(fontsize=8, loc="upper right", ncol=2, frameon=False)
    fig.suptitle(f"{design.table}: solved within {design.epochs:,} generations", fontsize=10)
    return fig


def initial_distributions(design: Design, base: Path) -> Figure | None:
    """Fig. 45: the generation-1 ensembles of the first run of each ro, D1, D2, … on one
    plane, so that the radii compare."""
    panels = []
    for row in design.rows:
        if row == F2:
            continue
        runs = records(design, base, row, "dpnv")
        if runs:
            panels.append((row, runs[0]))
    if not panels:
        return None
    ensembles = [np.asarray(r.ensembles[0], dtype=np.float64) for _, r in panels]
    limits = plane_limits(ensembles, sigma=False)
    fig = new_figure(max(6.0, 2.6 * len(panels) + 0.6), 3.6)
    axes = fig.subplots(1, len(panels), squeeze=False)[0]
    kinds = panels[0][1].spec.layer_kind
    for i, (ax, (row, _), ens) in enumerate(zip(axes, panels, ensembles, strict=True)):
        draw_neuron_distribution(ax, ens, kinds, title=f"D{i + 1}: ro = {row}", limits=limits,
                                 show_sigma=False)
        if i:
            ax.set_ylabel("")
    fig.suptitle("Fig. 45: initial neuron distributions (generation 1, seed "
                 f"{panels[0][1].summary.get('seed', design.seeds[0])})", fontsize=10)
    fig.legend(handles=legend_handles(kinds, False, False), loc="outside lower center", ncol=4,
               fontsize=8, frameon=False)
    return fig


def _mean_fitness(record: RunRecord) -> Series:
    cols = record.generations
    return Series(record.path.name, cols["generation"], cols["mean_fitness"])


def average_fitness(groups: Sequence[tuple[str, list[RunRecord]]], title: str) -> Figure | None:
    """Average mean-fitness curves, one per group of runs (Figs. 47–49), each run faint
    behind its group's average. A run that stopped at its solution leaves the average there."""
    groups = [(name, runs) for name, runs in groups if runs]
    if not groups:
        return None
    fig = new_figure(7.0, 4.2)
    ax = fig.add_subplot()
    for i, (name, runs) in enumerate(groups):
        colour = run_colour(i)
        series = [_mean_fitness(r) for r in runs]
        for s in series:
            ax.plot(s.generation, s.values, color=colour, alpha=0.2, linewidth=0.7)
        gens, mean, _ = average_over_runs(series)
        solved = sum(bool(r.summary.get("solved")) for r in runs)
        ax.plot(gens, mean, color=colour, linewidth=1.8,
                label=f"{name}: average of {len(runs)} runs ({solved} solved)")
    ax.set_yscale("log")
    ax.set_xlabel("generation")
    ax.set_ylabel("mean fitness: balanced steps")
    ax.set_title(title, fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    return fig


def fig47(design: Design, base: Path) -> Figure | None:
    """F1 (ro = 0.3) and F2 (ro = 0 with normalizationradius 0.3)."""
    groups = [("F1: ro = 0.3", records(design, base, "0.3", "dpnv")),
              ("F2: ro = 0, normalizationradius = 0.3", records(design, base, F2, "dpnv"))]
    return average_fitness(groups, "Fig. 47: the variability of the initial distribution, DPNV")


def fig48_49(design: Design, base: Path, system: str) -> Figure | None:
    """Average fitness of the normalisation sets (), (θ), (θ;φ), (θ;φ;τ) for one system."""
    number = 48 if system == "dpv" else 49
    groups = [(f"F{i + 1}: l = {row}", records(design, base, row, system))
              for i, row in enumerate(FIG48_SETS) if row in design.rows]
    return average_fitness(groups, f"Fig. {number}: normalisation of neuron parameters, "
                                   f"{SYSTEM_NAMES[system]}")


def symmetry_figure(runs: Sequence[RunRecord]) -> tuple[Figure, list[dict]]:
    """Fig. 46: each run's distribution in generation 1 and the last with the least-squares
    mirror axis of its input and output cluster means; returns the figure and, per panel, the
    axis's figures of merit."""
    from senmp.analysis.symmetry import axis_segment, config_pairs, ensemble_symmetry
    from senmp.model.clusters import centre_of_gravity

    fig = new_figure(2 * 3.6 + 0.6, 3.6 * len(runs) + 0.9)
    axes = fig.subplots(len(runs), 2, squeeze=False)
    entries = []
    for r, record in enumerate(runs):
        pairs = config_pairs(record.config, record.spec)
        last = min(len(record.ensembles), len(record.fitness))
        for c, gen in enumerate(dict.fromkeys([1, last])):
            ax = axes[r][c]
            pop = np.asarray(record.ensembles[gen - 1], dtype=np.float64)
            axis = ensemble_symmetry(pop, pairs)
            seed = record.summary.get("seed", record.path.name)
            draw_neuron_distribution(ax, pop, record.spec.layer_kind, show_sigma=False)
            paired = centre_of_gravity(pop)[np.unique(pairs)]
            seg = axis_segment(axis, paired, margin=0.3)
            ax.plot(seg[:, 0], seg[:, 1], color="#000000", linestyle="--", linewidth=1.3,
                    zorder=6)
            ax.scatter(paired[:, 0], paired[:, 1], marker="s", s=28, facecolors="none",
                       edgecolors="#000000", linewidths=0.9, zorder=7)
            s = axis.summary()
            ax.set_title(f"D{r + 1} (seed {seed}) / GEN {gen}: residual "
                         f"{axis.mean_residual:.3g} (relative {s['relative_residual']:.2f})",
                         fontsize=8)
            entries.append({"seed": seed, "generation": gen, "pairs": len(pairs),
                            "angle_deg": s["angle_deg"], "mean_residual": axis.mean_residual,
                            "relative_residual": s["relative_residual"],
                            "axis_determined": axis.determined})
        if last == 1:
            axes[r][1].set_axis_off()
    fig.suptitle("Fig. 46: mirror axis (dashed) of the input and output cluster means (squares)",
                 fontsize=10)
    fig.legend(handles=legend_handles(runs[0].spec.layer_kind, True, False),
               loc="outside lower center", ncol=3, fontsize=8, frameon=False)
    return fig, entries


# -- §8.5: the plasticity study ------------------------------------------------------------------


def adaptation_fitness(sources: Sequence[tuple[str, RunRecord]],
                       experiments: Sequence[tuple[str, int, RunRecord]]) -> Figure | None:
    """Mean fitness of each source ensemble in the old world, then of each experiment that
    started from it in its new world, the change of world marked (as Fig. 44 marks it)."""
    if not sources:
        return None
    fig = new_figure(7.2, 3.4 + 0.3 * len(sources))
    ax = fig.subplots()
    change = 0
    for i, (label, record) in enumerate(sources):
        y = np.asarray(record.generations["mean_fitness"], dtype=np.float64)
        g = np.arange(1, y.size + 1)
        change = max(change, y.size)
        ax.plot(g, y, color=run_colour(i), linewidth=1.6, label=label)
        for _name, k, exp in experiments:
            if k != i:
                continue
            ye = np.asarray(exp.generations["mean_fitness"], dtype=np.float64)
            ax.plot(np.arange(y.size + 1, y.size + ye.size + 1), ye, color=run_colour(i),
                    linewidth=0.8, alpha=0.6)
    ax.axvline(change + 0.5, color="#000000", linestyle="--", linewidth=1.0)
    ax.text(change + 0.5, ax.get_ylim()[1], " new world", va="top", ha="left", fontsize=8)
    ax.set_xlabel("generation (source, then experiment)")
    ax.set_ylabel("mean fitness (m per turn)")
    ax.set_title("§8.5: source ensembles (thick), then the experiments (thin)")
    ax.legend(loc="lower right", fontsize=8)
    return fig


def plasticity_figure(numbers: Sequence[int], ours: dict[int, Sequence[tuple[float, float]]],
                      thesis: dict[int, Sequence[tuple[float, float]]]) -> Figure | None:
    """pp and nn of every experiment, ours beside the thesis's row of the same experiment, one
    panel per table, with the Hebbian boundary 0.5."""
    if not ours:
        return None
    fig = new_figure(3.6 * len(ours) + 0.6, 3.6)
    axes = fig.subplots(1, len(ours), squeeze=False)[0]
    x = np.arange(len(numbers))
    for ax, (table, rows) in zip(axes, ours.items(), strict=True):
        mine = np.asarray(rows, dtype=np.float64).reshape(-1, 2)
        theirs = np.asarray(thesis[table], dtype=np.float64).reshape(-1, 2)
        for j, (name, colour) in enumerate((("pp", "#1f77b4"), ("nn", "#d62728"))):
            ax.plot(x, mine[:, j], "o", color=colour, label=f"{name} (ours)")
            ax.plot(x, theirs[:, j], "x", color=colour, alpha=0.6, label=f"{name} (thesis)")
            finite = mine[np.isfinite(mine[:, j]), j]
            if finite.size:
                ax.axhline(float(finite.mean()), color=colour, linewidth=0.8)
        ax.axhline(0.5, color="#000000", linestyle="--", linewidth=0.9)
        ax.set_ylim(0.0, 1.0)
        ax.set_xticks(x, [str(n) for n in numbers], fontsize=7)
        ax.set_xlabel("experiment")
        ax.set_title(f"Table {table}")
    axes[0].set_ylabel("share of weight changes")
    axes[-1].legend(fontsize=7, loc="upper right")
    return fig
