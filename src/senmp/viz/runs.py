"""Figures drawn from run directories (``senmp.run.records``): what ``senmp plot``,
``senmp animate`` and ``senmp report`` produce.

Each figure kind is one function taking loaded runs and returning a Matplotlib figure, listed
in ``FIGURES`` so that the command, the report and the tests go through the same table.
Behaviour figures (double pole trajectory, robot trace, any registered task's) are the
``figures`` of the system's ``SystemSpec`` (``senmp.config.systems``) and those registered for
its tag in :data:`SYSTEM_FIGURES` (where the built-in systems' are: a task package does not
know the figures drawn of it); they replay one genome of the run with the task's own public
functions. The labels of a system's curves come from its spec.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from senmp.config.systems import Ref, SystemSpec, TaskFigure, system_spec
from senmp.errors import RunError, SenmpError
from senmp.model.genome import diameters
from senmp.registry import Registry, resolve
from senmp.run.records import ENSEMBLES, RunRecord, load_run
from senmp.viz._mpl import Figure, save_figure
from senmp.viz.animation import write_animation
from senmp.viz.curves import Series, curves_figure, diameter_figure, fitness_figure
from senmp.viz.generations import frame_generations
from senmp.viz.neurons import neuron_distribution_figure
from senmp.viz.output import output_dir, output_file


def load_runs(paths: Sequence[str | Path]) -> list[RunRecord]:
    """Load run directories, each with at least one evaluated generation."""
    if not paths:
        raise RunError("no run directory given")
    runs = []
    for path in paths:
        record = load_run(path)
        if len(record.fitness) == 0 or len(record.ensembles) == 0:
            raise RunError(f"{path}: the run has no completely recorded generation yet")
        runs.append(record)
    return runs


def run_notes(runs: Sequence[RunRecord]) -> list[str]:
    """What was left out of the runs' figures, one line per note, naming the run."""
    return [f"{r.path}: {note}" for r in runs for note in r.notes]


def system_tag(record: RunRecord) -> str:
    return record.config.system.tag


def system_of(record: RunRecord) -> SystemSpec:
    """The registration of the run's system: its figures and how its curves are labelled."""
    return system_spec(system_tag(record))


@dataclass(frozen=True)
class SystemFigures:
    """What is drawn for the runs of one system besides the figures of every run: behaviour
    figures, and ``fitness_figure`` (``(series, runs) -> Figure``) replacing the fitness
    curve."""

    figures: tuple[TaskFigure, ...] = ()
    fitness_figure: Ref | None = None


def _system_figures(name: str, obj: object) -> SystemFigures:
    if not isinstance(obj, SystemFigures):
        raise TypeError(f"gives {type(obj).__name__}, not senmp.viz.runs.SystemFigures")
    return obj


SYSTEM_FIGURES: Registry[SystemFigures] = Registry(
    "figures of system", "senmp.task_figures", {
        "doublepolesystem": "senmp.viz.runs:DOUBLE_POLE_FIGURES",
        "robotserver": "senmp.viz.navigation:NAVIGATION_FIGURES",
    }, check=_system_figures)
"""The figures of a system by its tag, beside those of its ``SystemSpec`` (entry points
``senmp.task_figures``, or ``SYSTEM_FIGURES.register(tag, SystemFigures(...))``)."""


def task_figures(record: RunRecord) -> tuple[TaskFigure, ...]:
    """The behaviour figures of the run's system: its spec's, then those registered here."""
    spec = system_of(record)
    extra = SYSTEM_FIGURES.find(spec.tag)
    return spec.figures + (extra.figures if extra is not None else ())


def _fitness_figure(spec: SystemSpec) -> Ref | None:
    if spec.fitness_figure is not None:
        return spec.fitness_figure
    extra = SYSTEM_FIGURES.find(spec.tag)
    return extra.fitness_figure if extra is not None else None


def available(record: RunRecord) -> int:
    """Number of evaluated generations recorded (generation g is ``ensembles[g − 1]``)."""
    return min(len(record.ensembles), len(record.fitness))


