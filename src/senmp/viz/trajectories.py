"""Behaviour of a solution: the cart and poles of the double pole system over time (thesis
Figs. 23, 28) and the robot's trace over its world (Figs. 32–34)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from matplotlib.collections import LineCollection
from matplotlib.patches import Circle, Polygon

from senmp.errors import SenmpError
from senmp.viz._mpl import Figure, new_figure

DEGREE = 180.0 / np.pi


def double_pole_figure(
    cart_position: np.ndarray,
    pole1_angle: np.ndarray,
    pole2_angle: np.ndarray,
    *,
    step_seconds: float = 0.02,
    track_limit: float | None = 2.4,
    angle_limit: float | None = 0.628329,
    title: str = "Double pole system controlled by the solution",
) -> Figure:
    """Cart position (m) and both pole angles (degrees) against the network step.

    The inputs are per-step arrays of equal length: cart position in metres and pole angles in
    radians, as the simulation holds them; ``step_seconds`` is the time of one network action.
    Dashed lines mark the failure limits when given.
    """
    x = np.asarray(cart_position, dtype=np.float64)
    a1 = np.asarray(pole1_angle, dtype=np.float64)
    a2 = np.asarray(pole2_angle, dtype=np.float64)
    if x.ndim != 1 or a1.shape != x.shape or a2.shape != x.shape or x.size < 2:
        raise SenmpError(
            "a double pole trajectory needs three 1-D arrays of equal length >= 2, got "
            f"{x.shape}, {a1.shape}, {a2.shape}"
        )
    steps = np.arange(x.size)
    fig = new_figure(7.0, 6.4)
    axes = fig.subplots(3, 1, sharex=True)
    panels = (
        (x, "cart position x (m)", "cart", track_limit),
        (a1 * DEGREE, "pole 1 angle θ₁ (°)", "pole 1 (long)", None if angle_limit is None
         else angle_limit * DEGREE),
        (a2 * DEGREE, "pole 2 angle θ₂ (°)", "pole 2 (short)", None if angle_limit is None
         else angle_limit * DEGREE),
    )
    for ax, (values, ylabel, label, limit) in zip(axes, panels, strict=True):
        ax.plot(steps, values, color="#1f4e9c", linewidth=1.1, label=label)
        ax.axhline(0.0, color="#999999", linewidth=0.6)
        if limit is not None:
            span = max(float(np.abs(values).max()) * 1.15, 1e-6)
            off = " (beyond the axis)" if span < limit else ""
            ax.axhline(limit, color="#d7191c", linestyle="--", linewidth=0.8,
                       label=f"failure limit ±{limit:.3g}{off}")
            ax.axhline(-limit, color="#d7191c", linestyle="--", linewidth=0.8)
            ax.set_ylim(-min(span, limit * 1.05), min(span, limit * 1.05))
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc="upper right")
    axes[-1].set_xlabel(f"network step ({step_seconds:g} s each)")
    top = axes[0].secondary_xaxis(
        "top", functions=(lambda s: s * step_seconds, lambda t: t / step_seconds)
    )
    top.set_xlabel("time (s)")
    fig.suptitle(title, fontsize=11)
    return fig


@dataclass(frozen=True)
class WorldOutline:
    """What a navigation panel draws of a world, in metres: wall segments ``(M, 2, 2)``,
    optional filled obstacles (polygons ``(k, 2)``), the start pose and a goal polygon."""

    walls: np.ndarray
    obstacles: tuple[np.ndarray, ...] = ()
    start: tuple[float, float] | None = None
    goal: np.ndarray | None = None

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        pts = [np.asarray(self.walls, dtype=np.float64).reshape(-1, 2)]
        pts += [np.asarray(p, dtype=np.float64).reshape(-1, 2) for p in self.obstacles]
        allp = np.concatenate(pts)
        return allp.min(axis=0), allp.max(axis=0)


@dataclass(frozen=True)
class Trace:
    """The robot's path during one generation: positions ``(T, 2)`` in metres, the indices at
    which the next network took over, and where contacts began ``(K, 2)``."""

    positions: np.ndarray
    handovers: np.ndarray | None = None
    contacts: np.ndarray | None = None


def navigation_trace_figure(
    world: WorldOutline,
    traces: Sequence[Trace],
    generations: Sequence[int],
    *,
    robot_diameter: float = 0.40,
    title: str = "Trace of the robot",
    panel_inches: float = 3.6,
) -> Figure:
    """One panel per generation: the world and the trace of the robot driven by the ensemble's
    networks in turn, with network handovers (dots), contact onsets (red crosses) and the robot's
    final footprint."""
    if len(traces) != len(generations) or not traces:
        raise SenmpError("a navigation figure needs one trace per generation")
    walls = np.asarray(world.walls, dtype=np.float64)
    if walls.ndim != 3 or walls.shape[1:] != (2, 2):
        raise SenmpError(f"world walls must be segments (M, 2, 2), got {walls.shape}")
    lo, hi = world.bounds()
    pad = 0.04 * float((hi - lo).max())
    aspect = float(np.clip((hi[1] - lo[1] + 2 * pad) / max(hi[0] - lo[0] + 2 * pad, 1e-9),
                           0.25, 2.5))
    # wide worlds (long corridors) two panels a row, others up to four
    cols = min(len(traces), 2 if aspect < 0.6 else 4)
    rows = -(-len(traces) // cols)
    width = panel_inches * (1.5 if aspect < 0.6 else 1.0)
    fig = new_figure(width * cols + 0.4, width * aspect * rows + 0.5 * rows + 1.0)
    grid = fig.subplots(rows, cols, squeeze=False)
    for ax in grid.flat[len(traces):]:
        ax.set_axis_off()
    axes = list(grid.flat[: len(traces)])
    for ax, trace, gen in zip(axes, traces, generations, strict=True):
        pos = np.asarray(trace.positions, dtype=np.float64)
        if pos.ndim != 2 or pos.shape[1] < 2:
            raise SenmpError(f"a trace must be positions (T, 2), got {pos.shape}")
        for poly in world.obstacles:
            ax.add_patch(Polygon(np.asarray(poly), closed=True, facecolor="#555555",
                                 edgecolor="#222222", linewidth=0.6))
        if world.goal is not None:
            ax.add_patch(Polygon(np.asarray(world.goal), closed=True, facecolor="#c7e9c0",
                                 edgecolor="#41ab5d", linewidth=0.6, label="goal region"))
        ax.add_collection(LineCollection(list(walls), colors="#111111", linewidths=1.6))
        ax.plot(pos[:, 0], pos[:, 1], color="#1f4e9c", linewidth=0.9, label="robot trace")
        if trace.handovers is not None and len(trace.handovers):
            h = pos[np.asarray(trace.handovers, dtype=np.int64)]
            ax.plot(h[:, 0], h[:, 1], "o", color="#1f4e9c", markersize=2.5,
                    label="next network takes over")
        if trace.contacts is not None and len(trace.contacts):
            c = np.asarray(trace.contacts, dtype=np.float64).reshape(-1, 2)
            ax.plot(c[:, 0], c[:, 1], "x", color="#d7191c", markersize=5, label="contact")
        if world.start is not None:
            ax.plot(*world.start, marker="^", color="#2ca02c", markersize=6, linestyle="none",
                    label="start")
        ax.add_patch(Circle(tuple(pos[-1, :2]), robot_diameter / 2, facecolor="none",
                            edgecolor="#ff7f0e", linewidth=1.0, label="robot (0.40 m)"))
        ax.set_xlim(lo[0] - pad, hi[0] + pad)
        ax.set_ylim(lo[1] - pad, hi[1] + pad)
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_title(f"GEN {gen}", fontsize=9)
    seen: dict[str, Any] = {}
    for ax in axes:
        for hd, lb in zip(*ax.get_legend_handles_labels(), strict=True):
            seen.setdefault(lb, hd)
    fig.legend(list(seen.values()), list(seen.keys()), loc="outside lower center",
               ncol=min(len(seen), 6), fontsize=8, frameon=False)
    fig.suptitle(title, fontsize=11)
    return fig