def choose_generations(record: RunRecord, requested: Sequence[int] | None = None) -> list[int]:
    """The generations to draw: the requested ones (all must exist), else the thesis's choice
    for this system that the run reached, ending with the run's last generation."""
    last = available(record)
    if requested:
        missing = [g for g in requested if not 1 <= g <= last]
        if missing:
            raise RunError(
                f"{record.path}: generation {missing[0]} is not recorded (the run has "
                f"generations 1–{last})"
            )
        return list(requested)
    preferred = system_of(record).generations
    gens = [g for g in preferred if g <= last]
    if len(gens) < 2:
        return frame_generations(last, 4)
    if gens[-1] != last and len(gens) < len(preferred):
        gens.append(last)
    return gens


def ensemble(record: RunRecord, generation: int) -> np.ndarray:
    """The ensemble ``(N', n, 6)`` as evaluated in ``generation`` (1-based), without the
    networks whose genes or fitness are not finite (``RunRecord.finite_networks``)."""
    keep = record.finite_networks()[generation - 1]
    if not keep.any():
        raise RunError(f"{record.path / ENSEMBLES}: generation {generation}: no network has "
                       f"finite genes and fitness, there is nothing to draw")
    return np.array(record.ensembles[generation - 1][keep], dtype=np.float64)


# -- curves -----------------------------------------------------------------------------------
def _series(record: RunRecord, label: str, column: str, best: str | None = None) -> Series:
    cols = record.generations
    if column not in cols:
        raise SenmpError(f"{record.path}: generations.csv has no column '{column}'")
    return Series(label, cols["generation"], cols[column],
                  best=cols.get(best) if best else None)


def _labels(runs: Sequence[RunRecord]) -> list[str]:
    names = [r.path.name for r in runs]
    return names if len(set(names)) == len(names) else [f"D{i + 1}" for i in range(len(runs))]


def fitness_of_runs(runs: Sequence[RunRecord]) -> Figure:
    """Mean (and best) fitness per generation (Figs. 15, 21, 26, 35)."""
    spec = system_of(runs[0])
    series = [_series(r, lb, "mean_fitness", "best_fitness")
              for r, lb in zip(runs, _labels(runs), strict=True)]
    ref = _fitness_figure(spec)
    if ref is not None:
        draw = resolve(ref, f"the fitness figure of <{spec.tag}>")
        return draw(series, runs)  # type: ignore[no-any-return]
    return fitness_figure(series, ylabel=spec.fitness_label, log=spec.fitness_log)


def mse_of_runs(runs: Sequence[RunRecord]) -> Figure | None:
    """Mean squared error of the ensemble per generation, the XOR curve of Fig. 15, drawn as
    MSE + ε on a log scale as the thesis does (its footnote: "MSE is used interchangeably with
    MSE + ε"), so a perfect ensemble sits at ε instead of leaving the plot."""
    if any("mean_mse" not in r.generations for r in runs):
        return None
    from senmp.tasks.xor import EPSILON

    series = [Series(lb, r.generations["generation"], r.generations["mean_mse"] + EPSILON)
              for r, lb in zip(runs, _labels(runs), strict=True)]
    return curves_figure(series, title="Mean squared error of the ensemble per generation",
                         ylabel=f"ensemble mean MSE + ε (ε = {EPSILON:g}, log scale)",
                         value_label="mean MSE + ε", log=True, show_best=False, band=True)


def _diameter_series(record: RunRecord, label: str) -> Series:
    keep = record.finite_networks()
    with np.errstate(invalid="ignore", over="ignore"):
        d = np.where(keep, diameters(np.asarray(record.ensembles[: available(record)])), np.nan)
    gens = np.arange(1, d.shape[0] + 1)
    mean = record.generations.get("mean_diameter")
    if mean is None or len(mean) != len(gens) or not keep.all():
        mean = _nan_reduce(np.nanmean, d)
    return Series(label, gens, mean, low=_nan_reduce(np.nanmin, d),
                  high=_nan_reduce(np.nanmax, d))


def _nan_reduce(reduce: Callable[..., np.ndarray], d: np.ndarray) -> np.ndarray:
    """Per generation over the finite networks; NaN (a gap) where there is none."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a generation without finite network
        return reduce(d, axis=1)


def diameter_of_runs(runs: Sequence[RunRecord]) -> Figure:
    """Mean network diameter per generation with the ensemble's min–max band (Fig. 14)."""
    return diameter_figure([_diameter_series(r, lb)
                            for r, lb in zip(runs, _labels(runs), strict=True)])


def distribution_of_runs(
    runs: Sequence[RunRecord], generations: Sequence[int] | None = None
) -> Figure:
    """Neuron distributions: one row per run, one column per generation (Figs. 16, 22, 27, 36)."""
    kinds = runs[0].spec.layer_kind
    for r in runs[1:]:
        if not np.array_equal(r.spec.layer_kind, kinds):
            raise SenmpError(f"{r.path}: its network differs from {runs[0].path}; draw the "
                             f"neuron distributions of different networks separately")
    gens = [choose_generations(r, generations) for r in runs]
    rows = [[ensemble(r, g) for g in gs] for r, gs in zip(runs, gens, strict=True)]
    labels = _labels(runs) if len(runs) > 1 else None
    sigma = show_sigma(runs[0])
    title = f"Neuron distribution — {_describe(runs[0])}"
    if not sigma:
        title += " (σ and θ left out, as in Fig. 36)"
    return neuron_distribution_figure(rows, gens, kinds, row_labels=labels, title=title,
                                      show_sigma=sigma)


def show_sigma(record: RunRecord) -> bool:
    """Whether the σ circles and phase lines are drawn: not for navigation networks, whose
    dozens of clusters they would bury (the thesis leaves them out of Fig. 36)."""
    return system_of(record).show_sigma


def _describe(record: RunRecord) -> str:
    return f"{system_of(record).title}, {record.config.senmp.configs} " \
           f"networks of {record.spec.n} neurons"


# -- behaviour of a solution -------------------------------------------------------------------
def best_network(record: RunRecord) -> tuple[int, int]:
    """(generation, index) of the network to replay: the one that solved the run, else the
    fittest network of the last generation."""
    summary = record.summary or {}
    n = record.config.senmp.configs
    keep = record.finite_networks()
    g, e = summary.get("solved_generation"), summary.get("solved_evaluations")
    if g and e and 1 <= g <= available(record):
        i = int(e) - (int(g) - 1) * n - 1
        if 0 <= i < n and keep[g - 1, i]:
            return int(g), i
    g = available(record)
    if not keep[g - 1].any():
        raise RunError(f"{record.path / ENSEMBLES}: generation {g}: no network has finite "
                       f"genes and fitness, there is none to replay")
    return g, int(np.argmax(np.where(keep[g - 1], np.asarray(record.fitness[g - 1]), -np.inf)))


def double_pole_of_run(record: RunRecord, steps: int = 500) -> Figure | None:
    """Cart position and pole angles of the run's solution over ``steps`` steps (Figs. 23, 28).

    The network starts from rest and the cart with the long pole at 1° (the edge of the thesis
    start range); under the Gruau protocol, from its fixed start.
    """
    from senmp.tasks.double_pole import physics
    from senmp.tasks.double_pole.spec import DoublePoleSystemConfig
    from senmp.tasks.double_pole.task import DoublePoleTask
    from senmp.viz.trajectories import double_pole_figure

    system = record.config.system
    assert isinstance(system, DoublePoleSystemConfig)
    task = DoublePoleTask(record.config, record.spec)
    g, i = best_network(record)
    theta1 = None if system.protocol == "gruau" else physics.ONE_DEGREE
    states = task.trajectory(ensemble(record, g)[i], steps, theta1=theta1)
    variant = "DPNV" if system.nonmarkov else "DPV"
    return double_pole_figure(
        states[:, physics.X], states[:, physics.THETA1], states[:, physics.THETA2],
        step_seconds=physics.RK4_STEP * physics.SUBSTEPS, track_limit=system.tracklimit,
        angle_limit=physics.FAILURE_ANGLE,
        title=f"{variant}: network {i} of generation {g}, {len(states) - 1} steps balanced",
    )


DOUBLE_POLE_FIGURES = SystemFigures((TaskFigure(
    "double_pole_trajectory", "Cart position and pole angles of the solution",
    double_pole_of_run),))
"""The figures of ``<doublepolesystem>`` runs."""


# -- the table of figure kinds ------------------------------------------------------------------
@dataclass(frozen=True)
class FigureKind:
    stem: str
    caption: str
    draw: Callable[..., Figure | None]
    per_run: bool = False  # drawn for each run separately (behaviour figures)
    takes_generations: bool = False


FIGURES: tuple[FigureKind, ...] = (
    FigureKind("neuron_distribution", "Neuron distribution of the ensemble at chosen generations",
               distribution_of_runs, takes_generations=True),
    FigureKind("fitness", "Mean and best fitness of the ensemble per generation",
               fitness_of_runs),
    FigureKind("mse", "Mean squared error of the ensemble per generation", mse_of_runs),
    FigureKind("diameter", "Mean network diameter per generation", diameter_of_runs),
)
"""The figures of every run, whatever its system."""


def _task_kind(figure: TaskFigure) -> FigureKind:
    return FigureKind(figure.stem, figure.caption, figure.function(), per_run=True,
                      takes_generations=figure.takes_generations)


def figure_kinds(runs: Sequence[RunRecord] = ()) -> tuple[FigureKind, ...]:
    """:data:`FIGURES`, then the behaviour figures the runs' systems register (each kind once,
    drawn for the runs of its system)."""
    extra: dict[str, FigureKind] = {}
    for record in runs:
        for figure in task_figures(record):
            extra.setdefault(figure.stem, _task_kind(figure))
    return FIGURES + tuple(extra.values())


def _figure_applies(kind: FigureKind, record: RunRecord) -> bool:
    """A task figure is drawn for the runs of the systems registering it."""
    if kind in FIGURES:
        return True
    return any(f.stem == kind.stem for f in task_figures(record))


def draw_figures(
    runs: Sequence[RunRecord], generations: Sequence[int] | None = None
) -> list[tuple[FigureKind, str, Figure]]:
    """Every figure that applies to these runs: ``(kind, stem, figure)``."""
    out = []
    labels = _labels(runs)
    for kind in figure_kinds(runs):
        args = {"generations": generations} if kind.takes_generations else {}
        if not kind.per_run:
            fig = kind.draw(list(runs), **args)
            if fig is not None:
                out.append((kind, kind.stem, fig))
            continue
        for record, label in zip(runs, labels, strict=True):
            if not _figure_applies(kind, record):
                continue
            fig = kind.draw(record, **args)
            if fig is not None:
                out.append((kind, f"{kind.stem}_{label}" if len(runs) > 1 else kind.stem, fig))
    return out


def plot_runs(
    paths: Sequence[str | Path],
    *,
    generations: Sequence[int] | None = None,
    out_dir: str | Path | None = None,
    formats: Sequence[str] = ("png", "svg"),
    notes: list[str] | None = None,
) -> list[Path]:
    """Write every applicable figure of the runs to ``out_dir`` (default: ``RUN_DIR/figures``
    for one run, ``./figures`` for several) and return the written files."""
    runs = load_runs(paths)
    out = output_dir(Path(out_dir) if out_dir else (runs[0].path / "figures" if len(runs) == 1
                                                    else Path("figures")))
    written: list[Path] = []
    for _, stem, fig in draw_figures(runs, generations):
        written += save_figure(fig, out, stem, formats)
    if notes is not None:
        notes += run_notes(runs)
    return written


def animate_run(
    path: str | Path,
    *,
    out_stem: str | Path | None = None,
    frames: int = 120,
    fps: float = 10.0,
    framing: str = "follow",
    size_px: int = 560,
    mp4: bool = True,
    notes: list[str] | None = None,
) -> dict[str, Path]:
    """The neuron migration of one run as ``migration.gif`` (and ``.mp4``), ``frames`` evenly
    spread generations, in ``RUN_DIR/figures`` unless ``out_stem`` says otherwise."""
    if frames < 1:
        raise SenmpError(f"an animation needs at least one frame, got {frames}")
    (record,) = load_runs([path])
    gens = frame_generations(available(record), frames)
    stem = Path(out_stem) if out_stem else record.path / "figures" / "migration"
    output_dir(stem.parent)
    for suffix in (".gif", ".mp4") if mp4 else (".gif",):
        output_file(stem.with_suffix(suffix))
    written = write_animation([ensemble(record, g) for g in gens], gens,
                              record.spec.layer_kind, stem, fps=fps, framing=framing,
                              size_px=size_px, mp4=mp4,
                              title=f"Neuron migration — {_describe(record)}",
                              show_sigma=show_sigma(record))
    if notes is not None:
        notes += run_notes([record])
    return written
